//! Viscosity laws μ(γ̇) for the fluid, γ̇ = sqrt(2 D:D) the shear rate. The solver's side (the
//! shear rate from the SPH velocity gradient, the pair viscosity, the time-step limit and the
//! implicit viscous step) is `isph::viscous`.

use crate::scene::Rheology;

/// Effective dynamic viscosity (Pa·s) at shear rate `gamma_dot` (1/s).
///
/// Power law μ = K γ̇^(n−1); Bingham–Papanastasiou μ = μ_p + τ_y(1 − e^(−mγ̇))/γ̇
/// (Papanastasiou 1987); Herschel–Bulkley regularised the same way. Non-Newtonian values are
/// capped at `mu_max`: the viscosity of the unyielded material, and of a power-law fluid
/// where γ̇ → 0 (shear-thinning n < 1).
pub fn viscosity(law: &Rheology, mu_newtonian: f64, gamma_dot: f64) -> f64 {
    let g = gamma_dot.max(1e-12);
    let yield_part = |tau_y: f64, m: f64| tau_y * (1.0 - (-m * g).exp()) / g;
    match *law {
        Rheology::Newtonian => mu_newtonian,
        Rheology::PowerLaw { k, n, mu_max } => (k * g.powf(n - 1.0)).min(mu_max),
        Rheology::BinghamPapanastasiou { mu_p, tau_y, m, mu_max } => (mu_p + yield_part(tau_y, m)).min(mu_max),
        Rheology::HerschelBulkley { k, n, tau_y, m, mu_max } => {
            (k * g.powf(n - 1.0) + yield_part(tau_y, m)).min(mu_max)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits() {
        let b = Rheology::BinghamPapanastasiou { mu_p: 0.1, tau_y: 10.0, m: 1000.0, mu_max: 1e3 };
        // High shear: μ → μ_p + τ_y/γ̇.
        assert!((viscosity(&b, 0.0, 100.0) - (0.1 + 0.1)).abs() < 1e-9);
        // Zero shear: regularised value m τ_y, capped.
        assert!((viscosity(&b, 0.0, 0.0) - 1e3).abs() < 1e-6);
        let p = Rheology::PowerLaw { k: 2.0, n: 1.0, mu_max: 10.0 };
        assert_eq!(viscosity(&p, 0.0, 5.0), 2.0);
        assert_eq!(viscosity(&Rheology::Newtonian, 1e-3, 5.0), 1e-3);
    }
}
