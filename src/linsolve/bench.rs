//! Benchmarks on real PPE matrices dumped by the simulator (ignored tests).
//!
//! `RAYON_NUM_THREADS=2 cargo test --release --lib linsolve::bench -- --ignored --nocapture`
//!
//! Dump format (text): line 1 `n nnz`; then row_ptr, col_idx, values, b, x0
//! (the warm start = previous step's pressure), one array per line. Sets are
//! read from `/tmp/ppe/bench` and `/tmp/ppe/heinrich` (override with
//! `PPE_DIRS=dir1,dir2`); missing directories are skipped. Solves are called
//! from the test thread on the global pool, as the simulator does.

use super::*;
use std::path::Path;

pub(crate) struct Dump {
    pub a: CsrMatrix,
    pub b: Vec<f64>,
    pub x0: Vec<f64>,
}

fn parse<T: std::str::FromStr>(line: &str) -> Vec<T>
where
    T::Err: std::fmt::Debug,
{
    line.split_ascii_whitespace().map(|t| t.parse().unwrap()).collect()
}

pub(crate) fn load(path: &Path) -> Dump {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<usize> = parse(lines.next().unwrap());
    let (n, nnz) = (head[0], head[1]);
    let row_ptr: Vec<usize> = parse(lines.next().unwrap());
    let col_idx: Vec<u32> = parse(lines.next().unwrap());
    let values: Vec<f64> = parse(lines.next().unwrap());
    let b: Vec<f64> = parse(lines.next().unwrap());
    let x0: Vec<f64> = parse(lines.next().unwrap());
    assert!(row_ptr.len() == n + 1 && col_idx.len() == nnz && values.len() == nnz);
    assert!(b.len() == n && x0.len() == n);
    Dump { a: CsrMatrix { nrows: n, row_ptr, col_idx, values }, b, x0 }
}

pub(crate) fn load_dir(dir: &str) -> Vec<Dump> {
    let Ok(rd) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut files: Vec<_> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with("ppe_"))
        .collect();
    files.sort();
    files.iter().map(|p| load(p)).collect()
}

fn dirs() -> Vec<String> {
    std::env::var("PPE_DIRS")
        .map(|v| v.split(',').map(String::from).collect())
        .unwrap_or(vec!["/tmp/ppe/bench".into(), "/tmp/ppe/heinrich".into()])
}

#[derive(Default, Clone, Copy)]
struct Stat {
    setup: f64,
    solve: f64,
    its: f64,
    phases: [f64; 6],
    n: usize,
}

/// Runs every dump `reps` times with `p`; per-solve means (first pass is a
/// warm-up that is not counted).
fn run_set(set: &[Dump], p: &SolveParams, reps: usize) -> Stat {
    let mut s = PressureSolver::new();
    let mut st = Stat::default();
    for rep in 0..=reps {
        for d in set {
            let mut x = d.x0.clone();
            let info = s.solve(&d.a, &d.b, &mut x, p).expect("solve failed");
            let mut r = vec![0.0; d.b.len()];
            let rel = d.a.residual(&d.b, &x, &mut r).sqrt() / ops::norm2(&d.b);
            assert!(rel <= p.tol * (1.0 + 1e-9), "residual {rel}");
            if rep > 0 {
                st.setup += info.setup_s;
                st.solve += info.solve_s;
                st.its += info.iterations as f64;
                for k in 0..6 {
                    st.phases[k] += s.amg().phase_s[k];
                }
                st.n += 1;
            }
        }
    }
    let k = st.n as f64;
    st.setup /= k;
    st.solve /= k;
    st.its /= k;
    st.phases.iter_mut().for_each(|v| *v /= k);
    st
}

/// Named parameter variants compared in one process (`BENCH_VARIANTS=a,b`).
fn variants() -> Vec<(&'static str, SolveParams)> {
    let d = SolveParams::default();
    let with = |f: &dyn Fn(&mut AmgParams)| {
        let mut p = d.clone();
        f(&mut p.amg);
        p
    };
    let all = vec![
        ("default", d.clone()),
        ("jac-2", with(&|a| (a.pre_smooth, a.post_smooth) = (2, 2))),
        ("cheb-1", with(&|a| a.smoother = Smoother::Chebyshev)),
        ("cheb-2", with(&|a| (a.smoother, a.pre_smooth, a.post_smooth) = (Smoother::Chebyshev, 2, 2))),
        ("sgs-1", with(&|a| a.smoother = Smoother::SymGaussSeidel)),
        ("theta.04", with(&|a| a.strength_threshold = 0.04)),
        ("theta.15", with(&|a| a.strength_threshold = 0.15)),
        ("theta.25", with(&|a| a.strength_threshold = 0.25)),
        ("coarse50", with(&|a| a.max_coarse = 50)),
        ("coarse500", with(&|a| a.max_coarse = 500)),
        ("lev3", with(&|a| a.max_levels = 3)),
        ("omega1", with(&|a| a.prolongation_omega = 1.0)),
        ("omega0", with(&|a| a.prolongation_omega = 0.0)),
        ("omega0-cheb", with(&|a| (a.prolongation_omega, a.smoother) = (0.0, Smoother::Chebyshev))),
        ("omega0-jac2", with(&|a| (a.prolongation_omega, a.pre_smooth, a.post_smooth) = (0.0, 2, 2))),
        ("omega0-t.25", with(&|a| (a.prolongation_omega, a.strength_threshold) = (0.0, 0.25))),
    ];
    match std::env::var("BENCH_VARIANTS") {
        Ok(v) => {
            let want: Vec<&str> = v.split(',').collect();
            all.into_iter().filter(|(n, _)| want.contains(n)).collect()
        }
        Err(_) => all.into_iter().take(1).collect(),
    }
}

#[test]
#[ignore]
fn bench_real_dumps() {
    let reps: usize = std::env::var("BENCH_REPS").map(|v| v.parse().unwrap()).unwrap_or(3);
    eprintln!("threads={}", rayon::current_num_threads());
    for dir in dirs() {
        let set = load_dir(&dir);
        if set.is_empty() {
            eprintln!("{dir}: no dumps, skipped");
            continue;
        }
        let n = set[0].a.nrows;
        let mut s = PressureSolver::new();
        let mut x = set[0].x0.clone();
        s.solve(&set[0].a, &set[0].b, &mut x, &SolveParams::default()).unwrap();
        eprintln!("{dir}: {} dumps, n≈{n}, levels {:?}", set.len(), s.amg().level_sizes());
        for (name, p) in variants() {
            let st = run_set(&set, &p, reps);
            eprintln!(
                "  {name:10} its={:5.2} setup={:6.3}ms solve={:6.3}ms total={:6.3}ms per-it={:5.3}ms phases(ms)={:.3?}",
                st.its,
                st.setup * 1e3,
                st.solve * 1e3,
                (st.setup + st.solve) * 1e3,
                st.solve * 1e3 / st.its.max(1.0),
                st.phases.map(|v| v * 1e3)
            );
        }
    }
}

/// Kernel micro-timings on the first dump of each set (µs per call).
#[test]
#[ignore]
fn bench_kernels() {
    for dir in dirs() {
        let set = load_dir(&dir);
        let Some(d) = set.first() else { continue };
        let (a, n) = (&d.a, d.a.nrows);
        let reps = 200;
        let time = |f: &mut dyn FnMut()| {
            f();
            let t = std::time::Instant::now();
            for _ in 0..reps {
                f();
            }
            t.elapsed().as_secs_f64() * 1e6 / reps as f64
        };
        let mut y = vec![0.0; n];
        let x = d.x0.clone();
        let t_spmv = time(&mut || a.spmv(&x, &mut y));
        let t_res = time(&mut || {
            a.residual(&d.b, &x, &mut y);
        });
        let t_dot = time(&mut || {
            std::hint::black_box(ops::dot(&x, &d.b));
        });
        let mut h = AmgHierarchy::new();
        let p = AmgParams::default();
        let t_setup = time(&mut || h.setup(a, &p));
        let t_vc = time(&mut || h.vcycle(a, &d.b, &mut y));
        eprintln!(
            "{dir}: n={n} nnz={} spmv={t_spmv:.1}µs residual={t_res:.1}µs dot={t_dot:.1}µs setup={t_setup:.1}µs vcycle={t_vc:.1}µs",
            a.nnz()
        );
        eprintln!("  levels {:?} nnz(P) {:?}", h.level_sizes(), h.prolongator_nnz());
    }
}

#[repr(C)]
struct Timespec {
    sec: i64,
    nsec: i64,
}
extern "C" {
    fn clock_gettime(clk: i32, tp: *mut Timespec) -> i32;
}

/// CPU seconds of the calling thread (Linux): immune to preemption by other
/// processes on a shared machine, unlike wall time.
pub(crate) fn thread_cpu_s() -> f64 {
    let mut t = Timespec { sec: 0, nsec: 0 };
    // SAFETY: plain libc call writing into a valid, properly laid out struct.
    unsafe {
        clock_gettime(3 /* CLOCK_THREAD_CPUTIME_ID */, &mut t)
    };
    t.sec as f64 + t.nsec as f64 * 1e-9
}

/// Setup only, many times (for profiling): `BENCH_SETUPS=n`. Reports the
/// median thread-CPU time per setup (meaningful with RAYON_NUM_THREADS=1).
#[test]
#[ignore]
fn bench_setup_loop() {
    let reps: usize = std::env::var("BENCH_SETUPS").map(|v| v.parse().unwrap()).unwrap_or(200);
    let set = load_dir(&dirs()[0]);
    let mut h = AmgHierarchy::new();
    let p = AmgParams::default();
    let mut ph = [0.0; 6];
    let mut cpu = Vec::new();
    for k in 0..reps {
        let t = thread_cpu_s();
        h.setup(&set[k % set.len()].a, &p);
        cpu.push(thread_cpu_s() - t);
        (0..6).for_each(|i| ph[i] += h.phase_s[i] * 1e3 / reps as f64);
    }
    cpu.sort_by(f64::total_cmp);
    eprintln!("setup cpu median {:.3} ms min {:.3} ms; wall phases {ph:.3?}", cpu[reps / 2] * 1e3, cpu[0] * 1e3);
}
