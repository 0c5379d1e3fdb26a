//! Regression verdicts: compare a baseline set of results folders with a current one,
//! figure by figure, and say for each whether the current run is better, the same or
//! worse, with a bootstrap interval of the difference of means.
//!
//! Matching: every folder is one protocol run on one object set; its methods are the
//! cells. A cell is (protocol name, object set, method); a cell may come from one folder
//! per side only. For an object set present on both sides at least one protocol must be
//! shared, and a protocol that is shared must have the same definition on both sides
//! (every field of `summary.json`'s `protocol` but its prose `summary`); otherwise
//! [`compare`] fails naming the folders.
//!
//! Statistics, per (cell, figure) present on both sides: the per-grasp values are those
//! grasps that have the figure ([`crate::load::figure`]); `difference = mean(current) -
//! mean(baseline)`; its 95% interval is a percentile bootstrap with each side resampled
//! independently (with replacement, own size) from one [`SplitMix64`] stream seeded with
//! [`BOOTSTRAP_SEED`], [`BOOTSTRAP_RESAMPLES`] times (baseline draws first, then current,
//! in each resample), the 2.5th and 97.5th percentiles of the resampled differences, with
//! the same interpolation as the summary's interval of the mean. Same inputs, same bytes.
//!
//! Verdict, in the column's better direction: `worse` when the whole interval lies strictly
//! on the worse side of zero and the worsening (the difference, signed so that positive
//! is worse) exceeds the tolerance; `better` symmetrically; otherwise `same`. The
//! tolerance of a figure is `max(absolute, relative * |baseline mean|)`, both 0 unless
//! the tolerance file sets them.
//!
//! A cell or figure in the baseline but not in the current run is `missing`, and counts
//! as a regression (a method that stopped producing results, or a figure that stopped
//! being computed, must not pass silently). One in the current run only is `new` and
//! does not.
//!
//! Failures: every cell also compares its failure rate ([`FAILED`], the fraction of its
//! grasps that could not be scored: bad input, an error). A failure is a bug to fix
//! rather than a draw to average out, so this verdict takes no interval: `worse` when
//! the rate rises by more than the tolerance (0 unless set: one more failed grasp
//! fails the check), `better` when it falls by more; the interval is still reported.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use anyhow::{bail, Result};
use harness::figures::{Better, Figure, FIGURES};
use harness::summary::{BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED};
use serde::Serialize;
use verdict::{mean, values};

use crate::load::{protocol_version, Results};

mod junit;
mod markdown;
mod tolerance;
mod verdict;

pub use junit::junit;
pub use markdown::markdown;
pub use tolerance::Tolerance;
pub use verdict::{bootstrap_diff_ci, verdict};

/// The failure rate as a figure: per grasp 1 when it could not be scored, else 0.
pub const FAILED: Figure = Figure {
    key: "failed",
    label: "failed",
    unit: "",
    decimals: 3,
    better: Better::Lower,
    meaning: || "fraction of grasps that could not be scored".into(),
    source: harness::figures::Source::Record(|r| Some(!r.is_ok() as u8 as f64)),
};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Better,
    Same,
    Worse,
    /// In the baseline, not in the current run: a regression.
    Missing,
    /// In the current run only.
    New,
}

impl Verdict {
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Better => "better",
            Verdict::Same => "same",
            Verdict::Worse => "worse",
            Verdict::Missing => "missing",
            Verdict::New => "new",
        }
    }

    /// Whether this verdict fails the check.
    pub fn is_failure(self) -> bool {
        matches!(self, Verdict::Worse | Verdict::Missing)
    }

    fn marker(self) -> &'static str {
        match self {
            Verdict::Better => "✓",
            Verdict::Same => "=",
            Verdict::Worse => "✗",
            Verdict::Missing => "✗",
            Verdict::New => "+",
        }
    }
}

/// One side of a comparison: mean and number of grasps that have the figure.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Side {
    pub mean: f64,
    pub n: usize,
}

/// One (method, figure) comparison.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Row {
    pub method: String,
    /// Figure key, as in [`FIGURES`].
    pub figure: String,
    pub baseline: Option<Side>,
    pub current: Option<Side>,
    /// current - baseline, when both sides have the figure.
    pub difference: Option<f64>,
    /// 95% bootstrap interval of the difference.
    pub ci95: Option<[f64; 2]>,
    /// Allowed change used for the verdict (in the figure's unit).
    pub tolerance: f64,
    pub verdict: Verdict,
    /// The whole method (not just this figure) is absent from one side.
    pub method_absent: bool,
}

impl Row {
    pub fn column(&self) -> &'static Figure {
        match self.figure.as_str() {
            "failed" => &FAILED,
            key => harness::figures::by_key(key).expect("rows hold FIGURES keys or `failed`"),
        }
    }
}

/// The comparisons of one (protocol, object set).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Group {
    pub protocol: String,
    pub object_set: String,
    pub baseline_dirs: Vec<PathBuf>,
    pub current_dirs: Vec<PathBuf>,
    pub baseline_versions: Vec<String>,
    pub current_versions: Vec<String>,
    /// By method (sorted), then figure in [`FIGURES`] order.
    pub rows: Vec<Row>,
}

/// Counts of each verdict.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    pub better: usize,
    pub same: usize,
    pub worse: usize,
    pub missing: usize,
    pub new: usize,
}

impl Counts {
    pub fn total(&self) -> usize {
        self.better + self.same + self.worse + self.missing + self.new
    }
    pub fn failures(&self) -> usize {
        self.worse + self.missing
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdicts {
    /// Sorted by (protocol, object set).
    pub groups: Vec<Group>,
    pub tolerance: Tolerance,
}

impl Verdicts {
    /// True when any figure is worse or anything in the baseline is missing.
    pub fn regressed(&self) -> bool {
        self.rows().any(|r| r.verdict.is_failure())
    }

    pub fn rows(&self) -> impl Iterator<Item = &Row> {
        self.groups.iter().flat_map(|g| g.rows.iter())
    }

    pub fn counts(&self) -> Counts {
        count(self.rows())
    }
}

fn count<'a>(rows: impl Iterator<Item = &'a Row>) -> Counts {
    let mut c = Counts::default();
    for r in rows {
        match r.verdict {
            Verdict::Better => c.better += 1,
            Verdict::Same => c.same += 1,
            Verdict::Worse => c.worse += 1,
            Verdict::Missing => c.missing += 1,
            Verdict::New => c.new += 1,
        }
    }
    c
}

fn methods(r: &Results) -> BTreeSet<String> {
    let mut m: BTreeSet<String> = r.grasps.iter().map(|g| g.method.clone()).collect();
    m.extend(r.summary.methods.keys().cloned());
    m
}

fn dirs(rs: &[&Results]) -> String {
    rs.iter()
        .map(|r| r.dir.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

type Key = (String, String, String);

/// Cell -> folder index on one side; errors when two folders hold the same cell.
fn cells<'a>(side: &'a [Results], name: &str) -> Result<BTreeMap<Key, &'a Results>> {
    let mut out: BTreeMap<Key, &Results> = BTreeMap::new();
    for r in side {
        for m in methods(r) {
            let key = (
                r.protocol().to_string(),
                r.summary.inputs.object_set().to_string(),
                m,
            );
            if let Some(prev) = out.insert(key.clone(), r) {
                bail!(
                    "{name}: method `{}` of protocol `{}` on objects `{}` is in two folders, {} and {}; give each cell once",
                    key.2,
                    key.0,
                    key.1,
                    prev.dir.display(),
                    r.dir.display()
                );
            }
        }
    }
    Ok(out)
}

/// The protocol definition, less its prose description.
fn definition(r: &Results) -> serde_json::Value {
    let mut v = r.summary.protocol.clone();
    if let Some(o) = v.as_object_mut() {
        o.remove("summary");
    }
    v
}

/// The engine a run's drop tests used (`None`: no drop test ran).
fn check_protocols(
    baseline: &[Results],
    current: &[Results],
    allow_engine_mix: bool,
) -> Result<()> {
    let by_set = |side: &[Results]| {
        let mut m: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        for (i, r) in side.iter().enumerate() {
            m.entry(r.summary.inputs.object_set().to_string())
                .or_default()
                .push(i);
        }
        m
    };
    let (bs, cs) = (by_set(baseline), by_set(current));
    for (set, bi) in &bs {
        let Some(ci) = cs.get(set) else { continue };
        let b: Vec<&Results> = bi.iter().map(|&i| &baseline[i]).collect();
        let c: Vec<&Results> = ci.iter().map(|&i| &current[i]).collect();
        let shared = b
            .iter()
            .any(|x| c.iter().any(|y| x.protocol() == y.protocol()));
        if !shared {
            let names = |rs: &[&Results]| {
                rs.iter()
                    .map(|r| format!("`{}`", r.protocol()))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            bail!(
                "protocol mismatch on objects `{set}`: baseline {} is {} but current {} is {}; compare runs of the same protocol",
                dirs(&b),
                names(&b),
                dirs(&c),
                names(&c)
            );
        }
        for x in &b {
            for y in c.iter().filter(|y| y.protocol() == x.protocol()) {
                if let (Some(ex), Some(ey)) = (x.engine(), y.engine()) {
                    if ex != ey && !allow_engine_mix {
                        bail!(
                            "engine mismatch: `{}` was simulated with {ex} in baseline {} and with {ey} in current {}; a verdict should not hinge on a change of contact model: rescore with the same engine (eval --engine), or pass --allow-engine-mix",
                            x.protocol(),
                            x.dir.display(),
                            y.dir.display(),
                        );
                    }
                }
                let (dx, dy) = (definition(x), definition(y));
                let (vx, vy) = (protocol_version(&dx), protocol_version(&dy));
                if vx != vy {
                    bail!(
                        "protocol version mismatch: `{}` is version {vx} in baseline {} and version {vy} in current {}; results of different protocol versions are never compared: rescore the older run with this graspbench",
                        x.protocol(),
                        x.dir.display(),
                        y.dir.display(),
                    );
                }
                if dx != dy {
                    let mut fields: Vec<String> = Vec::new();
                    if let (Some(ox), Some(oy)) = (dx.as_object(), dy.as_object()) {
                        let keys: BTreeSet<&String> = ox.keys().chain(oy.keys()).collect();
                        fields = keys
                            .into_iter()
                            .filter(|k| ox.get(*k) != oy.get(*k))
                            .cloned()
                            .collect();
                    }
                    bail!(
                        "protocol mismatch: `{}` is defined differently in baseline {} and current {} (fields: {}); compare runs of the same protocol definition",
                        x.protocol(),
                        x.dir.display(),
                        y.dir.display(),
                        if fields.is_empty() { "?".into() } else { fields.join(", ") }
                    );
                }
            }
        }
    }
    Ok(())
}

/// Compares every (protocol, object set, method) cell and figure of `baseline` with
/// `current`. See the module documentation for matching, statistics and verdicts.
pub fn compare(baseline: &[Results], current: &[Results], tol: &Tolerance) -> Result<Verdicts> {
    compare_engines(baseline, current, tol, false)
}

/// [`compare`], and with `allow_engine_mix` also runs whose drop tests used different
/// physics engines (refused otherwise).
pub fn compare_engines(
    baseline: &[Results],
    current: &[Results],
    tol: &Tolerance,
    allow_engine_mix: bool,
) -> Result<Verdicts> {
    check_protocols(baseline, current, allow_engine_mix)?;
    let b_cells = cells(baseline, "baseline")?;
    let c_cells = cells(current, "current")?;
    let keys: BTreeSet<&Key> = b_cells.keys().chain(c_cells.keys()).collect();

    let mut groups: BTreeMap<(String, String), Group> = BTreeMap::new();
    for key in keys {
        let (protocol, set, method) = key;
        let g = groups
            .entry((protocol.clone(), set.clone()))
            .or_insert_with(|| Group {
                protocol: protocol.clone(),
                object_set: set.clone(),
                baseline_dirs: Vec::new(),
                current_dirs: Vec::new(),
                baseline_versions: Vec::new(),
                current_versions: Vec::new(),
                rows: Vec::new(),
            });
        let b = b_cells.get(key).copied();
        let c = c_cells.get(key).copied();
        for (r, ds, vs) in [
            (b, &mut g.baseline_dirs, &mut g.baseline_versions),
            (c, &mut g.current_dirs, &mut g.current_versions),
        ] {
            if let Some(r) = r {
                if !ds.contains(&r.dir) {
                    ds.push(r.dir.clone());
                }
                if !vs.contains(&r.summary.version) {
                    vs.push(r.summary.version.clone());
                }
            }
        }
        for col in FIGURES.iter().chain([&FAILED]) {
            let bv = b.map(|r| values(r, method, col.key)).unwrap_or_default();
            let cv = c.map(|r| values(r, method, col.key)).unwrap_or_default();
            let side = |v: &[f64]| {
                (!v.is_empty()).then(|| Side {
                    mean: mean(v),
                    n: v.len(),
                })
            };
            let (bs, cs) = (side(&bv), side(&cv));
            let row = match (&bs, &cs) {
                (None, None) => continue,
                (Some(bm), Some(cm)) => {
                    let difference = cm.mean - bm.mean;
                    let ci = bootstrap_diff_ci(&bv, &cv, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED);
                    let tolerance = tol.allowed(col.key, bm.mean);
                    Row {
                        method: method.clone(),
                        figure: col.key.to_string(),
                        baseline: bs,
                        current: cs,
                        difference: Some(difference),
                        ci95: Some(ci),
                        tolerance,
                        verdict: if col.key == FAILED.key {
                            verdict(col.better, difference, [difference; 2], tolerance)
                        } else {
                            verdict(col.better, difference, ci, tolerance)
                        },
                        method_absent: false,
                    }
                }
                (Some(bm), None) => Row {
                    method: method.clone(),
                    figure: col.key.to_string(),
                    tolerance: tol.allowed(col.key, bm.mean),
                    baseline: bs,
                    current: None,
                    difference: None,
                    ci95: None,
                    verdict: Verdict::Missing,
                    method_absent: c.is_none(),
                },
                (None, Some(_)) => Row {
                    method: method.clone(),
                    figure: col.key.to_string(),
                    baseline: None,
                    current: cs,
                    difference: None,
                    ci95: None,
                    tolerance: 0.0,
                    verdict: Verdict::New,
                    method_absent: b.is_none(),
                },
            };
            g.rows.push(row);
        }
    }
    Ok(Verdicts {
        groups: groups.into_values().collect(),
        tolerance: tol.clone(),
    })
}

fn signed(x: f64, decimals: usize) -> String {
    // Avoid "-0.000".
    let s = format!("{x:+.decimals$}");
    let zero = format!("{:+.decimals$}", 0.0);
    if s == format!("-{}", &zero[1..]) {
        zero
    } else {
        s
    }
}
