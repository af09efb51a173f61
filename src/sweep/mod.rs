//! Parameter studies: sweeps over a grid or a Latin hypercube, and `tune`, a bounded
//! Nelder–Mead search, of scene parameters (typically the block's mass and friction) against
//! measured series.
//!
//! A *plan* file (RON, [`plan::Plan`]) names a scene (relative to the plan file), fixed `set`
//! values (`dx` and `end_time` act as those flags), the varied `params` by their `--set`
//! paths, and the `objective` (or `objectives`, combined by the mean of their statistics): a
//! measured series against a column of each run's output, scored by `r`, `mae`, `rmse`,
//! `nse` or `nrmse`. All metrics are minimised: for `r` and `nse`, where larger is better,
//! as `1 − r` and `1 − nse`. The plan is validated completely before any case runs.
//!
//! - [`run_sweep`]: every case in `out/case_0003/`, `out/sweep.csv`, ranking, `out/plots/`;
//!   restartable (finished cases are kept) and shardable (`--shard K/N`).
//! - [`collect`]: merges shard folders into one table.
//! - [`tune()`]: bounded Nelder–Mead (Nelder & Mead 1965; coefficients of Lagarias et al.
//!   1998), every evaluation in `out/eval_0007/`, `out/tune.csv`, `out/best.json`.
//!
//! Layout: [`plan`] (file types, validation, case lists; [`params`]: grids, samples) → [`objective`] (scoring) →
//! [`table`] (CSV, ranking, plots) → [`run`] (sweep, collect) and [`tune()`] (on
//! [`nelder_mead`]).

pub mod nelder_mead;
pub mod objective;
pub mod params;
pub mod plan;
pub mod run;
pub mod table;
pub mod tune;

pub use objective::Metric;
pub use plan::{Plan, SweepPlan};
pub use run::{collect, parse_shard, run_sweep, run_sweep_until, run_sweep_with, SweepOptions, SweepReport};
pub use table::CaseRow;
pub use tune::{tune, tune_until, TuneReport};
