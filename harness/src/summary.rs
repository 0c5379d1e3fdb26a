//! Aggregation: per method and figure, mean, std, median, min, max, n, n_failed and a
//! 95% bootstrap interval of the mean with a fixed seed, so the same results give the
//! same summary bytes.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::results::{GraspResult, SimOutcome};
use crate::rng::SplitMix64;

/// The `schema` of `summary.json`.
pub const SUMMARY_SCHEMA: &str = "graspbench.summary/v1";
/// Bootstrap resamples; with the seed, part of the definition of the interval.
pub const BOOTSTRAP_RESAMPLES: usize = 1000;
/// Seed of the bootstrap's [`SplitMix64`] stream (ASCII "graspben").
pub const BOOTSTRAP_SEED: u64 = 0x6772_6173_7062_656e;

/// One figure aggregated over one method's grasps, in the figure's unit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Mean over the grasps that have the figure; `None` when none has it. For the diversity
    /// figures, the set's single value (`None` with fewer than 20 grasps with keypoints).
    pub mean: Option<f64>,
    /// Sample standard deviation (n - 1); 0 for a single value.
    pub std: Option<f64>,
    /// Median (the mean of the middle two for an even count); `None` when no grasp has it.
    pub median: Option<f64>,
    /// Smallest value; `None` when no grasp has it.
    pub min: Option<f64>,
    /// Largest value; `None` when no grasp has it.
    pub max: Option<f64>,
    /// Grasps that have the figure.
    pub n: usize,
    /// Grasps whose figure could not be computed (bad input, failed simulation).
    pub n_failed: usize,
    /// 95% percentile-bootstrap interval of the mean.
    pub ci95: Option<[f64; 2]>,
}

/// One method's entry in `summary.json`: counts and the figures' [`Stats`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MethodSummary {
    /// Result lines of the method, scored or not.
    pub n_grasps: usize,
    /// Grasps that could not be scored (`status` other than `ok`).
    pub n_failed: usize,
    /// Grasps whose drop test failed (scored 10 cm under legacy rules).
    pub n_sim_failed: usize,
    /// `strict`: grasps whose hand has no skeleton (a mesh hand) and so ran the static
    /// drop instead of the articulated hand's squeeze.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub n_static_sim: usize,
    /// Stats by figure key (`max_depth_cm`, ..., `entropy`, `cluster_size_cm`).
    pub figures: BTreeMap<String, Stats>,
    /// When grasps carry a ranking `score`: how well it predicts the figures.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validity: Option<Validity>,
}

/// How well the records' ranking `score` (lower = better) predicts the physics, over
/// the scored grasps that have each figure, comparing grasps of the same object only (a
/// score's level follows its object; G-HOP ranks the grasps of one object): Spearman's
/// rho with max depth, volume and displacement within each object, weighted by its
/// grasps (positive = the score rises with them, as it should), and the AUROC of the
/// score for held vs dropped grasps of the same object (the chance a held grasp scores
/// lower; 0.5 = no better than chance). `None` where too few grasps have the figure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Validity {
    /// Scored grasps.
    pub n_scored: usize,
    /// Spearman's rho of score and max depth.
    pub spearman_max_depth_cm: Option<f64>,
    /// Spearman's rho of score and intersection volume.
    pub spearman_volume_cm3: Option<f64>,
    /// Spearman's rho of score and drop-test displacement.
    pub spearman_displacement_cm: Option<f64>,
    /// AUROC of the score for held (positive) vs dropped.
    pub auroc_held: Option<f64>,
    /// Held scored grasps behind the AUROC.
    pub n_held: usize,
    /// Dropped scored grasps behind the AUROC.
    pub n_dropped: usize,
}

/// The [`Validity`] of a method's grasps; `None` when none carries a score.
pub fn validity(rs: &[&GraspResult]) -> Option<Validity> {
    use crate::metrics::validity::{auroc_within, spearman_within};
    type Scored<'a> = Vec<(f64, &'a crate::results::Figures)>;
    let mut by_object: BTreeMap<&str, Scored> = BTreeMap::new();
    for r in rs {
        if let (Some(s), Some(f)) = (r.score.filter(|s| s.is_finite()), r.figures.as_ref()) {
            by_object.entry(r.object.as_str()).or_default().push((s, f));
        }
    }
    if by_object.is_empty() {
        return None;
    }
    let with = |get: &dyn Fn(&crate::results::Figures) -> Option<f64>| {
        let groups: Vec<Vec<(f64, f64)>> = by_object
            .values()
            .map(|g| {
                g.iter()
                    .filter_map(|(s, f)| Some((*s, get(f).filter(|v| v.is_finite())?)))
                    .collect()
            })
            .collect();
        spearman_within(&groups)
    };
    let outcome = |g: &Scored, held: bool| -> Vec<f64> {
        g.iter()
            .filter(|(_, f)| f.sim.as_ref().and_then(|s| s.success) == Some(held))
            .map(|(s, _)| *s)
            .collect()
    };
    let groups: Vec<(Vec<f64>, Vec<f64>)> = by_object
        .values()
        .map(|g| (outcome(g, true), outcome(g, false)))
        .collect();
    Some(Validity {
        n_scored: by_object.values().map(Vec::len).sum(),
        spearman_max_depth_cm: with(&|f| Some(f.max_depth_cm)),
        spearman_volume_cm3: with(&|f| Some(f.volume_cm3)),
        spearman_displacement_cm: with(&|f| f.displacement_cm),
        auroc_held: auroc_within(&groups),
        n_held: groups.iter().map(|g| g.0.len()).sum(),
        n_dropped: groups.iter().map(|g| g.1.len()).sum(),
    })
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// Per method (sorted by name). A figure no grasp has (e.g. `contact_2mm` outside
/// `strict`, `displacement_cm` with the drop test off) is left out.
pub fn summarize(results: &[GraspResult]) -> BTreeMap<String, MethodSummary> {
    let mut by_method: BTreeMap<String, Vec<&GraspResult>> = BTreeMap::new();
    for r in results {
        by_method.entry(r.method.clone()).or_default().push(r);
    }
    by_method
        .into_iter()
        .map(|(m, rs)| {
            let mut figures = BTreeMap::new();
            for (figure, read, _, absent) in crate::figures::per_grasp() {
                let values: Vec<f64> = rs.iter().filter_map(|r| read(r)).collect();
                // Not part of the run (e.g. the drop test under --no-sim): left out.
                let scored = || rs.iter().filter_map(|r| r.figures.as_ref());
                if values.is_empty() && rs.iter().any(|r| r.is_ok()) && scored().all(absent) {
                    continue;
                }
                let mut s = stats(&values);
                s.n_failed = rs.len() - values.len();
                figures.insert(figure.key.to_string(), s);
            }
            diversity(&rs, &mut figures);
            let count_sims = |what: &dyn Fn(&SimOutcome) -> bool| {
                rs.iter()
                    .filter(|r| {
                        r.figures
                            .as_ref()
                            .and_then(|f| f.sim.as_ref())
                            .is_some_and(what)
                    })
                    .count()
            };
            let n_sim_failed = count_sims(&|s| s.failed);
            let n_static_sim = count_sims(&|s| s.sim_mode.as_deref() == Some("static"));
            let summary = MethodSummary {
                n_grasps: rs.len(),
                n_failed: rs.iter().filter(|r| !r.is_ok()).count(),
                n_sim_failed,
                n_static_sim,
                figures,
                validity: validity(&rs),
            };
            (m, summary)
        })
        .collect()
}

/// The set-level diversity figures (`entropy`, `cluster_size_cm`) of grasps with
/// keypoints: a value, not a mean over grasps, so only `mean` and `n` are set.
fn diversity(rs: &[&GraspResult], figures: &mut BTreeMap<String, Stats>) {
    let features: Vec<Vec<f64>> = rs
        .iter()
        .filter_map(|r| r.figures.as_ref()?.keypoints_cm.clone())
        .collect();
    if features.is_empty() {
        return;
    }
    let result = crate::metrics::diversity::entropy_and_cluster_size(&features);
    for (name, value) in [
        ("entropy", result.map(|r| r.0)),
        ("cluster_size_cm", result.map(|r| r.1)),
    ] {
        figures.insert(
            name.to_string(),
            Stats {
                mean: value,
                std: None,
                median: None,
                min: None,
                max: None,
                n: features.len(),
                n_failed: rs.len() - features.len(),
                ci95: None,
            },
        );
    }
}

/// Mean, std, median, min, max, n and the bootstrap interval of `values` (`n_failed` is 0;
/// the caller sets it); every statistic `None` when `values` is empty.
pub fn stats(values: &[f64]) -> Stats {
    let n = values.len();
    if n == 0 {
        return Stats {
            mean: None,
            std: None,
            median: None,
            min: None,
            max: None,
            n: 0,
            n_failed: 0,
            ci95: None,
        };
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let std = if n > 1 {
        (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    };
    Stats {
        mean: Some(mean),
        std: Some(std),
        median: Some(median),
        min: Some(sorted[0]),
        max: Some(sorted[n - 1]),
        n,
        n_failed: 0,
        ci95: Some(bootstrap_ci(values, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED)),
    }
}

/// Percentile bootstrap of the mean: 2.5th and 97.5th percentiles of the resampled
/// means (linear interpolation between order statistics).
pub fn bootstrap_ci(values: &[f64], resamples: usize, seed: u64) -> [f64; 2] {
    let n = values.len();
    let mut rng = SplitMix64(seed);
    let mut means: Vec<f64> = (0..resamples)
        .map(|_| (0..n).map(|_| values[rng.below(n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    [quantile(&means, 0.025), quantile(&means, 0.975)]
}

/// The q-quantile of sorted values (linear interpolation between order statistics), as
/// the bootstrap intervals use it.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (i, frac) = (pos.floor() as usize, pos - pos.floor());
    if i + 1 < sorted.len() {
        sorted[i] + frac * (sorted[i + 1] - sorted[i])
    } else {
        sorted[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_of_known_values() {
        let s = stats(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(s.mean, Some(2.5));
        assert_eq!(s.median, Some(2.5));
        assert!((s.std.unwrap() - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        let [lo, hi] = s.ci95.unwrap();
        assert!(lo < 2.5 && hi > 2.5 && lo >= 1.0 && hi <= 4.0);
    }

    /// The interval of a large normal-ish sample is close to mean +- 1.96 sigma/sqrt(n).
    #[test]
    fn bootstrap_matches_normal_theory() {
        let mut rng = SplitMix64(1);
        let v: Vec<f64> = (0..2000)
            .map(|_| {
                (0..12)
                    .map(|_| rng.next_u64() as f64 / u64::MAX as f64)
                    .sum::<f64>()
                    - 6.0
            })
            .collect();
        let s = stats(&v);
        let half = 1.96 * s.std.unwrap() / (v.len() as f64).sqrt();
        let [lo, hi] = s.ci95.unwrap();
        assert!(
            ((hi - lo) / 2.0 - half).abs() < 0.15 * half,
            "{lo} {hi} {half}"
        );
    }

    /// Two objects at very different score levels, each with a held grasp scoring
    /// lower than its dropped one and depth rising with the score: within objects the
    /// AUROC is 1 and rho is 1, although pooled the low object's dropped grasp beats the
    /// high object's held one. Records without a score give no validity.
    #[test]
    fn validity_pairs_grasps_within_an_object() {
        use crate::results::{Figures, SimOutcome};
        let rec = |object: &str, score: Option<f64>, depth: f64, held: bool| GraspResult {
            schema: String::new(),
            version: String::new(),
            protocol: "strict".into(),
            protocol_version: 2,
            id: format!("{object}/{depth}"),
            object: object.into(),
            method: "m".into(),
            line: 1,
            seed: None,
            score,
            status: "ok".into(),
            figures: Some(Figures {
                max_depth_cm: depth,
                mean_depth_cm: depth,
                n_inside: 0,
                volume_cm3: depth,
                contact: true,
                n_contact: 1,
                contact_2mm: None,
                contact_area_frac: 0.1,
                displacement_cm: Some(if held { 0.0 } else { 10.0 }),
                sim: Some(SimOutcome {
                    mode: "strict".into(),
                    engine: "rapier3d".into(),
                    failed: false,
                    error: None,
                    displacement_cm: None,
                    success: Some(held),
                    sim_mode: None,
                    sim_status: None,
                    directions: vec![],
                }),
                contact_vertices: None,
                keypoints_cm: None,
            }),
        };
        let rs = [
            rec("a", Some(1.0), 0.1, true),
            rec("a", Some(2.0), 0.2, false),
            rec("a", Some(3.0), 0.3, false),
            rec("b", Some(100.0), 0.1, true),
            rec("b", Some(101.0), 0.2, false),
            rec("b", Some(102.0), 0.3, false),
        ];
        let v = validity(&rs.iter().collect::<Vec<_>>()).unwrap();
        assert_eq!((v.n_scored, v.n_held, v.n_dropped), (6, 2, 4));
        assert_eq!(v.auroc_held, Some(1.0));
        assert!((v.spearman_max_depth_cm.unwrap() - 1.0).abs() < 1e-12);
        assert!((v.spearman_displacement_cm.unwrap() - 0.866_025_403_784_438_6).abs() < 1e-12);
        let unscored = [rec("a", None, 0.1, true)];
        assert_eq!(validity(&unscored.iter().collect::<Vec<_>>()), None);
    }
}
