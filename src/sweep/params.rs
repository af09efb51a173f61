//! The varied parameters: a plan's `Param` checked and turned into grid values and bounds,
//! and Latin-hypercube samples inside the bounds.

use super::plan::Param;
use anyhow::anyhow;

/// A parameter after validation.
#[derive(Clone, Debug)]
pub struct ParamSpec {
    pub path: String,
    /// Grid values (`values`, or the `range` in `steps`); `None` when only a range is given.
    pub grid: Option<Vec<f64>>,
    /// Lower and upper bound (tune, Latin hypercube).
    pub bounds: (f64, f64),
    pub log: bool,
}

/// Checks one `Param`: exactly one of `values` / `range`, non-empty, finite, lo < hi, positive
/// for `log`; `range` with `steps` gives a linear (or geometric) grid including both ends.
pub(crate) fn resolve_param(p: &Param, sampled: bool) -> anyhow::Result<ParamSpec> {
    let e = |m: String| anyhow!("param `{}`: {m}", p.path);
    let finite_pair = |(a, b): (f64, f64), what: &str| -> anyhow::Result<(f64, f64)> {
        if !(a.is_finite() && b.is_finite() && a < b) {
            return Err(e(format!("empty {what} ({a}, {b}): need lo < hi")));
        }
        if p.log && a <= 0.0 {
            return Err(e(format!("`log: true` needs a positive {what}, got ({a}, {b})")));
        }
        Ok((a, b))
    };
    let (grid, from) = match (&p.values, p.range) {
        (Some(_), Some(_)) => return Err(e("give `values` or `range`, not both".into())),
        (None, None) => return Err(e("give `values` or `range`".into())),
        (Some(v), None) => {
            if v.is_empty() {
                return Err(e("empty `values`".into()));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(e("`values` must be finite numbers".into()));
            }
            if sampled {
                return Err(e("Latin-hypercube `samples` need a `range`, not `values`".into()));
            }
            let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            (Some(v.clone()), (lo, hi))
        }
        (None, Some(r)) => {
            let (lo, hi) = finite_pair(r, "range")?;
            let grid = match p.steps {
                Some(0) => return Err(e("empty range: `steps: 0`".into())),
                Some(n) => Some(
                    (0..n)
                        .map(|i| {
                            let f = if n == 1 { 0.0 } else { i as f64 / (n - 1) as f64 };
                            if p.log {
                                (lo.ln() + f * (hi.ln() - lo.ln())).exp()
                            } else {
                                lo + f * (hi - lo)
                            }
                        })
                        .collect(),
                ),
                None => None,
            };
            (grid, (lo, hi))
        }
    };
    let bounds = match p.bounds {
        Some(b) => finite_pair(b, "bounds")?,
        None => from,
    };
    Ok(ParamSpec { path: p.path.clone(), grid, bounds, log: p.log })
}

/// Latin-hypercube sample of `n` points: each parameter's bounds cut into `n` equal strata
/// (in log space for `log` params), one point uniformly inside each, strata shuffled
/// independently per parameter (McKay, Beckman & Conover 1979). SplitMix64, seeded.
pub fn latin_hypercube(params: &[ParamSpec], n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut state = seed ^ 0x5DEE_CE66_D1CE_4E5B;
    let mut next = move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut cases = vec![Vec::with_capacity(params.len()); n];
    for p in params {
        let mut strata: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = ((next() * (i + 1) as f64) as usize).min(i);
            strata.swap(i, j);
        }
        let (lo, hi) = if p.log { (p.bounds.0.ln(), p.bounds.1.ln()) } else { p.bounds };
        for (case, &s) in cases.iter_mut().zip(&strata) {
            let u = lo + (s as f64 + next()) / n as f64 * (hi - lo);
            case.push(if p.log { u.exp() } else { u });
        }
    }
    cases
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(lo: f64, hi: f64, log: bool) -> ParamSpec {
        ParamSpec { path: "p".into(), grid: None, bounds: (lo, hi), log }
    }

    #[test]
    fn latin_hypercube_puts_one_sample_in_each_stratum() {
        let ps = [spec(0.0, 1.0, false), spec(1.0, 100.0, true)];
        let c = latin_hypercube(&ps, 5, 3);
        assert_eq!(c, latin_hypercube(&ps, 5, 3), "deterministic");
        assert_ne!(c, latin_hypercube(&ps, 5, 4), "the seed matters");
        let mut s0: Vec<usize> = c.iter().map(|x| (x[0] * 5.0) as usize).collect();
        let mut s1: Vec<usize> = c.iter().map(|x| (x[1].log10() / 2.0 * 5.0) as usize).collect();
        s0.sort();
        s1.sort();
        assert_eq!(s0, [0, 1, 2, 3, 4]);
        assert_eq!(s1, [0, 1, 2, 3, 4]);
    }

    #[test]
    fn ranges_make_grids_and_empty_ones_are_refused() {
        let mut p = Param {
            path: "block.friction".into(),
            values: None,
            range: Some((0.0, 0.3)),
            steps: Some(4),
            log: false,
            bounds: None,
        };
        let s = resolve_param(&p, false).unwrap();
        assert_eq!(s.grid.unwrap().len(), 4);
        assert_eq!(s.bounds, (0.0, 0.3));
        p.steps = Some(0);
        assert!(resolve_param(&p, false).is_err());
        p.steps = Some(2);
        p.range = Some((0.3, 0.3));
        assert!(resolve_param(&p, false).is_err());
        p.range = Some((1.0, 100.0));
        p.steps = Some(3);
        p.log = true;
        let g = resolve_param(&p, false).unwrap().grid.unwrap();
        assert!((g[1] - 10.0).abs() < 1e-9, "{g:?}");
    }
}
