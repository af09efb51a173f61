//! Exact solutions that the verification tests compare runs with.

/// Monaghan's (1994) elliptical drop: an inviscid 2-D drop with a free surface (P = 0 on it)
/// and no body force, started as a disc of radius R with the strain u = A₀x, v = −A₀y. The
/// flow stays u = A(t)x, v = −A(t)y inside an ellipse of semi-axes a (along x) and b, with
///   dA/dt = A²(b² − a²)/(a² + b²),  da/dt = A a,  db/dt = −A b
/// (the Euler equations give P = P₀ − ρ/2[(Ȧ + A²)x² + (A² − Ȧ)y²], and P = 0 on the ellipse
/// fixes Ȧ). Volume is kept, a b = R², and so is the kinetic energy, ρπ a b A²(a² + b²)/8.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EllipticalDrop {
    /// Strain rate A (1/s).
    pub a_rate: f64,
    /// Semi-axis along x (m).
    pub a: f64,
    /// Semi-axis along y (m).
    pub b: f64,
}

impl EllipticalDrop {
    /// The state at time t, by classical Runge–Kutta with steps of at most 1e-3/A₀ (the
    /// solution is smooth: 1e-3/A₀ keeps a b = R² to 1e-12).
    pub fn at(a0: f64, radius: f64, t: f64) -> Self {
        let f = |y: [f64; 3]| {
            let [a_r, a, b] = y;
            [a_r * a_r * (b * b - a * a) / (a * a + b * b), a_r * a, -a_r * b]
        };
        let mut y = [a0, radius, radius];
        let n = ((t.abs() * a0.abs() / 1e-3).ceil() as usize).max(1);
        let h = t / n as f64;
        let add = |y: [f64; 3], k: [f64; 3], s: f64| [y[0] + s * k[0], y[1] + s * k[1], y[2] + s * k[2]];
        for _ in 0..n {
            let k1 = f(y);
            let k2 = f(add(y, k1, 0.5 * h));
            let k3 = f(add(y, k2, 0.5 * h));
            let k4 = f(add(y, k3, h));
            for d in 0..3 {
                y[d] += h / 6.0 * (k1[d] + 2.0 * k2[d] + 2.0 * k3[d] + k4[d]);
            }
        }
        EllipticalDrop { a_rate: y[0], a: y[1], b: y[2] }
    }

    /// Kinetic energy per unit width (J/m) of the drop at density ρ.
    pub fn kinetic_energy(&self, rho: f64) -> f64 {
        rho * std::f64::consts::PI * self.a * self.b * self.a_rate.powi(2) * (self.a * self.a + self.b * self.b) / 8.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Volume and kinetic energy are invariants of the ODE; Monaghan's case (R = 1 m,
    /// A₀ = 100/s) reaches a = 1.94 m by t = 0.0076 s, and a slower drop is the same flow
    /// in time scaled by A₀.
    #[test]
    fn drop_keeps_volume_and_energy() {
        let s0 = EllipticalDrop::at(100.0, 1.0, 0.0);
        let s = EllipticalDrop::at(100.0, 1.0, 0.0076);
        assert!((s.a * s.b - 1.0).abs() < 1e-10, "{s:?}");
        assert!((s.kinetic_energy(1000.0) / s0.kinetic_energy(1000.0) - 1.0).abs() < 1e-10);
        assert!((s.a - 1.9445).abs() < 1e-3 && (s.b - 0.5143).abs() < 1e-3, "{s:?}");
        let slow = EllipticalDrop::at(1.0, 1.0, 0.76);
        assert!((slow.a - s.a).abs() < 1e-9 && (slow.a_rate * 100.0 - s.a_rate).abs() < 1e-7, "{slow:?}");
        // The disc: ∫ρ/2 A₀²r² dA = ρπR⁴A₀²/4.
        assert!((s0.kinetic_energy(1000.0) - 1000.0 * std::f64::consts::PI * 1e4 / 4.0).abs() < 1e-6);
    }
}
