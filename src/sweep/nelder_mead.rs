//! Bounded Nelder–Mead simplex minimisation on the unit box [0, 1]ⁿ.
//!
//! The method of Nelder & Mead (1965), "A simplex method for function minimization",
//! Computer Journal 7, 308–313, with the standard coefficients and ordering rules of
//! Lagarias, Reeds, Wright & Wright (1998), "Convergence properties of the Nelder–Mead simplex
//! method in low dimensions", SIAM J. Optim. 9, 112–147: reflection ρ = 1, expansion χ = 2,
//! contraction γ = ½, shrink σ = ½. Derivative-free, so it suits objectives computed from
//! simulations. Bounds: every trial point is reflected back into the box at a face it
//! crosses (x < 0 → −x, x > 1 → 2 − x), then clamped.

/// Stopping rules.
#[derive(Clone, Copy, Debug)]
pub struct NmOptions {
    /// Most function evaluations.
    pub max_evals: usize,
    /// Stop when the simplex's largest vertex distance from the best (∞-norm) is ≤ this ...
    pub x_tol: f64,
    /// ... and the largest |f − f_best| over the simplex is ≤ this (`INFINITY`: x alone).
    pub f_tol: f64,
    /// Edge of the initial simplex (along each axis from the start, inward at a face).
    pub initial_step: f64,
}

impl Default for NmOptions {
    fn default() -> Self {
        NmOptions { max_evals: 40, x_tol: 1e-3, f_tol: f64::INFINITY, initial_step: 0.2 }
    }
}

/// The outcome: best point and value, evaluations used, and whether the tolerances were met.
#[derive(Clone, Debug)]
pub struct NmResult {
    pub x: Vec<f64>,
    pub f: f64,
    pub evals: usize,
    pub converged: bool,
}

/// Reflects `x` into [0, 1] at a face it crosses, then clamps.
pub fn into_box(x: &mut [f64]) {
    for v in x.iter_mut() {
        if *v < 0.0 {
            *v = -*v;
        }
        if *v > 1.0 {
            *v = 2.0 - *v;
        }
        *v = v.clamp(0.0, 1.0);
    }
}

/// Minimises `f` over [0, 1]ⁿ from `x0`. `f` may return `+∞` for a point that cannot be
/// evaluated (it then ranks last).
pub fn minimise(mut f: impl FnMut(&[f64]) -> f64, x0: &[f64], o: &NmOptions) -> NmResult {
    let n = x0.len();
    let mut evals = 0usize;
    let mut eval = |x: &[f64], evals: &mut usize| {
        *evals += 1;
        let v = f(x);
        if v.is_nan() {
            f64::INFINITY
        } else {
            v
        }
    };
    let mut start = x0.to_vec();
    into_box(&mut start);
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(n + 1);
    let f0 = eval(&start, &mut evals);
    simplex.push((start.clone(), f0));
    for i in 0..n {
        let mut x = start.clone();
        x[i] = if x[i] + o.initial_step <= 1.0 { x[i] + o.initial_step } else { x[i] - o.initial_step };
        into_box(&mut x);
        let fx = eval(&x, &mut evals);
        simplex.push((x, fx));
    }
    let mut converged = false;
    while evals < o.max_evals {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let best = simplex[0].clone();
        let size = simplex[1..]
            .iter()
            .map(|(x, _)| x.iter().zip(&best.0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        let spread = simplex[1..].iter().map(|(_, v)| (v - best.1).abs()).fold(0.0, f64::max);
        if size <= o.x_tol && spread <= o.f_tol {
            converged = true;
            break;
        }
        // Centroid of all vertices but the worst.
        let mut c = vec![0.0; n];
        for (x, _) in &simplex[..n] {
            for (ci, xi) in c.iter_mut().zip(x) {
                *ci += xi / n as f64;
            }
        }
        let worst = simplex[n].clone();
        let along = |t: f64| {
            let mut p: Vec<f64> = c.iter().zip(&worst.0).map(|(ci, wi)| ci + t * (ci - wi)).collect();
            into_box(&mut p);
            p
        };
        let xr = along(1.0);
        let fr = eval(&xr, &mut evals);
        if fr < simplex[0].1 {
            let xe = along(2.0);
            let fe = if evals < o.max_evals { eval(&xe, &mut evals) } else { f64::INFINITY };
            simplex[n] = if fe < fr { (xe, fe) } else { (xr, fr) };
            continue;
        }
        if fr < simplex[n - 1].1 {
            simplex[n] = (xr, fr);
            continue;
        }
        if evals >= o.max_evals {
            break;
        }
        // Contraction: outside when the reflected point beats the worst, else inside.
        let outside = fr < worst.1;
        let xc = along(if outside { 0.5 } else { -0.5 });
        let fc = eval(&xc, &mut evals);
        if (outside && fc <= fr) || (!outside && fc < worst.1) {
            simplex[n] = (xc, fc);
            continue;
        }
        // Shrink towards the best vertex.
        for vertex in simplex.iter_mut().skip(1) {
            if evals >= o.max_evals {
                break;
            }
            let x: Vec<f64> = vertex.0.iter().zip(&best.0).map(|(a, b)| b + 0.5 * (a - b)).collect();
            let v = eval(&x, &mut evals);
            *vertex = (x, v);
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (x, f) = simplex.swap_remove(0);
    NmResult { x, f, evals, converged }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_quadratic_minimum_in_2d() {
        let f = |x: &[f64]| (x[0] - 0.3).powi(2) + 4.0 * (x[1] - 0.7).powi(2);
        let r =
            minimise(f, &[0.9, 0.1], &NmOptions { max_evals: 200, x_tol: 1e-5, f_tol: 1e-10, ..Default::default() });
        assert!(r.converged, "{r:?}");
        assert!((r.x[0] - 0.3).abs() < 1e-3 && (r.x[1] - 0.7).abs() < 1e-3, "{r:?}");
    }

    #[test]
    fn one_dimensional_v_shape_and_a_minimum_on_the_bound() {
        let r = minimise(|x| (x[0] - 0.5).abs(), &[0.2], &NmOptions::default());
        assert!((r.x[0] - 0.5).abs() < 2e-3 && r.evals <= 40, "{r:?}");
        let r = minimise(|x| x[0], &[0.6], &NmOptions::default());
        assert!(r.x[0] < 2e-3, "{r:?}");
    }
}
