//! One cell's verdict: the bootstrap interval of the difference of means and the rule
//! that turns it into better, same or worse.

use harness::figures::Better;
use harness::rng::SplitMix64;
use harness::summary::quantile;

use crate::load::{figure, Results};

use super::*;

/// Per-grasp values of one method and figure (grasps without the figure left out); for
/// [`FAILED`], 1 or 0 for every grasp.
pub(super) fn values(r: &Results, method: &str, key: &str) -> Vec<f64> {
    let grasps = r.grasps.iter().filter(|g| g.method == method);
    if key == FAILED.key {
        return grasps.map(|g| f64::from(u8::from(!g.is_ok()))).collect();
    }
    grasps.filter_map(|g| figure(g, key)).collect()
}

pub(super) fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// 95% percentile-bootstrap interval of `mean(current) - mean(baseline)`, each side
/// resampled independently with replacement from one stream seeded with `seed`
/// (per resample: `baseline.len()` baseline draws, then `current.len()` current draws).
/// Both samples must be non-empty.
pub fn bootstrap_diff_ci(
    baseline: &[f64],
    current: &[f64],
    resamples: usize,
    seed: u64,
) -> [f64; 2] {
    assert!(!baseline.is_empty() && !current.is_empty(), "empty sample");
    let mut rng = SplitMix64(seed);
    let (nb, nc) = (baseline.len(), current.len());
    let mut diffs: Vec<f64> = (0..resamples)
        .map(|_| {
            let b = (0..nb).map(|_| baseline[rng.below(nb)]).sum::<f64>() / nb as f64;
            let c = (0..nc).map(|_| current[rng.below(nc)]).sum::<f64>() / nc as f64;
            c - b
        })
        .collect();
    diffs.sort_by(f64::total_cmp);
    [quantile(&diffs, 0.025), quantile(&diffs, 0.975)]
}

/// The verdict for a difference and its interval, in a column's better direction.
pub fn verdict(better: Better, difference: f64, ci95: [f64; 2], tolerance: f64) -> Verdict {
    // Signed so that positive means worse.
    let (worsening, worse_lo, worse_hi) = match better {
        Better::Lower => (difference, ci95[0], ci95[1]),
        Better::Higher => (-difference, -ci95[1], -ci95[0]),
    };
    if worse_lo > 0.0 && worsening > tolerance {
        Verdict::Worse
    } else if worse_hi < 0.0 && -worsening > tolerance {
        Verdict::Better
    } else {
        Verdict::Same
    }
}
