//! Issue 13: the corpus of malformed and inconsistent scenes in `tests/bad_scenes/`. Each file
//! says on its first line what is wrong with it and what `slidewave check` must answer:
//!
//! ```text
//! // <what is wrong>. expect: LINE:COL `FIELD` "FRAGMENT" [; LINE:COL `FIELD` "FRAGMENT" ...]
//! // args: --set key=value          (optional second line: extra arguments)
//! ```
//!
//! `-:-` stands for "no position": an unknown `--set` path is not written in the file, and
//! its message names the `--set` argument instead. A field of `-` means the message names no
//! field (a syntax error between values). Every file must give exit code 2, every expected
//! `FILE:LINE:COL`, field and fragment, no panic, in under a second.

mod common;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

struct Expect {
    pos: Option<(usize, usize)>,
    field: Option<String>,
    fragment: String,
}

fn parse_expectations(path: &Path, first: &str) -> Vec<Expect> {
    let (_, spec) =
        first.split_once("expect:").unwrap_or_else(|| panic!("{}: first line has no `expect:`", path.display()));
    spec.split(';')
        .map(|e| {
            let e = e.trim();
            let (pos, rest) = e.split_once(' ').unwrap_or_else(|| panic!("{}: bad expectation `{e}`", path.display()));
            let pos = if pos == "-:-" {
                None
            } else {
                let (l, c) = pos.split_once(':').expect("LINE:COL");
                Some((l.parse().expect("line"), c.parse().expect("column")))
            };
            let rest = rest.trim();
            let (field, rest) = if let Some(r) = rest.strip_prefix('`') {
                let (f, r) = r.split_once('`').expect("closing backtick");
                ((f != "-").then(|| f.to_string()), r.trim())
            } else {
                panic!("{}: expectation `{e}` lacks a `field`", path.display())
            };
            let fragment = rest.trim_matches('"').to_string();
            Expect { pos, field, fragment }
        })
        .collect()
}

fn corpus() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(common::root().join("tests/bad_scenes"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    files
}

#[test]
fn every_bad_scene_is_refused_with_line_column_and_field() {
    let files = corpus();
    assert!(files.len() >= 40, "the corpus has {} files", files.len());
    let mut failures = vec![];
    let mut slowest = (Duration::ZERO, String::new());
    for path in &files {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let first = lines.next().unwrap_or("");
        let args: Vec<String> = lines
            .next()
            .and_then(|l| l.strip_prefix("// args:"))
            .map(|a| a.split_whitespace().map(String::from).collect())
            .unwrap_or_default();
        let expects = parse_expectations(path, first);
        let rel = path.strip_prefix(common::root()).unwrap();
        let t0 = Instant::now();
        let out = Command::new(env!("CARGO_BIN_EXE_slidewave"))
            .current_dir(common::root())
            .arg("check")
            .arg(rel)
            .args(&args)
            .output()
            .unwrap();
        let took = t0.elapsed();
        if took > slowest.0 {
            slowest = (took, rel.display().to_string());
        }
        let msg = String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
        let name = rel.display().to_string();
        let mut fail = |why: String| failures.push(format!("{name}: {why}\n  message: {msg}"));
        if msg.contains("panicked") {
            fail("panic".into());
        }
        if out.status.code() != Some(2) {
            fail(format!("exit code {:?}, expected 2", out.status.code()));
        }
        if took > Duration::from_secs(1) {
            fail(format!("took {took:?}"));
        }
        for e in &expects {
            // One line of the message must carry the position, the field and the fragment.
            let hit = msg.lines().any(|l| {
                e.pos.is_none_or(|(line, col)| l.contains(&format!("{name}:{line}:{col}:")))
                    && e.field.as_ref().is_none_or(|f| l.contains(&format!("`{f}`")))
                    && l.contains(&e.fragment)
            });
            if !hit {
                fail(format!(
                    "no line with {} field {:?} and \"{}\"",
                    e.pos.map_or("no position".into(), |(l, c)| format!("{l}:{c}")),
                    e.field,
                    e.fragment
                ));
            }
        }
    }
    eprintln!("{} bad scenes refused; slowest {:?} ({})", files.len(), slowest.0, slowest.1);
    assert!(failures.is_empty(), "{} of {} files:\n{}", failures.len(), files.len(), failures.join("\n"));
}
