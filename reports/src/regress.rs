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
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use harness::rng::SplitMix64;
use harness::summary::{quantile, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED};
use serde::Serialize;

use crate::columns::{Better, Column, COLUMNS};

/// The failure rate as a figure: per grasp 1 when it could not be scored, else 0.
pub const FAILED: Column = Column {
    key: "failed",
    label: "failed",
    unit: "",
    decimals: 3,
    better: Better::Lower,
};
use crate::load::{figure, Results};

/// Allowed worsening (and required improvement) per figure key.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Tolerance {
    /// `[tolerance]`: absolute, in the figure's unit.
    pub absolute: BTreeMap<String, f64>,
    /// `[relative]`: a fraction of the baseline mean's magnitude.
    pub relative: BTreeMap<String, f64>,
}

impl Tolerance {
    /// Reads a TOML tolerance file:
    ///
    /// ```toml
    /// [tolerance]          # absolute, in the figure's unit
    /// max_depth_cm = 0.05
    /// volume_cm3 = 0.5
    /// [relative]           # fraction of |baseline mean|
    /// displacement_cm = 0.1
    /// ```
    ///
    /// Keys are figure keys of [`COLUMNS`]; an unknown table or key, or a value that is
    /// not a finite number >= 0, is an error naming the file and the key.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read tolerance file", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// As [`Tolerance::load`], from text; `origin` names the source in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self> {
        let table: toml::Table =
            toml::from_str(text).with_context(|| format!("{origin}: not a TOML tolerance file"))?;
        let mut tol = Tolerance::default();
        for (section, value) in &table {
            let target = match section.as_str() {
                "tolerance" => &mut tol.absolute,
                "relative" => &mut tol.relative,
                other => bail!(
                    "{origin}: unknown key `{other}` (expected the tables [tolerance] and [relative])"
                ),
            };
            let Some(entries) = value.as_table() else {
                bail!("{origin}: `{section}` must be a table, e.g. [{section}]");
            };
            for (key, v) in entries {
                if crate::columns::column(key).is_none() && key != FAILED.key {
                    let known: Vec<&str> = COLUMNS.iter().chain([&FAILED]).map(|c| c.key).collect();
                    bail!(
                        "{origin}: unknown key `{key}` in [{section}] (known figures: {})",
                        known.join(", ")
                    );
                }
                let x = match v {
                    toml::Value::Float(x) => *x,
                    toml::Value::Integer(i) => *i as f64,
                    _ => bail!("{origin}: [{section}] {key} must be a number"),
                };
                if !x.is_finite() || x < 0.0 {
                    bail!("{origin}: [{section}] {key} = {x} must be a finite number >= 0");
                }
                target.insert(key.clone(), x);
            }
        }
        Ok(tol)
    }

    /// Allowed change of a figure whose baseline mean is `baseline_mean`:
    /// `max(absolute, relative * |baseline_mean|)`.
    pub fn allowed(&self, key: &str, baseline_mean: f64) -> f64 {
        let abs = self.absolute.get(key).copied().unwrap_or(0.0);
        let rel = self.relative.get(key).copied().unwrap_or(0.0) * baseline_mean.abs();
        abs.max(rel)
    }
}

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
    /// Figure key, as in [`COLUMNS`].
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
    pub fn column(&self) -> &'static Column {
        match self.figure.as_str() {
            "failed" => &FAILED,
            key => crate::columns::column(key).expect("rows hold COLUMNS keys or `failed`"),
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
    /// By method (sorted), then figure in [`COLUMNS`] order.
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

/// The object set a folder was run on (`inputs.object_set`, else `inputs.objects`).
fn object_set(r: &Results) -> String {
    let inputs = &r.summary.inputs;
    inputs
        .get("object_set")
        .or_else(|| inputs.get("objects"))
        .and_then(|v| v.as_str())
        .unwrap_or("?")
        .to_string()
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
            let key = (r.protocol().to_string(), object_set(r), m);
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

/// A definition's `version` (summaries written before versions existed are 1).
fn protocol_version(definition: &serde_json::Value) -> u64 {
    definition
        .get("version")
        .and_then(serde_json::Value::as_u64)
        .unwrap_or(1)
}

fn check_protocols(baseline: &[Results], current: &[Results]) -> Result<()> {
    let by_set = |side: &[Results]| {
        let mut m: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        for (i, r) in side.iter().enumerate() {
            m.entry(object_set(r)).or_default().push(i);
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

/// Per-grasp values of one method and figure (grasps without the figure left out); for
/// [`FAILED`], 1 or 0 for every grasp.
fn values(r: &Results, method: &str, key: &str) -> Vec<f64> {
    let grasps = r.grasps.iter().filter(|g| g.method == method);
    if key == FAILED.key {
        return grasps.map(|g| f64::from(u8::from(!g.is_ok()))).collect();
    }
    grasps.filter_map(|g| figure(g, key)).collect()
}

fn mean(v: &[f64]) -> f64 {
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

/// Compares every (protocol, object set, method) cell and figure of `baseline` with
/// `current`. See the module documentation for matching, statistics and verdicts.
pub fn compare(baseline: &[Results], current: &[Results], tol: &Tolerance) -> Result<Verdicts> {
    check_protocols(baseline, current)?;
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
        for col in COLUMNS.iter().chain([&FAILED]) {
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

fn md_escape(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

fn list(v: &[String]) -> String {
    if v.is_empty() {
        "-".into()
    } else {
        v.join(", ")
    }
}

fn counts_line(c: &Counts) -> String {
    format!(
        "{} worse, {} missing, {} better, {} same, {} new",
        c.worse, c.missing, c.better, c.same, c.new
    )
}

/// A Markdown summary for a CI log: a PASS/FAIL line with counts, then one table per
/// (protocol, object set) naming both sides' folders and graspbench versions.
pub fn markdown(v: &Verdicts) -> String {
    let c = v.counts();
    let mut out = format!(
        "**Regression check: {}** ({}; {} comparisons)\n\n",
        if v.regressed() { "FAIL" } else { "PASS" },
        counts_line(&c),
        c.total()
    );
    let _ = writeln!(
        out,
        "Difference = current − baseline with a 95% percentile-bootstrap interval \
         ({BOOTSTRAP_RESAMPLES} resamples of each side, seed {BOOTSTRAP_SEED:#x}). \
         worse/better = the whole interval beyond zero and the change beyond the tolerance \
         (for `failed`, the rate of grasps that could not be scored: the change beyond the \
         tolerance); missing (in the baseline, not in the current run) fails.\n"
    );
    if v.groups.is_empty() {
        out.push_str("Nothing to compare.\n");
    }
    for g in &v.groups {
        let _ = writeln!(
            out,
            "### Protocol `{}`, objects `{}`\n\nbaseline: graspbench {} ({})  \ncurrent: graspbench {} ({})  \n{}\n",
            g.protocol,
            g.object_set,
            list(&g.baseline_versions),
            list(&g.baseline_dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>()),
            list(&g.current_versions),
            list(&g.current_dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>()),
            counts_line(&count(g.rows.iter())),
        );
        out.push_str("| method | figure | baseline | current | difference [95% CI] | tolerance | verdict |\n");
        out.push_str("|---|---|---:|---:|---:|---:|---|\n");
        for r in &g.rows {
            let col = r.column();
            let d = col.decimals;
            let mean = |s: &Option<Side>| {
                s.as_ref()
                    .map(|s| format!("{:.d$}", s.mean))
                    .unwrap_or_else(|| "-".into())
            };
            let diff = match (r.difference, r.ci95) {
                (Some(x), Some([lo, hi])) => {
                    format!("{} [{}, {}]", signed(x, d), signed(lo, d), signed(hi, d))
                }
                _ if r.method_absent && r.verdict == Verdict::Missing => "method absent".into(),
                _ if r.method_absent => "new method".into(),
                _ => "-".into(),
            };
            let tol = if r.tolerance > 0.0 {
                format!("{:.d$}", r.tolerance, d = d.max(2))
            } else {
                "0".into()
            };
            let _ = writeln!(
                out,
                "| {} | {} {} | {} | {} | {} | {} | {} {} |",
                md_escape(&r.method),
                md_escape(&col.header()),
                col.better.arrow(),
                mean(&r.baseline),
                mean(&r.current),
                diff,
                tol,
                r.verdict.marker(),
                r.verdict.as_str()
            );
        }
        out.push('\n');
    }
    out
}

/// Escapes text for XML attributes and character data; drops characters XML 1.0 forbids.
fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\t' => out.push_str("&#9;"),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => {}
            c => out.push(c),
        }
    }
    out
}

fn failure_message(r: &Row) -> String {
    let col = r.column();
    let unit = if col.unit.is_empty() {
        String::new()
    } else {
        format!(" {}", col.unit)
    };
    let d = col.decimals;
    match (r.verdict, r.difference, r.ci95) {
        (Verdict::Worse, Some(x), Some([lo, hi])) => format!(
            "{} worse: {}{unit} [95% CI {}, {}] (baseline {:.d$}, current {:.d$}, tolerance {}{unit}, {} is better)",
            col.key,
            signed(x, d),
            signed(lo, d),
            signed(hi, d),
            r.baseline.as_ref().map_or(f64::NAN, |s| s.mean),
            r.current.as_ref().map_or(f64::NAN, |s| s.mean),
            r.tolerance,
            match col.better {
                Better::Lower => "lower",
                Better::Higher => "higher",
            }
        ),
        (Verdict::Missing, _, _) if r.method_absent => format!(
            "method `{}` is missing from the current results ({} was in the baseline)",
            r.method, col.key
        ),
        (Verdict::Missing, _, _) => format!(
            "figure {} is missing from the current results of method `{}`",
            col.key, r.method
        ),
        _ => r.verdict.as_str().to_string(),
    }
}

/// JUnit XML: `testsuites` > one `testsuite` per (protocol, object set, method), named
/// `protocol/object_set/method` > one `testcase` per figure, with a `failure` for worse
/// and missing.
pub fn junit(v: &Verdicts) -> String {
    let c = v.counts();
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        out,
        "<testsuites name=\"graspbench regress\" tests=\"{}\" failures=\"{}\" errors=\"0\">",
        c.total(),
        c.failures()
    );
    for g in &v.groups {
        let mut by_method: BTreeMap<&str, Vec<&Row>> = BTreeMap::new();
        for r in &g.rows {
            by_method.entry(r.method.as_str()).or_default().push(r);
        }
        for (method, rows) in by_method {
            let mc = count(rows.iter().copied());
            let suite = format!("{}/{}/{}", g.protocol, g.object_set, method);
            let _ = writeln!(
                out,
                "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{}\" errors=\"0\" skipped=\"0\">",
                xml_escape(&suite),
                mc.total(),
                mc.failures()
            );
            out.push_str("    <properties>\n");
            for (name, value) in [
                ("protocol", g.protocol.clone()),
                ("object_set", g.object_set.clone()),
                ("baseline_version", g.baseline_versions.join(", ")),
                ("current_version", g.current_versions.join(", ")),
            ] {
                let _ = writeln!(
                    out,
                    "      <property name=\"{name}\" value=\"{}\"/>",
                    xml_escape(&value)
                );
            }
            out.push_str("    </properties>\n");
            let classname = format!("graspbench.{}.{}.{}", g.protocol, g.object_set, method);
            for r in rows {
                let head = format!(
                    "    <testcase classname=\"{}\" name=\"{}\"",
                    xml_escape(&classname),
                    xml_escape(&r.figure)
                );
                if r.verdict.is_failure() {
                    let msg = failure_message(r);
                    let _ = writeln!(
                        out,
                        "{head}>\n      <failure message=\"{}\" type=\"{}\">{}</failure>\n    </testcase>",
                        xml_escape(&msg),
                        r.verdict.as_str(),
                        xml_escape(&msg)
                    );
                } else {
                    let detail = match (r.difference, r.ci95) {
                        (Some(x), Some([lo, hi])) => {
                            format!("{}: difference {x} [95% CI {lo}, {hi}]", r.verdict.as_str())
                        }
                        _ => r.verdict.as_str().to_string(),
                    };
                    let _ = writeln!(
                        out,
                        "{head}>\n      <system-out>{}</system-out>\n    </testcase>",
                        xml_escape(&detail)
                    );
                }
            }
            out.push_str("  </testsuite>\n");
        }
    }
    out.push_str("</testsuites>\n");
    out
}
