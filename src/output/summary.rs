//! `summary.json`: what ran, how long, how the pressure solves went, and how it ended.

use crate::isph::{EnergyTotals, StageTimes};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Counts {
    pub fluid: usize,
    pub wall: usize,
    pub body: usize,
    /// Fluid particles added in the lattice's gaps at solid faces (`fill_gaps`), counted in
    /// `fluid`.
    pub gap_filled: usize,
    /// Fluid particles the gap fill's relaxation moved (the added ones included).
    pub gap_relaxed: usize,
    /// Per fluid region (in scene order), how far the lattice's top lies above the region's
    /// top, m (`boundary::lattice_top_offset`; null for a disc): where that top is a flat free
    /// surface, the sampled water stands this much higher than the scene's.
    pub lattice_top_offset_m: Vec<Option<f64>>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct PpeStats {
    pub iterations_mean: f64,
    pub iterations_max: usize,
    pub residual_mean: f64,
    pub residual_max: f64,
    pub unconverged_steps: usize,
    pub unknowns_mean: f64,
    /// Seconds spent building preconditioners and iterating, summed over the run.
    pub setup_s: f64,
    pub iterate_s: f64,
    /// Steps whose preconditioner was built anew; in the others the AMG hierarchy of an
    /// earlier step was kept (`solver.amg.reuse_steps`).
    pub preconditioner_builds: usize,
    /// Solves that failed with a kept AMG hierarchy (a Krylov breakdown, or no convergence)
    /// and were solved again with a new one.
    pub retried_solves: usize,
    /// Interior particles held at P = 0 for want of fluid support, or one per pocket of
    /// water that no free surface reaches (README, "The method"): the most in one step, the
    /// steps with any, and the most pockets in one step.
    pub held_max: usize,
    pub held_steps: usize,
    pub pockets_max: usize,
    /// Mean CG iterations a step of the compatible weights' λ solve (`isph::compatible`;
    /// steps without one count 0).
    pub lambda_iterations_mean: f64,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct FinalState {
    /// m/s.
    pub max_speed: f64,
    /// J per unit width.
    pub kinetic_energy: f64,
    /// Fluid area (m² per unit width).
    pub volume: f64,
    pub surface_particles: usize,
    /// Fluid particles outside the solids' bounding box of the initial state.
    pub escaped: usize,
}

/// The effective viscosity over the run (Pa·s): min, max and mean over fluid particles and
/// steps. A Newtonian fluid reports its μ and no shear-rate evaluation.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct ViscosityRange {
    pub law: String,
    pub min: f64,
    pub max: f64,
    pub mean: f64,
    pub strain_rate_evaluations: u64,
    /// Steps solved with the implicit viscous step, and their mean CG iterations.
    pub implicit_solves: u64,
    pub implicit_iterations_mean: f64,
}

/// How the implicit fluid–body coupling went (all zero with the explicit one).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct CouplingStats {
    /// "Implicit" where the step solved the bodies' added mass, else "Explicit".
    pub scheme: String,
    /// Rapier steps tried per fluid step: mean and largest.
    pub iterations_mean: f64,
    pub iterations_max: usize,
    /// Steps whose acceleration did not converge within `coupling.max_iter`.
    pub unconverged_steps: usize,
    /// Solves of the pressure's response to the bodies' accelerations, and their CG
    /// iterations summed over the run.
    pub added_mass_solves: usize,
    pub added_mass_iterations: usize,
    /// The block's added mass at the last step, −diag(K) (`isph::added_mass`): kg/m along x
    /// and y, kg·m²/m in rotation (0 where not solved).
    pub added_mass: [f64; 3],
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Summary {
    pub scene: String,
    pub scene_file: String,
    pub scene_hash: String,
    pub overrides: Vec<String>,
    pub code_version: String,
    pub scheme: String,
    pub dx: f64,
    pub h: f64,
    pub particles: Counts,
    pub steps: usize,
    pub simulated_time_s: f64,
    pub end_time_s: f64,
    pub wall_time_s: f64,
    pub threads: usize,
    pub dt_min_s: f64,
    pub dt_max_s: f64,
    pub dt_limits: BTreeMap<String, usize>,
    pub ppe: PpeStats,
    pub coupling: CouplingStats,
    /// Seconds spent in each stage of the step.
    pub stages: StageTimes,
    /// "ok", "failed" or "interrupted".
    pub status: String,
    pub reason: Option<String>,
    /// Warnings raised along the way (first occurrence of each kind, with the time).
    pub diagnostics: Vec<String>,
    pub reprojected_particles: usize,
    #[serde(rename = "final")]
    pub final_state: FinalState,
    /// The energy ledger's totals over the run (`energy.csv` has it step by step).
    pub energy: EnergyTotals,
    pub viscosity: ViscosityRange,
    pub outputs: Vec<String>,
    /// Peak resident memory of the process (MiB), where the OS reports it (Linux).
    pub peak_memory_mib: Option<f64>,
}

/// Peak resident set size of this process in MiB (VmHWM of /proc/self/status).
pub fn peak_memory_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

impl Summary {
    pub fn write(&self, path: &std::path::Path) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(self).expect("summary serialises");
        // Write then rename, so a reader never sees half a file.
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, text)?;
        std::fs::rename(tmp, path)
    }
}
