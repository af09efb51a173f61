//! Solver-level tests (matrix generators in `testmats`).

use super::testmats::*;
use super::*;

fn params(pc: Preconditioner, method: Method, tol: f64) -> SolveParams {
    SolveParams { tol, method, preconditioner: pc, ..SolveParams::default() }
}

/// Independent residual check with a plain spmv.
fn rel_residual(a: &CsrMatrix, b: &[f64], x: &[f64]) -> f64 {
    let mut ax = vec![0.0; b.len()];
    a.spmv(x, &mut ax);
    let num: f64 = ax.iter().zip(b).map(|(p, q)| (p - q) * (p - q)).sum::<f64>().sqrt();
    num / b.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn solve(a: &CsrMatrix, b: &[f64], p: &SolveParams) -> (Vec<f64>, SolveInfo) {
    let mut x = vec![0.0; b.len()];
    let info = PressureSolver::new().solve(a, b, &mut x, p).expect("solve failed");
    (x, info)
}

#[test]
fn grid_pcg_jacobi_and_amg_converge() {
    let a = grid_laplacian(64, true);
    assert!(a.is_symmetric(1e-14));
    let b = rhs(a.nrows, 1);
    for pc in [Preconditioner::Jacobi, Preconditioner::Amg] {
        let (x, info) = solve(&a, &b, &params(pc, Method::Cg, 1e-6));
        let rr = rel_residual(&a, &b, &x);
        assert!(info.converged && rr <= 1e-6, "{pc:?}: {info:?} true {rr}");
        assert!((rr - info.relative_residual).abs() <= 1e-3 * rr + 1e-15, "reported residual must be the true one");
    }
}

#[test]
fn grid_matches_dense_solve() {
    let a = grid_laplacian(12, true);
    let b = rhs(a.nrows, 2);
    let xd = dense_solve(&a, &b).unwrap();
    let nd = xd.iter().map(|v| v * v).sum::<f64>().sqrt();
    for pc in [Preconditioner::Jacobi, Preconditioner::Amg] {
        let mut p = params(pc, Method::Cg, 1e-13);
        p.amg.max_coarse = 20; // force a real hierarchy on this small grid
        let (x, _) = solve(&a, &b, &p);
        let err = x.iter().zip(&xd).map(|(u, v)| (u - v) * (u - v)).sum::<f64>().sqrt() / nd;
        assert!(err <= 1e-8, "{pc:?}: relative error {err}");
    }
}

fn sph_iterations(side: usize, pc: Preconditioner, sm: Smoother) -> (usize, SolveInfo, usize) {
    let a = sph_laplacian(side, side, 7, true);
    let b = rhs(a.nrows, 3);
    let mut p = params(pc, Method::Cg, 1e-6);
    p.amg.smoother = sm;
    let mut s = PressureSolver::new();
    let mut x = vec![0.0; a.nrows];
    let info = s.solve(&a, &b, &mut x, &p).unwrap();
    assert!(rel_residual(&a, &b, &x) <= 1e-6);
    (a.nrows, info, s.amg().num_levels())
}

#[test]
fn sph_amg_iterations_stay_flat() {
    let mut its = Vec::new();
    for side in [32, 64, 128, 256] {
        let (n, info, lev) = sph_iterations(side, Preconditioner::Amg, AmgParams::default().smoother);
        eprintln!(
            "SPH n={n:6} AMG-PCG its={:3} levels={lev} setup={:.4}s solve={:.4}s",
            info.iterations, info.setup_s, info.solve_s
        );
        its.push(info.iterations);
    }
    let growth = *its.last().unwrap() as f64 / its[0] as f64;
    assert!(growth <= 1.5, "AMG iteration growth {growth}: {its:?}");
}

#[test]
fn all_smoothers_converge_on_sph() {
    for sm in [Smoother::Jacobi, Smoother::Chebyshev, Smoother::SymGaussSeidel] {
        let (_, info, _) = sph_iterations(64, Preconditioner::Amg, sm);
        eprintln!("smoother {sm:?}: {} its", info.iterations);
        assert!(info.iterations < 60, "{sm:?}: {info:?}");
    }
}

#[test]
fn amg_is_robust_to_strength_threshold() {
    // Too large a θ for the stencil must not make nodes drop out of the
    // coarse space (that once cost 20× more iterations).
    for a in [grid_laplacian(96, true), sph_laplacian(96, 96, 21, true)] {
        let b = rhs(a.nrows, 12);
        for th in [0.0, 0.04, 0.08, 0.15, 0.25, 0.5] {
            let mut p = params(Preconditioner::Amg, Method::Cg, 1e-6);
            p.amg.strength_threshold = th;
            let (x, info) = solve(&a, &b, &p);
            assert!(rel_residual(&a, &b, &x) <= 1e-6);
            assert!(info.iterations <= 40, "theta {th}: {info:?}");
        }
    }
}

#[test]
fn bicgstab_nonsymmetric_converges() {
    let a = convection_diffusion(48, 0.8);
    assert!(!a.is_symmetric(1e-12));
    let b = rhs(a.nrows, 4);
    for pc in [Preconditioner::Jacobi, Preconditioner::Amg] {
        let (x, info) = solve(&a, &b, &params(pc, Method::BiCgStab, 1e-8));
        let rr = rel_residual(&a, &b, &x);
        eprintln!("BiCGSTAB {pc:?}: {} its, rel {rr:.2e}", info.iterations);
        assert!(info.converged && rr <= 1e-8, "{pc:?} {info:?} {rr}");
    }
    // BiCGSTAB also handles the symmetric case.
    let a = sph_laplacian(40, 40, 5, true);
    let b = rhs(a.nrows, 5);
    let (x, _) = solve(&a, &b, &params(Preconditioner::Amg, Method::BiCgStab, 1e-6));
    assert!(rel_residual(&a, &b, &x) <= 1e-6);
}

#[test]
fn warm_start_takes_fewer_iterations() {
    let a = sph_laplacian(80, 80, 9, true);
    let b = rhs(a.nrows, 6);
    for pc in [Preconditioner::Jacobi, Preconditioner::Amg] {
        let p = params(pc, Method::Cg, 1e-6);
        let mut s = PressureSolver::new();
        let mut x = vec![0.0; a.nrows];
        let cold = s.solve(&a, &b, &mut x, &p).unwrap();
        let b2: Vec<f64> = b.iter().enumerate().map(|(i, v)| v * (1.0 + 1e-3 * ((i % 7) as f64 - 3.0))).collect();
        let warm = s.solve(&a, &b2, &mut x, &p).unwrap();
        assert!(rel_residual(&a, &b2, &x) <= 1e-6);
        eprintln!("{pc:?}: cold {} warm {}", cold.iterations, warm.iterations);
        assert!(warm.iterations < cold.iterations, "{pc:?}: cold {cold:?} warm {warm:?}");
    }
}

#[test]
fn zero_rhs_nan_and_max_iter() {
    let a = grid_laplacian(20, true);
    let mut s = PressureSolver::new();
    let p = SolveParams::default();
    let mut x = vec![1.0; a.nrows];
    let info = s.solve(&a, &vec![0.0; a.nrows], &mut x, &p).unwrap();
    assert!(info.converged && info.iterations == 0 && x.iter().all(|v| *v == 0.0));

    let mut b = rhs(a.nrows, 7);
    b[17] = f64::NAN;
    assert!(matches!(s.solve(&a, &b, &mut x, &p), Err(SolveError::NotFinite { .. })));
    let mut x = vec![0.0; a.nrows];
    x[3] = f64::INFINITY;
    assert!(matches!(s.solve(&a, &rhs(a.nrows, 7), &mut x, &p), Err(SolveError::NotFinite { .. })));

    let b = rhs(a.nrows, 7);
    for method in [Method::Cg, Method::BiCgStab] {
        let mut x = vec![0.0; a.nrows];
        let p = SolveParams {
            max_iter: 3,
            tol: 1e-12,
            method,
            preconditioner: Preconditioner::Jacobi,
            ..SolveParams::default()
        };
        match s.solve(&a, &b, &mut x, &p) {
            Err(SolveError::NoConvergence { iterations, relative_residual }) => {
                assert_eq!(iterations, 3);
                let rr = rel_residual(&a, &b, &x);
                assert!((relative_residual - rr).abs() <= 1e-9 * rr && rr > 1e-12);
            }
            other => panic!("{method:?}: expected NoConvergence, got {other:?}"),
        }
    }
    let mut x = vec![0.0; 3];
    assert!(matches!(s.solve(&a, &b, &mut x, &p), Err(SolveError::DimensionMismatch { .. })));
}

#[test]
fn consistent_singular_system_converges() {
    for a in [grid_laplacian(40, false), sph_laplacian(40, 40, 11, false)] {
        let mut b = rhs(a.nrows, 8);
        let mean = b.iter().sum::<f64>() / b.len() as f64;
        b.iter_mut().for_each(|v| *v -= mean);
        for pc in [Preconditioner::Jacobi, Preconditioner::Amg] {
            let (x, info) = solve(&a, &b, &params(pc, Method::Cg, 1e-8));
            assert!(rel_residual(&a, &b, &x) <= 1e-8, "{pc:?}: {info:?}");
        }
    }
}

#[test]
fn deterministic_across_thread_counts() {
    let a = sph_laplacian(150, 150, 13, true);
    let b = rhs(a.nrows, 9);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let mut x = vec![0.0; a.nrows];
            let i = PressureSolver::new().solve(&a, &b, &mut x, &SolveParams::default()).unwrap();
            (x, i.iterations)
        })
    };
    let (x1, i1) = run(1);
    let (x3, i3) = run(3);
    assert_eq!(i1, i3);
    assert!(x1.iter().zip(&x3).all(|(u, v)| u.to_bits() == v.to_bits()));
}

#[test]
fn jacobi_relax_reduces_residual() {
    let a = sph_laplacian(30, 30, 3, true);
    let b = rhs(a.nrows, 10);
    let mut x = vec![0.0; a.nrows];
    let info = jacobi_relax(&a, &b, &mut x, 0.6, 50, 1e-12);
    assert_eq!(info.iterations, 50);
    assert!(info.relative_residual < 0.5 && !info.converged);
    assert!((info.relative_residual - rel_residual(&a, &b, &x)).abs() < 1e-12);
    let mut x = vec![0.0; a.nrows];
    let info = jacobi_relax(&a, &b, &mut x, 0.6, 100_000, 1e-3);
    assert!(info.converged && info.relative_residual <= 1e-3 && info.iterations < 100_000);
}

#[test]
fn reuse_across_sizes_and_params_serde_defaults() {
    let mut s = PressureSolver::new();
    for side in [60, 20, 90, 60] {
        let a = sph_laplacian(side, side, side as u64, true);
        let b = rhs(a.nrows, 11);
        let mut x = vec![0.0; a.nrows];
        s.solve(&a, &b, &mut x, &SolveParams::default()).unwrap();
        assert!(rel_residual(&a, &b, &x) <= 1e-6);
    }
    let d = SolveParams::default();
    assert_eq!(d.tol, 1e-6);
    assert_eq!(d.max_iter, 2000);
    assert_eq!(d.method, Method::Cg);
    assert_eq!(d.preconditioner, Preconditioner::Amg);
}

/// Timing table: `cargo test --release -- --ignored --nocapture bench_table`
/// (set RAYON_NUM_THREADS to fix the thread count).
#[test]
#[ignore]
fn bench_table() {
    let sizes: Vec<usize> = std::env::var("BENCH_SIZES")
        .map(|v| v.split(',').map(|t| t.parse().unwrap()).collect())
        .unwrap_or(vec![32, 64, 128, 256, 512]);
    for (name, make) in [
        ("grid", (|s: usize| grid_laplacian(s, true)) as fn(usize) -> CsrMatrix),
        ("sph", |s: usize| sph_laplacian(s, s, 7, true)),
    ] {
        for &side in &sizes {
            let a = make(side);
            let b = rhs(a.nrows, 3);
            for pc in [Preconditioner::Jacobi, Preconditioner::Amg] {
                let p = SolveParams { max_iter: 100_000, ..params(pc, Method::Cg, 1e-6) };
                let mut s = PressureSolver::new();
                let mut x = vec![0.0; a.nrows];
                s.solve(&a, &b, &mut x, &p).unwrap(); // warm-up: buffers allocated
                x.iter_mut().for_each(|v| *v = 0.0);
                let i = s.solve(&a, &b, &mut x, &p).unwrap();
                let lv = s.amg().level_sizes();
                eprintln!(
                    "{name:4} n={:7} nnz={:8} {pc:?}: its={:4} setup={:8.4}s solve={:8.4}s total={:8.4}s rel={:.2e}{}",
                    a.nrows,
                    a.nnz(),
                    i.iterations,
                    i.setup_s,
                    i.solve_s,
                    i.setup_s + i.solve_s,
                    i.relative_residual,
                    if pc == Preconditioner::Amg {
                        format!(" levels={lv:?} phases={:.4?}", s.amg().phase_s)
                    } else {
                        String::new()
                    }
                );
            }
        }
    }
}

/// A hierarchy built for one matrix and retargeted at another (as the PPE reuses it between
/// time steps) must still give a symmetric positive-definite V-cycle and a converged solve
/// with the true residual below the tolerance, whatever the unknowns' correspondence.
#[test]
fn retargeted_hierarchy_still_solves_to_tolerance() {
    let a_old = sph_laplacian(60, 60, 1, true);
    let p = params(Preconditioner::Amg, Method::Cg, 1e-6);
    for (seed, side) in [(2u64, 60usize), (3, 56)] {
        let a = sph_laplacian(side, side, seed, true);
        let n = a.nrows;
        // Every 97th unknown is "new"; the others map onto old unknowns (in range, monotone).
        let old: Vec<u32> = (0..n).map(|r| if r % 97 == 3 { u32::MAX } else { (r * a_old.nrows / n) as u32 }).collect();
        let mut s = PressureSolver::new();
        let mut x = vec![0.0; a_old.nrows];
        s.solve(&a_old, &rhs(a_old.nrows, 5), &mut x, &p).unwrap();
        let b = rhs(n, 9);
        let mut x = vec![0.0; n];
        let info = s.solve_reusing(&a, &b, &mut x, &p, Some(&old)).unwrap();
        assert!(!info.rebuilt, "the hierarchy should have been kept");
        let rr = rel_residual(&a, &b, &x);
        assert!(info.converged && rr <= 1e-6, "{info:?}, true residual {rr}");
        let (_, fresh) = solve(&a, &b, &p);
        // Same lattice, new jitter (as between two time steps): the kept hierarchy stays a
        // good preconditioner. With a different size and an arbitrary correspondence it is
        // a poor one, but still a valid one: the solve converges all the same.
        if side == 60 {
            assert!(info.iterations <= 2 * fresh.iterations, "kept {} vs fresh {}", info.iterations, fresh.iterations);
        }
        // Symmetry and positivity of the retargeted V-cycle.
        let (u, v) = (rhs(n, 11), rhs(n, 12));
        let h = &mut s.amg;
        let (mut mu, mut mv) = (vec![0.0; n], vec![0.0; n]);
        h.vcycle(&a, &u, &mut mu);
        h.vcycle(&a, &v, &mut mv);
        let (vmu, umv) = (ops::dot(&v, &mu), ops::dot(&u, &mv));
        assert!((vmu - umv).abs() <= 1e-10 * vmu.abs().max(umv.abs()), "{vmu} vs {umv}");
        assert!(ops::dot(&u, &mu) > 0.0);
        println!("side {side}: kept hierarchy {} iterations, fresh {}", info.iterations, fresh.iterations);
    }
}
