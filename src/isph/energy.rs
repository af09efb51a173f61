//! The energy ledger: what each stage of a step does to the energy of the fluid, per metre
//! of width (J/m).
//!
//! The fluid's energy is E = KE + PE, KE = Σ_i ½ m |u_i|², PE = −Σ_i m g·x_i. A stage that
//! changes the velocities from u_a to u_b by Δu_i = dt (a_i + b_i) changes KE by exactly
//! ½ m (|u_b|² − |u_a|²) = Σ_i m ū_i·Δu_i with ū = ½(u_a + u_b), so the change splits without
//! remainder into the work of each acceleration, W_a = dt Σ_i m ū_i·a_i. A stage that moves the
//! particles by δx_i changes PE by −Σ_i m g·δx_i. Booking every stage so, the entries of a
//! step add up to the change of E up to round-off; `residual` is what is left, and shows that
//! the ledger closes.
//!
//! Sums run over fixed chunks added in order, so the ledger is independent of the thread
//! schedule (the run's output is deterministic for a given thread count).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The stage entries of the fluid's energy budget (J/m), for one step or summed over a run.
/// Works are positive when they add energy to the fluid.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(default)]
pub struct Works {
    /// ΔKE + ΔPE of putting back fluid particles that entered a solid.
    pub reproject: f64,
    /// Work of the viscous stress (and of the walls' no-slip images) in the prediction.
    pub viscous: f64,
    /// Work of the pressure gradient (walls included) in the correction.
    pub pressure: f64,
    /// Work of gravity on the velocities (KE gained).
    pub gravity: f64,
    /// ΔPE of moving the particles with their velocities (the drift); with a consistent
    /// time integrator it balances `gravity` over a step up to O(dt²).
    pub drift: f64,
    /// ΔPE of particle shifting.
    pub shifting: f64,
    /// Work the fluid's pressure and viscous loads did on the bodies over the step,
    /// F·V̄ dt + T ω̄ dt with V̄, ω̄ the means of the pre- and post-step velocities.
    pub to_bodies: f64,
    /// ΔE of the fluid less the stage entries (round-off, and periodic wrapping).
    pub residual: f64,
    /// The part of `pressure` done on free-surface particles (the PPE's Dirichlet rows): a
    /// share of that entry, not a stage of its own. In a continuum the surface layer's work
    /// is what the water below transmits to it; a discrete surface that takes more than the
    /// interior gives is where the pressure creates energy (VALIDATION.md, "Standing wave
    /// over ten periods").
    pub pressure_surface: f64,
}

impl Works {
    /// The sum of the stage entries of the fluid's budget (`to_bodies` and `residual` aside).
    pub fn stages(&self) -> f64 {
        self.reproject + self.viscous + self.pressure + self.gravity + self.drift + self.shifting
    }

    fn add(&mut self, o: &Works) {
        self.reproject += o.reproject;
        self.viscous += o.viscous;
        self.pressure += o.pressure;
        self.gravity += o.gravity;
        self.drift += o.drift;
        self.shifting += o.shifting;
        self.to_bodies += o.to_bodies;
        self.residual += o.residual;
        self.pressure_surface += o.pressure_surface;
    }
}

/// One step's energy budget (J/m).
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct EnergyStep {
    /// Kinetic and potential energy of the fluid after the step.
    pub ke: f64,
    pub pe: f64,
    /// Kinetic and potential energy of the moving bodies after the step.
    pub body_ke: f64,
    pub body_pe: f64,
    #[serde(flatten)]
    pub w: Works,
}

impl EnergyStep {
    /// The fluid's energy after the step.
    pub fn fluid(&self) -> f64 {
        self.ke + self.pe
    }

    /// Fluid and bodies together.
    pub fn total(&self) -> f64 {
        self.ke + self.pe + self.body_ke + self.body_pe
    }

    /// Column names of `energy.csv` after `t`, in the order of [`EnergyStep::row`].
    pub const COLUMNS: [&'static str; 15] = [
        "dt",
        "ke",
        "pe",
        "e",
        "body_ke",
        "body_pe",
        "w_reproject",
        "w_viscous",
        "w_pressure",
        "w_gravity",
        "pe_drift",
        "pe_shifting",
        "w_to_bodies",
        "residual",
        "w_pressure_surface",
    ];

    /// The values of one `energy.csv` row (dt first).
    pub fn row(&self, dt: f64) -> [f64; 15] {
        [
            dt,
            self.ke,
            self.pe,
            self.fluid(),
            self.body_ke,
            self.body_pe,
            self.w.reproject,
            self.w.viscous,
            self.w.pressure,
            self.w.gravity,
            self.w.drift,
            self.w.shifting,
            self.w.to_bodies,
            self.w.residual,
            self.w.pressure_surface,
        ]
    }
}

/// Particles per chunk of the ordered sums.
const CHUNK: usize = 2048;

/// The ledger's scratch: one pair of partial sums per chunk, reused every step.
#[derive(Default)]
pub(crate) struct Sums {
    partial: Vec<[f64; 2]>,
}

impl Sums {
    /// (Σ_i f(i)[0], Σ_i f(i)[1]) over 0..n, in fixed chunks summed in order.
    pub(crate) fn sum2(&mut self, n: usize, f: impl Fn(usize) -> [f64; 2] + Sync) -> [f64; 2] {
        (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut s = [0.0, 0.0];
                for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    let v = f(i);
                    s[0] += v[0];
                    s[1] += v[1];
                }
                s
            })
            .collect_into_vec(&mut self.partial);
        self.partial.iter().fold([0.0, 0.0], |a, p| [a[0] + p[0], a[1] + p[1]])
    }

    /// (KE, PE) = (Σ ½ m |u|², −Σ m g·x).
    pub(crate) fn energy(&mut self, m: f64, g: [f64; 2], vel: &[[f64; 2]], pos: &[[f64; 2]]) -> [f64; 2] {
        self.sum2(vel.len(), |i| {
            let (u, x) = (vel[i], pos[i]);
            [0.5 * m * (u[0] * u[0] + u[1] * u[1]), -m * (g[0] * x[0] + g[1] * x[1])]
        })
    }

    /// The split of ΔKE between u_a and u_b into [W_known, W_rest]: W_known = Σ m ū·a dt for
    /// a uniform acceleration `a` that every particle felt, and W_rest = Σ m ū·(u_b − u_a − a dt),
    /// the work of everything else the stage did.
    pub(crate) fn split_work(&mut self, m: f64, ua: &[[f64; 2]], ub: &[[f64; 2]], a: [f64; 2], dt: f64) -> [f64; 2] {
        self.split_work_over(m, ua, ub, a, dt, |_| true)
    }

    /// [`Sums::split_work`] over the particles for which `take` holds.
    pub(crate) fn split_work_over(
        &mut self,
        m: f64,
        ua: &[[f64; 2]],
        ub: &[[f64; 2]],
        a: [f64; 2],
        dt: f64,
        take: impl Fn(usize) -> bool + Sync,
    ) -> [f64; 2] {
        self.sum2(ua.len().min(ub.len()), |i| {
            if !take(i) {
                return [0.0, 0.0];
            }
            let um = [0.5 * (ua[i][0] + ub[i][0]), 0.5 * (ua[i][1] + ub[i][1])];
            let du = [ub[i][0] - ua[i][0] - dt * a[0], ub[i][1] - ua[i][1] - dt * a[1]];
            [m * dt * (um[0] * a[0] + um[1] * a[1]), m * (um[0] * du[0] + um[1] * du[1])]
        })
    }
}

/// Running totals of the ledger over a run, for `summary.json` (and a checkpoint's summary).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct EnergyTotals {
    /// E = KE + PE of the fluid, and of fluid and bodies, at t = 0 (J/m).
    pub fluid_initial: f64,
    pub total_initial: f64,
    pub fluid_final: f64,
    pub total_final: f64,
    /// Largest E_fluid(t) − E_fluid(0) and the time it occurred: energy the scheme created.
    pub fluid_max_rise: f64,
    pub fluid_max_rise_t: f64,
    /// Each entry of the ledger summed over the run (J/m).
    #[serde(flatten)]
    pub sums: Works,
    /// Largest |residual| of one step relative to max(|KE|, |PE|) of that step: the ledger's
    /// closure, a few times 1e-16 when every stage is booked.
    pub residual_max_relative: f64,
    /// Steps in which the pressure did positive work.
    pub pressure_positive_steps: usize,
    /// The first time the bodies' kinetic energy, having been positive, fell below
    /// [`BODIES_STOPPED`] of its peak (the landslide block at rest on its stopper): None while
    /// they move, or in a scene without moving bodies.
    pub bodies_stopped_t: Option<f64>,
    /// Largest E_fluid(t₂) − E_fluid(t₁) over bodies_stopped_t ≤ t₁ ≤ t₂: energy the fluid gained
    /// after the bodies stopped, from a low to a later high (issue #12 asks for none), and the
    /// time t₂ it was reached.
    pub fluid_max_rise_after_bodies_stop: f64,
    pub fluid_max_rise_after_bodies_stop_t: f64,
    /// Running state of the two figures above: the bodies' peak kinetic energy, and the
    /// fluid's lowest energy since they stopped (kept so that a resumed run goes on alike).
    pub body_ke_peak: f64,
    pub fluid_low_after_bodies_stop: f64,
}

/// The fraction of their peak kinetic energy below which the bodies count as stopped: 3 % of
/// the peak speed (the Heinrich block's 0.02 m/s at a peak of 0.8 m/s reads 6e-4).
pub const BODIES_STOPPED: f64 = 1e-3;

impl EnergyTotals {
    /// Starts the totals from the state at t = 0.
    pub fn start(e0: &EnergyStep) -> Self {
        EnergyTotals {
            fluid_initial: e0.fluid(),
            total_initial: e0.total(),
            fluid_final: e0.fluid(),
            total_final: e0.total(),
            ..Default::default()
        }
    }

    pub fn add(&mut self, e: &EnergyStep, t: f64) {
        self.sums.add(&e.w);
        self.fluid_final = e.fluid();
        self.total_final = e.total();
        let rise = e.fluid() - self.fluid_initial;
        if rise > self.fluid_max_rise {
            self.fluid_max_rise = rise;
            self.fluid_max_rise_t = t;
        }
        let scale = e.ke.abs().max(e.pe.abs()).max(1e-300);
        self.residual_max_relative = self.residual_max_relative.max(e.w.residual.abs() / scale);
        self.pressure_positive_steps += (e.w.pressure > 0.0) as usize;
        self.body_ke_peak = self.body_ke_peak.max(e.body_ke);
        if self.bodies_stopped_t.is_none() && self.body_ke_peak > 0.0 && e.body_ke < BODIES_STOPPED * self.body_ke_peak
        {
            self.bodies_stopped_t = Some(t);
            self.fluid_low_after_bodies_stop = e.fluid();
        }
        if self.bodies_stopped_t.is_some() {
            self.fluid_low_after_bodies_stop = self.fluid_low_after_bodies_stop.min(e.fluid());
            let rise = e.fluid() - self.fluid_low_after_bodies_stop;
            if rise > self.fluid_max_rise_after_bodies_stop {
                self.fluid_max_rise_after_bodies_stop = rise;
                self.fluid_max_rise_after_bodies_stop_t = t;
            }
        }
    }
}

/// The lowest potential per unit mass in the container, min over the fixed walls of −g·r
/// (J/kg). None where the bound does not exist: no fixed wall, or gravity along a periodic
/// direction (a channel driven by a body force takes energy from it without end).
pub fn potential_floor(parts: &crate::particles::Particles, cfg: &super::SolverConfig) -> Option<f64> {
    let g = cfg.gravity;
    if (cfg.periodic_x.is_some() && g[0] != 0.0) || (cfg.periodic_y.is_some() && g[1] != 0.0) {
        return None;
    }
    let nf = parts.nf;
    let low = (0..parts.nw())
        .filter(|&w| matches!(parts.wall_owner[w], crate::particles::Owner::Solid(_)))
        .map(|w| -(g[0] * parts.pos[nf + w][0] + g[1] * parts.pos[nf + w][1]))
        .fold(f64::INFINITY, f64::min);
    low.is_finite().then_some(low)
}

/// A diagnosis where the fluid's kinetic energy exceeds all the energy it could have been
/// given: what it had above the container's floor (`floor`, [`potential_floor`]) at t = 0, the
/// work the bodies did on it since, and what droplets that left the container gained by
/// falling below its floor. KE = E − PE ≤ E − PE_floor for any motion that creates no energy;
/// the default scheme's own gains are a few per cent of that bound (VALIDATION.md, "Energy")
/// and a dam break's kinetic energy peaks near half of it, so only a run that has come apart
/// crosses it. One forced to dt = 0.05 s, once a new AMG hierarchy had rescued its diverging
/// pressure solves, kept its speeds below the 100 m/s limit while its kinetic energy went from
/// 519 to 1.1e5 J/m in one step (the bound: 1.05e5) and 1 658 of its particles left the tank.
pub fn runaway(
    totals: &EnergyTotals,
    now: &EnergyStep,
    parts: &crate::particles::Particles,
    g: [f64; 2],
    floor: Option<f64>,
) -> Option<String> {
    let low = floor?;
    let m = parts.mass;
    let nf = parts.nf;
    // In order, so the verdict does not depend on the thread count.
    let fallen: f64 = parts.pos[..nf].iter().map(|r| (low + (g[0] * r[0] + g[1] * r[1])).max(0.0)).sum::<f64>() * m;
    let given = (totals.fluid_initial - m * nf as f64 * low) + (-totals.sums.to_bodies).max(0.0) + fallen;
    (now.ke > given.max(0.0) && now.ke > 0.0).then(|| {
        format!(
            "the fluid's kinetic energy {:.4e} J/m is more than all it could have been given, \
             {given:.4e} J/m (its energy above the container's floor at t = 0, the bodies' work on it, and \
             what droplets gained falling out of the container)",
            now.ke
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinetic(m: f64, u: &[[f64; 2]]) -> f64 {
        u.iter().map(|u| 0.5 * m * (u[0] * u[0] + u[1] * u[1])).sum()
    }

    /// The split is exact: W_known + W_rest = ½ m (|u_b|² − |u_a|²), and a pure `a` kick is
    /// booked wholly to W_known.
    /// The rise after the stop is measured from the lowest energy since the stop, and what the
    /// fluid gained while the body moved does not count.
    #[test]
    fn rise_after_the_bodies_stop_is_from_the_low_after_the_stop() {
        let step = |fluid: f64, body_ke: f64| EnergyStep { ke: 0.0, pe: fluid, body_ke, ..Default::default() };
        let mut tot = EnergyTotals::start(&step(100.0, 0.0));
        // Moving: the fluid gains 20 (not after a stop).
        for (k, (e, b)) in [(110.0, 5.0), (120.0, 10.0), (105.0, 1.0), (100.0, 0.02)].into_iter().enumerate() {
            tot.add(&step(e, b), k as f64);
        }
        assert_eq!(tot.bodies_stopped_t, None, "0.02 is above 1e-3 of the peak 10");
        tot.add(&step(98.0, 0.005), 4.0);
        assert_eq!(tot.bodies_stopped_t, Some(4.0));
        for (k, e) in [90.0, 95.0, 93.0, 97.0, 96.0].into_iter().enumerate() {
            tot.add(&step(e, 0.0), 5.0 + k as f64);
        }
        assert_eq!(tot.fluid_max_rise_after_bodies_stop, 7.0);
        assert_eq!(tot.fluid_max_rise_after_bodies_stop_t, 8.0);
        assert_eq!(tot.fluid_max_rise, 20.0);
        // Without moving bodies there is no stop and no figure.
        let mut still = EnergyTotals::start(&step(100.0, 0.0));
        for (k, e) in [90.0, 95.0].into_iter().enumerate() {
            still.add(&step(e, 0.0), k as f64);
        }
        assert_eq!((still.bodies_stopped_t, still.fluid_max_rise_after_bodies_stop), (None, 0.0));
    }

    #[test]
    fn split_work_adds_up_to_the_kinetic_energy_change() {
        let mut s = Sums::default();
        let m = 0.4;
        let ua: Vec<[f64; 2]> = (0..5000).map(|i| [(i as f64 * 0.37).sin(), (i as f64 * 0.11).cos()]).collect();
        let (a, dt) = ([0.3, -9.81], 1e-3);
        let ub: Vec<[f64; 2]> = ua
            .iter()
            .enumerate()
            .map(|(i, u)| [u[0] + dt * a[0] + 1e-3 * (i as f64).sin(), u[1] + dt * a[1]])
            .collect();
        let [wk, wr] = s.split_work(m, &ua, &ub, a, dt);
        let dke = kinetic(m, &ub) - kinetic(m, &ua);
        assert!((wk + wr - dke).abs() < 1e-12 * kinetic(m, &ua), "{wk} + {wr} vs {dke}");
        let uc: Vec<[f64; 2]> = ua.iter().map(|u| [u[0] + dt * a[0], u[1] + dt * a[1]]).collect();
        let [wk, wr] = s.split_work(m, &ua, &uc, a, dt);
        assert!(wr.abs() < 1e-12 * wk.abs(), "pure gravity kick booked as other work: {wr}");
        let [ke, pe] = s.energy(m, [0.0, -9.81], &ua, &[[0.0, 2.0]; 5000]);
        assert!((ke - kinetic(m, &ua)).abs() < 1e-12 * ke);
        assert!((pe - 5000.0 * m * 9.81 * 2.0).abs() < 1e-9);
    }

    /// Chunked sums do not depend on the thread pool.
    #[test]
    fn sums_are_independent_of_threads() {
        let f = |i: usize| [((i as f64) * 0.1).sin() * 1e-3, (i as f64).sqrt()];
        let run = |n| {
            rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap().install(|| Sums::default().sum2(100_000, f))
        };
        let (one, two) = (run(1), run(2));
        assert_eq!((one[0].to_bits(), one[1].to_bits()), (two[0].to_bits(), two[1].to_bits()));
    }
}
