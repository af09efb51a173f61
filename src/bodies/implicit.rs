//! The body's step with its added mass solved implicitly.
//!
//! The fluid's load depends on the body's acceleration over the step a (through the walls'
//! Neumann condition ∂P/∂n = ρ(g − a_w)·n), linearly: F(a) = F₁ + K (a − a_prev), F₁ the load
//! of the pressure solved with last step's acceleration a_prev and K (≈ −M_added) its response
//! (`isph::added_mass`). Fed back explicitly, a light body whose added mass exceeds its own
//! mass is unstable (each step's force answers last step's acceleration with the opposite
//! sign, amplified). Here a is solved so that Rapier's step, driven by F(a), gives back a:
//! a fixed point of a ↦ Rapier(F₁ + K(a − a_prev)), iterated with the preconditioner
//! (M + M_a)⁻¹ M, M_a = −sym(K), which solves the unconstrained body in one pass, and Aitken's
//! relaxation for what it does not know: contacts and friction, which Rapier keeps.
//! Every pass restarts Rapier from the state at the start of the step.

use super::*;

/// How the implicit body step went.
#[derive(Clone, Copy, Debug, Default)]
pub struct ImplicitStep {
    /// Rapier steps tried.
    pub iterations: usize,
    /// Whether the acceleration converged within the tolerance.
    pub converged: bool,
    /// The last change of the acceleration, relative to |g| + |a|.
    pub change: f64,
}

impl Bodies {
    /// Whether block k's rotation is locked (its rotational degree of freedom is not solved).
    pub fn rotation_locked(&self, k: usize) -> bool {
        self.rigid_bodies[self.blocks[k].handle].locked_axes().contains(LockedAxes::ROTATION_LOCKED)
    }

    /// Whether block k is free (Rapier integrates it) rather than prescribed.
    pub fn is_dynamic(&self, k: usize) -> bool {
        matches!(self.blocks[k].motion, Motion::Dynamic)
    }

    /// Advances the blocks from t to t + dt with the fluid load
    /// F_k = F₁,k + Σ_l K_kl (a_l − a_prev,l), the accelerations a = (A_x, A_y, α) over the
    /// step solved with it (see the module). `k` is the 3n × 3n response matrix, row-major,
    /// its rows and columns ordered (block, x / y / rotation); `a_prev` the accelerations F₁
    /// was computed with. On return the blocks' states carry the solved a (`BodyState::acc`,
    /// `alpha`) and their ledgers the load that drove them.
    #[allow(clippy::too_many_arguments)]
    pub fn step_implicit(
        &mut self,
        t: f64,
        dt: f64,
        substeps: usize,
        f1: &[FluidLoad],
        k: &[f64],
        a_prev: &[[f64; 3]],
        tol: f64,
        max_iter: usize,
    ) -> Result<ImplicitStep, BodyError> {
        let n = self.blocks.len();
        if f1.len() != n || a_prev.len() != n || k.len() != 9 * n * n {
            return Err(BodyError::Invalid {
                what: format!(
                    "implicit step: {} loads, {} accelerations, {} response entries for {n} blocks",
                    f1.len(),
                    a_prev.len(),
                    k.len()
                ),
            });
        }
        let m3 = 3 * n;
        // The preconditioner J = (M + M_a)⁻¹ M per block; identity for prescribed blocks,
        // whose acceleration is the law's whatever the load.
        let mut jac = vec![[0.0; 9]; n];
        for (b, j) in jac.iter_mut().enumerate() {
            *j = if self.is_dynamic(b) {
                let (m, i) = (self.mass(b), self.inertia(b));
                let mdiag = [m, m, i];
                let mut a = [0.0; 9];
                for r in 0..3 {
                    for c in 0..3 {
                        let kk = 0.5 * (k[(3 * b + r) * m3 + 3 * b + c] + k[(3 * b + c) * m3 + 3 * b + r]);
                        a[3 * r + c] = -kk + if r == c { mdiag[r] } else { 0.0 };
                    }
                }
                let inv = inverse3(&a).unwrap_or([1.0 / m, 0.0, 0.0, 0.0, 1.0 / m, 0.0, 0.0, 0.0, 1.0 / i]);
                let mut out = [0.0; 9];
                for r in 0..3 {
                    for c in 0..3 {
                        out[3 * r + c] = inv[3 * r + c] * mdiag[c];
                    }
                }
                out
            } else {
                [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
            };
        }
        let start = self.snapshot();
        let v0: Vec<(Vec2, f64)> = self.blocks.iter().map(|b| (b.state.vel, b.state.omega)).collect();
        let g = (self.gravity.x * self.gravity.x + self.gravity.y * self.gravity.y).sqrt();
        let mut a: Vec<f64> = a_prev.iter().flatten().copied().collect();
        let mut loads = f1.to_vec();
        let mut out = ImplicitStep::default();
        let (mut z, mut z_old, mut omega) = (vec![0.0; m3], vec![0.0; m3], 1.0);
        for it in 1..=max_iter.max(1) {
            if it > 1 {
                self.restore(&start)?;
            }
            for (b, l) in loads.iter_mut().enumerate() {
                let mut d = [0.0; 3];
                for (r, dr) in d.iter_mut().enumerate() {
                    *dr = (0..m3).map(|c| k[(3 * b + r) * m3 + c] * (a[c] - a_prev[c / 3][c % 3])).sum();
                }
                *l = FluidLoad {
                    pressure: [f1[b].pressure[0] + d[0], f1[b].pressure[1] + d[1]],
                    viscous: f1[b].viscous,
                    torque: f1[b].torque + d[2],
                };
            }
            self.step(t, dt, substeps, &loads)?;
            let mut change: f64 = 0.0;
            for b in 0..n {
                let s = self.blocks[b].state;
                let got = [(s.vel[0] - v0[b].0[0]) / dt, (s.vel[1] - v0[b].0[1]) / dt, (s.omega - v0[b].1) / dt];
                let r: Vec<f64> = (0..3).map(|c| got[c] - a[3 * b + c]).collect();
                let scale = g + (a[3 * b] * a[3 * b] + a[3 * b + 1] * a[3 * b + 1]).sqrt();
                for c in 0..3 {
                    z[3 * b + c] = (0..3).map(|q| jac[b][3 * c + q] * r[q]).sum();
                    // The rotational part is measured on the translational scale too.
                    change = change.max(r[c].abs() / scale);
                }
            }
            out = ImplicitStep { iterations: it, converged: change <= tol, change };
            if out.converged {
                break;
            }
            // Aitken's dynamic relaxation (Irons & Tuck 1969; Küttler & Wall 2008):
            // ω_k = −ω_{k−1} z_{k−1}·(z_k − z_{k−1}) / |z_k − z_{k−1}|², on the preconditioned
            // residual z = J r, so that contacts and friction, which J does not know, do not
            // slow the iteration down to their contraction rate.
            if it > 1 {
                let (mut num, mut den) = (0.0, 0.0);
                for c in 0..m3 {
                    let dz = z[c] - z_old[c];
                    num += z_old[c] * dz;
                    den += dz * dz;
                }
                if den > 0.0 {
                    omega = (-omega * num / den).clamp(-2.0, 2.0);
                }
            }
            for c in 0..m3 {
                a[c] += omega * z[c];
            }
            z_old.copy_from_slice(&z);
        }
        Ok(out)
    }
}

/// Inverse of a 3×3 matrix (row-major), None when it is singular.
fn inverse3(m: &[f64; 9]) -> Option<[f64; 9]> {
    let c = [
        m[4] * m[8] - m[5] * m[7],
        m[5] * m[6] - m[3] * m[8],
        m[3] * m[7] - m[4] * m[6],
        m[2] * m[7] - m[1] * m[8],
        m[0] * m[8] - m[2] * m[6],
        m[1] * m[6] - m[0] * m[7],
        m[1] * m[5] - m[2] * m[4],
        m[2] * m[3] - m[0] * m[5],
        m[0] * m[4] - m[1] * m[3],
    ];
    let det = m[0] * c[0] + m[1] * c[1] + m[2] * c[2];
    if !(det.is_finite() && det.abs() > 1e-300) {
        return None;
    }
    // inv = adj / det, adj = cofactor matrixᵀ.
    Some([c[0] / det, c[3] / det, c[6] / det, c[1] / det, c[4] / det, c[7] / det, c[2] / det, c[5] / det, c[8] / det])
}

#[cfg(test)]
mod tests {
    use super::inverse3;

    #[test]
    fn inverse3_inverts() {
        let m = [4.0, 1.0, 0.5, 1.0, 3.0, -0.2, 0.5, -0.2, 2.0];
        let inv = inverse3(&m).unwrap();
        for r in 0..3 {
            for c in 0..3 {
                let v: f64 = (0..3).map(|q| m[3 * r + q] * inv[3 * q + c]).sum();
                assert!((v - if r == c { 1.0 } else { 0.0 }).abs() < 1e-14, "({r},{c}) = {v}");
            }
        }
        assert!(inverse3(&[1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 0.0, 1.0]).is_none());
    }
}
