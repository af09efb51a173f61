//! SPH smoothing kernels in 2D.
//!
//! Both kernels have compact support of radius `2h`. The normalisation constants are the 2D
//! ones: cubic spline α = 10/(7πh²) (Monaghan 1992), Wendland C2 α = 7/(4πh²)
//! (Wendland 1995; Dehnen & Aly 2012 recommend h ≥ 1.5 dx for it).

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Which kernel function the solver uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum KernelKind {
    /// M4 cubic B-spline (Monaghan & Lattanzio 1985).
    #[default]
    CubicSpline,
    /// Wendland C2, free of the pairing instability.
    WendlandC2,
}

/// A kernel with a fixed smoothing length `h` (m); precomputes its constants.
#[derive(Clone, Copy, Debug)]
pub struct Kernel {
    pub kind: KernelKind,
    pub h: f64,
    alpha: f64,
    inv_h: f64,
}

impl Kernel {
    pub fn new(kind: KernelKind, h: f64) -> Self {
        let alpha = match kind {
            KernelKind::CubicSpline => 10.0 / (7.0 * PI * h * h),
            KernelKind::WendlandC2 => 7.0 / (4.0 * PI * h * h),
        };
        Kernel { kind, h, alpha, inv_h: 1.0 / h }
    }

    /// Support radius 2h (m).
    #[inline]
    pub fn support(&self) -> f64 {
        2.0 * self.h
    }

    /// W(r, h).
    ///
    /// Cubic spline, q = r/h: α(1 − 1.5q² + 0.75q³) for q < 1, α·0.25(2 − q)³ for q < 2.
    /// Wendland C2: α(1 − q/2)⁴(2q + 1) for q < 2.
    #[inline]
    pub fn w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        match self.kind {
            KernelKind::CubicSpline => {
                if q < 1.0 {
                    self.alpha * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
                } else if q < 2.0 {
                    let t = 2.0 - q;
                    self.alpha * 0.25 * t * t * t
                } else {
                    0.0
                }
            }
            KernelKind::WendlandC2 => {
                if q < 2.0 {
                    let t = 1.0 - 0.5 * q;
                    self.alpha * t * t * t * t * (2.0 * q + 1.0)
                } else {
                    0.0
                }
            }
        }
    }

    /// dW/dr divided by r, so that ∇_i W_ij = r_ij · f(r) with r_ij = r_i − r_j.
    ///
    /// Dividing by r analytically keeps the gradient finite (zero) at r = 0.
    #[inline]
    pub fn grad_over_r(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        let a = self.alpha * self.inv_h * self.inv_h;
        match self.kind {
            KernelKind::CubicSpline => {
                if q < 1.0 {
                    // d/dq (1 − 1.5q² + 0.75q³) = −3q + 2.25q²; divided by q.
                    a * (-3.0 + 2.25 * q)
                } else if q < 2.0 {
                    let t = 2.0 - q;
                    -a * 0.75 * t * t / q
                } else {
                    0.0
                }
            }
            KernelKind::WendlandC2 => {
                if q < 2.0 {
                    // d/dq (1 − q/2)⁴(2q + 1) = −5q(1 − q/2)³.
                    let t = 1.0 - 0.5 * q;
                    -a * 5.0 * t * t * t
                } else {
                    0.0
                }
            }
        }
    }

    /// (W(r), dW/dr / r) together, as `w` and `grad_over_r` give them bit for bit. Both
    /// pieces of the cubic spline are computed and one is selected, so the neighbour search,
    /// which calls this for every pair, has no data-dependent branch to mispredict.
    #[inline(always)]
    pub fn w_and_grad_over_r(&self, r: f64) -> (f64, f64) {
        let q = r * self.inv_h;
        let a = self.alpha * self.inv_h * self.inv_h;
        match self.kind {
            KernelKind::CubicSpline => {
                let inner = (self.alpha * (1.0 - 1.5 * q * q + 0.75 * q * q * q), a * (-3.0 + 2.25 * q));
                let t = 2.0 - q;
                let outer = (self.alpha * 0.25 * t * t * t, -a * 0.75 * t * t / q);
                let (w, g) = if q < 1.0 { inner } else { outer };
                if q < 2.0 {
                    (w, g)
                } else {
                    (0.0, 0.0)
                }
            }
            KernelKind::WendlandC2 => {
                let t = 1.0 - 0.5 * q;
                let (w, g) = (self.alpha * t * t * t * t * (2.0 * q + 1.0), -a * 5.0 * t * t * t);
                if q < 2.0 {
                    (w, g)
                } else {
                    (0.0, 0.0)
                }
            }
        }
    }

    /// M_xx = Σ_j V_j (x_j − x_i) ∂W_ij/∂x_i on a full square lattice of spacing `dx`
    /// (V = dx²): the factor by which the uncorrected SPH gradient and divergence over-
    /// or under-estimate a linear field there (1.0105 for the cubic spline at h = 1.3 dx).
    /// Dividing both by it makes them exact for linear fields on the lattice while keeping
    /// them each other's negative adjoint.
    pub fn lattice_moment(&self, dx: f64) -> f64 {
        let n = (self.support() / dx).ceil() as i32 + 1;
        let mut m = 0.0;
        for a in -n..=n {
            for b in -n..=n {
                let (x, y) = (a as f64 * dx, b as f64 * dx);
                let r = (x * x + y * y).sqrt();
                if r > 0.0 {
                    m -= dx * dx * x * x * self.grad_over_r(r);
                }
            }
        }
        m
    }

    /// W at the lattice spacing `dx`, for Shepard-style normalisations.
    pub fn w0(&self) -> f64 {
        self.w(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lattice moment is 1 to within a few per cent, and independent of dx at fixed h/dx.
    #[test]
    fn lattice_moment_of_the_cubic_spline() {
        let m = Kernel::new(KernelKind::CubicSpline, 1.3 * 0.02).lattice_moment(0.02);
        assert!((m - 1.01054).abs() < 1e-4, "{m}");
        let m2 = Kernel::new(KernelKind::CubicSpline, 1.3 * 0.5).lattice_moment(0.5);
        assert!((m - m2).abs() < 1e-12);
    }

    fn kernels() -> [Kernel; 2] {
        [Kernel::new(KernelKind::CubicSpline, 0.013), Kernel::new(KernelKind::WendlandC2, 0.015)]
    }

    #[test]
    fn integrates_to_one() {
        for k in kernels() {
            // ∫W dA = ∫ 2πr W(r) dr by Simpson's rule.
            let n = 20_000;
            let hstep = k.support() / n as f64;
            let f = |r: f64| 2.0 * PI * r * k.w(r);
            let mut s = f(0.0) + f(k.support());
            for i in 1..n {
                s += f(i as f64 * hstep) * if i % 2 == 1 { 4.0 } else { 2.0 };
            }
            let integral = s * hstep / 3.0;
            assert!((integral - 1.0).abs() < 1e-6, "{:?}: ∫W = {integral}", k.kind);
        }
    }

    #[test]
    fn compact_support_and_gradient_matches_finite_difference() {
        for k in kernels() {
            // At exactly r = 2h rounding of r/h can leave a denormal-sized value.
            assert!(k.w(k.support()) < 1e-30);
            assert_eq!(k.w(k.support() * (1.0 + 1e-12)), 0.0);
            assert_eq!(k.w(2.5 * k.h), 0.0);
            assert_eq!(k.grad_over_r(2.01 * k.h), 0.0);
            for i in 1..40 {
                let r = i as f64 * 0.05 * k.h;
                let e = 1e-7 * k.h;
                let fd = (k.w(r + e) - k.w(r - e)) / (2.0 * e);
                let an = k.grad_over_r(r) * r;
                assert!((fd - an).abs() <= 1e-5 * k.alpha / k.h, "{:?} r/h={}", k.kind, r / k.h);
            }
        }
    }

    #[test]
    fn paired_evaluation_is_bit_identical() {
        for k in kernels() {
            for i in 0..=4100 {
                let r = i as f64 * 1e-3 * k.support() * 0.5;
                let (w, g) = k.w_and_grad_over_r(r);
                assert_eq!((w.to_bits(), g.to_bits()), (k.w(r).to_bits(), k.grad_over_r(r).to_bits()), "r = {r}");
            }
        }
    }

    #[test]
    fn lattice_moments() {
        // On a square lattice of spacing dx: Σ V W ≈ 1, Σ V (x_j − x_i) ∂W/∂x ≈ 1, ∇·r ≈ 2.
        // The cubic spline at h = 1.3 dx misses the first moment by about 1 % (measured
        // 1.0105), which is why the pressure gradient is renormalised.
        let dx = 0.01;
        for (k, tol) in [
            (Kernel::new(KernelKind::CubicSpline, 1.3 * dx), 0.015),
            (Kernel::new(KernelKind::WendlandC2, 1.5 * dx), 0.01),
        ] {
            let v = dx * dx;
            let (mut s0, mut sxx, mut div) = (0.0, 0.0, 0.0);
            for a in -5i32..=5 {
                for b in -5i32..=5 {
                    let (x, y) = (a as f64 * dx, b as f64 * dx);
                    let r = (x * x + y * y).sqrt();
                    s0 += v * k.w(r);
                    // ∇_i W_ij with r_ij = r_i − r_j = −(x, y).
                    let f = k.grad_over_r(r);
                    let (gx, gy) = (-x * f, -y * f);
                    sxx += v * x * gx;
                    div += v * (x * gx + y * gy);
                }
            }
            assert!((s0 - 1.0).abs() < tol, "{:?} ΣVW = {s0}", k.kind);
            assert!((sxx - 1.0).abs() < tol, "{:?} ΣV x ∂W/∂x = {sxx}", k.kind);
            assert!((div - 2.0).abs() < 2.0 * tol, "{:?} ∇·r = {div}", k.kind);
        }
    }
}
