//! Issue 13: mutated copies of the shipped scenes (a fixed-seed xorshift picks the mutations)
//! go through the library's load, `--set`, validation and particle-count estimate in
//! process. None may panic and none may take more than a bounded time; a mutated scene that
//! is accepted and small is also built (particles, walls, Rapier world), which must not
//! panic either. Refused scenes are never sampled.

mod common;
use slidewave::scene::{load_scene_text, Limits};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

/// Marsaglia's xorshift64: deterministic and dependency-free.
struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Byte ranges of the numeric tokens of a text (digits, with sign, point and exponent).
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = vec![];
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit() && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'));
        if starts {
            let mut s = i;
            if s > 0 && b[s - 1] == b'-' {
                s -= 1;
            }
            let mut j = i;
            while j < b.len()
                && (b[j].is_ascii_digit()
                    || b"._eE".contains(&b[j])
                    || (b"+-".contains(&b[j]) && b"eE".contains(&b[j - 1])))
            {
                j += 1;
            }
            out.push((s, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// Byte ranges of every token (numbers, words, strings, punctuation) for deletion and
/// duplication.
fn tokens(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = vec![];
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        let mut j = i + 1;
        if c.is_ascii_alphanumeric() || c == b'_' || c == b'.' || c == b'-' {
            while j < b.len() && (b[j].is_ascii_alphanumeric() || b"_.-+".contains(&b[j])) {
                j += 1;
            }
        } else if c == b'"' {
            while j < b.len() && b[j] != b'"' {
                j += 1;
            }
            j = (j + 1).min(b.len());
        } else if !c.is_ascii() {
            while j < b.len() && !text.is_char_boundary(j) {
                j += 1;
            }
        }
        out.push((i, j));
        i = j;
    }
    out
}

const VALUES: &[&str] = &[
    "1e308",
    "-1e308",
    "1e400",
    "-1e400",
    "1e9",
    "-1e9",
    "1e12",
    "NaN",
    "inf",
    "-inf",
    "0",
    "0.0",
    "-0.0",
    "-1",
    "-1.0",
    "1e-300",
    "1e-9",
    "5e-324",
    "18446744073709551616",
    "-9223372036854775809",
    "2.5",
    "1e5",
    "3",
];

/// One mutation of `text`, and what it was.
fn mutate(text: &str, rng: &mut XorShift) -> (String, String) {
    let nums = numbers(text);
    let toks = tokens(text);
    let kind = rng.below(10);
    match kind {
        0..=4 if !nums.is_empty() => {
            // Replace one to three numbers with extreme values.
            let mut t = text.to_string();
            let mut what = vec![];
            let mut picks: Vec<usize> = (0..1 + rng.below(3)).map(|_| rng.below(nums.len())).collect();
            picks.sort_unstable();
            picks.dedup();
            for &k in picks.iter().rev() {
                let (a, b) = nums[k];
                let v = VALUES[rng.below(VALUES.len())];
                what.push(format!("`{}` → `{v}` at byte {a}", &text[a..b]));
                t.replace_range(a..b, v);
            }
            (t, what.join(", "))
        }
        5 | 6 if !toks.is_empty() => {
            let (a, b) = toks[rng.below(toks.len())];
            let mut t = text.to_string();
            t.replace_range(a..b, "");
            (t, format!("deleted `{}` at byte {a}", &text[a..b]))
        }
        7 if !toks.is_empty() => {
            let (a, b) = toks[rng.below(toks.len())];
            let mut t = text.to_string();
            t.insert_str(b, &text[a..b]);
            (t, format!("duplicated `{}` at byte {a}", &text[a..b]))
        }
        8 => {
            let mut cut = rng.below(text.len());
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            (text[..cut].to_string(), format!("truncated at byte {cut}"))
        }
        _ => {
            // Insert a stray bracket or separator.
            let mut at = rng.below(text.len());
            while !text.is_char_boundary(at) {
                at -= 1;
            }
            let c = ["(", ")", "[", "]", ",", ":", "\"", "Some(", "-"][rng.below(9)];
            let mut t = text.to_string();
            t.insert_str(at, c);
            (t, format!("inserted `{c}` at byte {at}"))
        }
    }
}

fn shipped_scenes() -> Vec<(PathBuf, String)> {
    let mut v: Vec<(PathBuf, String)> = std::fs::read_dir(common::root().join("scenes"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron") && !p.to_string_lossy().contains("plan"))
        .map(|p| {
            let t = std::fs::read_to_string(&p).unwrap();
            (p, t)
        })
        .collect();
    v.sort();
    v
}

/// Most wall time one case may take (load, validate, estimate, and the build of a small
/// accepted scene). Refusals take microseconds; the bound is loose for a busy CI machine.
const CASE_LIMIT: Duration = Duration::from_secs(2);

#[test]
fn mutated_scenes_never_panic_or_hang() {
    let scenes = shipped_scenes();
    assert!(scenes.len() >= 6, "{} shipped scenes", scenes.len());
    let per_scene = 500;
    let current = Arc::new(Mutex::new(String::new()));
    let (tx, rx) = mpsc::channel::<()>();
    let cur = current.clone();
    let worker = std::thread::spawn(move || {
        let mut rng = XorShift(0x5eed_2026_1317);
        let (mut refused, mut accepted, mut built, mut panics) = (0usize, 0usize, 0usize, vec![]);
        let mut slowest = Duration::ZERO;
        let limits = Limits::default();
        for (path, text) in &scenes {
            for k in 0..per_scene {
                let (mutated, what) = mutate(text, &mut rng);
                *cur.lock().unwrap() = format!("{} case {k}: {what}", path.display());
                let t0 = Instant::now();
                let r = catch_unwind(AssertUnwindSafe(|| {
                    let loaded = load_scene_text(mutated.clone(), path, &[], None, None, &limits);
                    // Small accepted scenes are built too; an accepted scene must never panic.
                    let small = loaded.as_ref().map(|l| l.estimate.total() < 20_000.0).unwrap_or(false);
                    let b = (small && built < 300).then(|| slidewave::sim::build(loaded.as_ref().unwrap()).is_ok());
                    (loaded.is_ok(), b)
                }));
                slowest = slowest.max(t0.elapsed());
                match r {
                    Ok((ok, b)) => {
                        if ok {
                            accepted += 1;
                        } else {
                            refused += 1;
                        }
                        built += b.is_some() as usize;
                    }
                    Err(_) => panics.push(cur.lock().unwrap().clone()),
                }
                let _ = tx.send(());
            }
        }
        (refused, accepted, built, panics, slowest)
    });
    // A case that never returns is a hang: the watchdog names it.
    loop {
        match rx.recv_timeout(CASE_LIMIT) {
            Ok(()) => continue,
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
            Err(mpsc::RecvTimeoutError::Timeout) => panic!("hang (> {CASE_LIMIT:?}): {}", current.lock().unwrap()),
        }
    }
    let (refused, accepted, built, panics, slowest) = worker.join().unwrap();
    eprintln!(
        "{} mutated scenes: {refused} refused, {accepted} accepted ({built} of them built); slowest case {slowest:?}",
        refused + accepted
    );
    assert!(panics.is_empty(), "{} panics:\n{}", panics.len(), panics.join("\n"));
    assert!(slowest < CASE_LIMIT, "slowest case {slowest:?}");
    // The mutations must bite: most are refused, and some (harmless ones) are accepted.
    assert!(refused > accepted / 2 && accepted > 0, "{refused} refused, {accepted} accepted");
}
