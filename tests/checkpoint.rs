//! Checkpoints, resume and interrupts, through the `slidewave` binary: a coarse submarine run
//! killed (SIGKILL) or stopped (SIGTERM) mid-way and resumed writes the same bytes as an
//! uninterrupted run; a run with checkpoints writes the same bytes as one without (and two
//! runs of a scene are identical); a diverging run stops with a diagnosis, its rows intact.

mod common;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

const END: &str = "0.6";
const EVERY: &str = "0.15";

/// The submarine scene at dx = 0.036 with every kind of output on: front.csv (with the bed
/// film, which reads the neighbour list), a pressure probe, frames and profiles.
fn scene() -> PathBuf {
    static SCENE: OnceLock<PathBuf> = OnceLock::new();
    SCENE
        .get_or_init(|| {
            let text = std::fs::read_to_string(common::root().join("scenes/heinrich_submarine.ron")).unwrap();
            let extra = r#"runup: ["coast"],
        front: Some((wall_x: 1.0, bed_y: 0.0, interval: 0.01, bed_film: true)),
        pressure_probes: [(name: "p4m", at: (4.0, 0.2))],
        frames: Some(0.25),"#;
            assert!(text.contains(r#"runup: ["coast"],"#));
            let text = text
                .replace(r#"runup: ["coast"],"#, extra)
                .replace("profiles: [0.5, 1.0, 1.5, 2.0]", "profiles: [0.2, 0.5]");
            let dir = common::root().join("target").join("test-scenes");
            std::fs::create_dir_all(&dir).unwrap();
            let p = dir.join("checkpoint_submarine.ron");
            std::fs::write(&p, text).unwrap();
            p
        })
        .clone()
}

fn spawn(out: &Path, extra: &[&str]) -> Child {
    spawn_until(out, END, extra)
}

fn spawn_until(out: &Path, end: &str, extra: &[&str]) -> Child {
    let _ = std::fs::remove_dir_all(out);
    Command::new(env!("CARGO_BIN_EXE_slidewave"))
        .args(["run", scene().to_str().unwrap(), "--dx", "0.036", "--end-time", end, "--quiet", "--out"])
        .arg(out)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn finish(child: Child) -> (i32, String) {
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!err.contains("panicked"), "panic: {err}");
    (out.status.code().unwrap_or(-1), err)
}

fn resume(dir: &Path) -> (i32, String) {
    let c = Command::new(env!("CARGO_BIN_EXE_slidewave"))
        .args(["run", "--quiet", "--resume"])
        .arg(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    finish(c)
}

/// The uninterrupted run with checkpoints, the reference of every comparison.
fn reference() -> PathBuf {
    static REF: OnceLock<PathBuf> = OnceLock::new();
    REF.get_or_init(|| {
        let d = common::root().join("target/test-runs/checkpoint_reference");
        let (code, err) = finish(spawn(&d, &["--checkpoint-every", EVERY]));
        assert_eq!(code, 0, "{err}");
        d
    })
    .clone()
}

/// Every output file of a run (CSV series, profiles, frames), relative to its directory.
fn outputs(dir: &Path) -> Vec<PathBuf> {
    let mut v = vec![];
    for sub in ["", "profiles", "frames"] {
        let Ok(rd) = std::fs::read_dir(dir.join(sub)) else { continue };
        for e in rd {
            let p = PathBuf::from(sub).join(e.unwrap().file_name());
            let ext = p.extension().and_then(|x| x.to_str()).unwrap_or("");
            if ["csv", "vtu", "pvd"].contains(&ext) {
                v.push(p);
            }
        }
    }
    v.sort();
    v
}

fn assert_same_outputs(a: &Path, b: &Path) {
    let (fa, fb) = (outputs(a), outputs(b));
    assert_eq!(fa, fb, "{} and {} wrote different files", a.display(), b.display());
    for want in ["gauges.csv", "bodies.csv", "front.csv", "pressure.csv", "runup.csv", "energy.csv"] {
        assert!(fa.contains(&PathBuf::from(want)), "{want} missing");
    }
    assert!(fa.iter().filter(|p| p.starts_with("frames")).count() >= 3);
    for f in &fa {
        let (x, y) = (std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap());
        assert!(x == y, "{} differs between {} and {}", f.display(), a.display(), b.display());
    }
    let (sa, sb) = (common::summary(a), common::summary(b));
    for k in
        ["status", "steps", "simulated_time_s", "dt_min_s", "dt_max_s", "dt_limits", "final", "diagnostics", "energy"]
    {
        assert_eq!(sa[k], sb[k], "summary.json field {k}");
    }
    for k in ["iterations_mean", "iterations_max", "residual_max", "preconditioner_builds", "unconverged_steps"] {
        assert_eq!(sa["ppe"][k], sb["ppe"][k], "summary.json field ppe.{k}");
    }
}

/// Times of the checkpoints written so far (checkpoint/log.csv).
fn checkpoint_times(dir: &Path) -> Vec<f64> {
    let Ok(text) = std::fs::read_to_string(dir.join("checkpoint/log.csv")) else { return vec![] };
    text.lines().skip(1).filter_map(|l| l.split(',').next()?.parse().ok()).collect()
}

/// Waits (at most 120 s) until `cond` holds for the run in `dir`; the run must still be going.
fn wait_for(child: &mut Child, dir: &Path, cond: impl Fn(&[f64]) -> bool) {
    let t0 = Instant::now();
    while !cond(&checkpoint_times(dir)) {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it could be stopped");
        assert!(t0.elapsed() < Duration::from_secs(120), "no checkpoint after 120 s");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Checks that every row of a CSV has the header's number of fields and parses as numbers
/// (empty fields allowed, a text field in bodies.csv), and returns the rows' times.
fn parse_csv(path: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.ends_with('\n'), "{} ends in a partial row", path.display());
    let mut lines = text.lines();
    let n = lines.next().unwrap().split(',').count();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), n, "{}: row `{l}`", path.display());
            for (k, x) in f.iter().enumerate() {
                let text_field = k == 1 && path.ends_with("bodies.csv");
                assert!(x.is_empty() || text_field || x.parse::<f64>().is_ok(), "{}: field `{x}`", path.display());
            }
            f[0].parse().unwrap()
        })
        .collect()
}

#[test]
fn checkpoints_change_nothing_and_runs_are_deterministic() {
    let d = common::root().join("target/test-runs/checkpoint_none");
    let (code, err) = finish(spawn(&d, &[]));
    assert_eq!(code, 0, "{err}");
    assert!(!d.join("checkpoint").exists());
    let r = reference();
    assert!(checkpoint_times(&r).len() >= 3, "{:?}", checkpoint_times(&r));
    assert_same_outputs(&r, &d);
}

#[test]
fn kill_9_then_resume_equals_an_uninterrupted_run() {
    let r = reference();
    let d = common::root().join("target/test-runs/checkpoint_kill9");
    let mut c = spawn(&d, &["--checkpoint-every", EVERY]);
    wait_for(&mut c, &d, |t| t.iter().any(|&t| t >= 0.3));
    c.kill().unwrap(); // SIGKILL
    let _ = c.wait();
    assert!(!d.join("summary.json").exists(), "the run finished before the kill");
    let n_ref = std::fs::metadata(r.join("gauges.csv")).unwrap().len();
    assert!(std::fs::metadata(d.join("gauges.csv")).unwrap().len() < n_ref);
    let (code, err) = resume(&d);
    assert_eq!(code, 0, "{err}");
    assert_same_outputs(&r, &d);
    let s = common::summary(&d);
    assert_eq!(s["status"], "ok");
    assert!(s["wall_time_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn sigterm_writes_a_checkpoint_and_an_interrupted_summary_then_resumes() {
    let r = reference();
    let d = common::root().join("target/test-runs/checkpoint_sigterm");
    let mut c = spawn(&d, &["--checkpoint-every", EVERY]);
    wait_for(&mut c, &d, |t| !t.is_empty());
    // SAFETY: signalling a child we spawned and have not reaped.
    assert_eq!(unsafe { libc::kill(c.id() as i32, libc::SIGTERM) }, 0);
    let (code, err) = finish(c);
    assert_eq!(code, 130, "{err}");
    let s = common::summary(&d);
    assert_eq!(s["status"], "interrupted");
    let t_stop = s["simulated_time_s"].as_f64().unwrap();
    assert!(t_stop > 0.0 && t_stop < 0.6, "{t_stop}");
    // The checkpoint is at the stop, and every file is complete up to it.
    assert!((checkpoint_times(&d).last().unwrap() - t_stop).abs() < 1e-9);
    for f in ["gauges.csv", "bodies.csv", "front.csv", "pressure.csv", "runup.csv", "energy.csv"] {
        let t = parse_csv(&d.join(f));
        assert!(t.len() > 1 && *t.last().unwrap() <= t_stop + 1e-9, "{f}");
    }
    let (code, err) = resume(&d);
    assert_eq!(code, 0, "{err}");
    assert_same_outputs(&r, &d);
    let s = common::summary(&d);
    assert_eq!(s["status"], "ok");
}

#[test]
fn resume_refuses_a_changed_scene_and_a_missing_checkpoint() {
    let r = reference();
    // A copy of the reference run whose scene file then changes.
    let d = common::root().join("target/test-runs/checkpoint_changed");
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("checkpoint")).unwrap();
    let src = common::root().join("target/test-scenes/checkpoint_changed.ron");
    let text = std::fs::read_to_string(scene()).unwrap();
    std::fs::write(&src, &text).unwrap();
    let st = Command::new(env!("CARGO_BIN_EXE_slidewave"))
        .args([
            "run",
            src.to_str().unwrap(),
            "--dx",
            "0.036",
            "--end-time",
            "0.2",
            "--quiet",
            "--checkpoint-every",
            "0.05",
        ])
        .arg("--out")
        .arg(&d)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    std::fs::write(&src, text.replace("mass: Some(140.0)", "mass: Some(150.0)")).unwrap();
    let (code, err) = resume(&d);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("checkpoint_changed.ron") && err.contains("scene hash"), "{err}");
    let (code, err) = resume(&common::root().join("target/test-runs/no_such_run"));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no checkpoint"), "{err}");
    // A damaged checkpoint is named as such (the reference's own stays untouched).
    let bad = common::root().join("target/test-runs/checkpoint_damaged");
    let _ = std::fs::remove_dir_all(&bad);
    std::fs::create_dir_all(bad.join("checkpoint")).unwrap();
    let bytes = std::fs::read(r.join("checkpoint/latest.ckpt")).unwrap();
    std::fs::write(bad.join("checkpoint/latest.ckpt"), &bytes[..bytes.len() / 2]).unwrap();
    let (code, err) = resume(&bad);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("damaged"), "{err}");
}

/// dt forced to 0.05 s (every other limit lifted): the run diverges within a few steps,
/// stops with `status: "failed"` and a diagnosis, and keeps the rows written before. It is
/// given 2 s: since a failed PPE solve is retried with a new AMG hierarchy, the run no longer
/// fails on its solver at 0.35 s but comes apart at 0.55–0.65 s, when its kinetic energy
/// exceeds all it was given (`isph::energy::runaway`).
#[test]
fn a_diverging_run_stops_with_a_diagnosis_and_intact_outputs() {
    let d = common::root().join("target/test-runs/checkpoint_unstable");
    let sets = ["time.dt_max=0.05", "time.cfl=1e9", "time.force=1e9", "time.viscous=1e9", "time.body_dx_fraction=1e9"];
    let mut args = vec!["--set", "output.probe_interval=0.05"];
    for s in &sets {
        args.extend(["--set", s]);
    }
    let (code, err) = finish(spawn_until(&d, "2.0", &args));
    assert_eq!(code, 1, "{err}");
    let s = common::summary(&d);
    assert_eq!(s["status"], "failed");
    let steps = s["steps"].as_u64().unwrap();
    assert!(steps <= 20, "{steps} steps");
    let reason = s["reason"].as_str().unwrap();
    assert!(reason.contains("at t = "), "{reason}");
    let t_fail = s["simulated_time_s"].as_f64().unwrap();
    // One row per completed step (dt = probe interval) plus t = 0, none after the failure.
    for f in ["gauges.csv", "pressure.csv", "runup.csv", "bodies.csv", "energy.csv"] {
        let t = parse_csv(&d.join(f));
        assert_eq!(t.len() as u64, steps + 1, "{f}");
        assert!((t.last().unwrap() - t_fail).abs() < 1e-9, "{f}");
    }
    let g = common::column(&d.join("gauges.csv"), "g4m");
    assert!(g.iter().all(|v| v.is_finite()), "{g:?}");
}

/// The compatible weights (`modified.divergence: Compatible`) solve for λ each step from the
/// last step's λ to a loose tolerance, so the λ carried over decides the last bits: a run
/// must repeat itself (its reductions in fixed chunks), write the same with and without
/// checkpoints, and, killed and resumed from a checkpoint (which carries λ), write the bytes
/// of the uninterrupted run.
#[test]
fn compatible_divergence_repeats_and_resumes_bit_for_bit() {
    repeats_and_resumes_bit_for_bit(&["modified.divergence=Compatible"], "compatible", END, 0.3);
}

/// `modified.wall_tangential: Fluid` builds the fixed walls' rows from the last step's pressure
/// (which the particles carry into a checkpoint) and solves the PPE a second time from the
/// solved one: the same guarantees hold with it. On this scene it changes the run from about
/// 0.6 s on (the water thinning over the slope and the coast: the ledger's E differs by 0.8 J/m
/// at 0.7 s and 9.5 J/m at 1.1 s at dx 0.036), so the run goes to 1.1 s and is killed after a
/// checkpoint past 0.6 s.
#[test]
fn fluid_wall_tangential_repeats_and_resumes_bit_for_bit() {
    repeats_and_resumes_bit_for_bit(&["modified.wall_tangential=Fluid"], "wall_tangential", "1.1", 0.6);
}

/// A run with the overrides `sets` to `end` writes the same with and without checkpoints, and
/// killed after its first checkpoint at or past `kill_after` and resumed, the bytes of the
/// uninterrupted run.
fn repeats_and_resumes_bit_for_bit(sets: &[&str], tag: &str, end: &str, kill_after: f64) {
    let set: Vec<&str> = sets.iter().flat_map(|s| ["--set", *s]).collect();
    let with_ck: Vec<&str> = set.iter().copied().chain(["--checkpoint-every", EVERY]).collect();
    let r = common::root().join(format!("target/test-runs/checkpoint_{tag}_reference"));
    let (code, err) = finish(spawn_until(&r, end, &with_ck));
    assert_eq!(code, 0, "{err}");
    let d = common::root().join(format!("target/test-runs/checkpoint_{tag}_none"));
    let (code, err) = finish(spawn_until(&d, end, &set));
    assert_eq!(code, 0, "{err}");
    assert_same_outputs(&r, &d);
    let k = common::root().join(format!("target/test-runs/checkpoint_{tag}_kill9"));
    let mut c = spawn_until(&k, end, &with_ck);
    wait_for(&mut c, &k, |t| t.iter().any(|&t| t >= kill_after));
    c.kill().unwrap();
    let _ = c.wait();
    assert!(!k.join("summary.json").exists(), "the run finished before the kill");
    let (code, err) = resume(&k);
    assert_eq!(code, 0, "{err}");
    assert_same_outputs(&r, &k);
}
