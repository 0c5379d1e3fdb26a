//! Reading a results folder (`grasps.jsonl` + `summary.json`, as `graspbench eval`
//! writes it). Reports read these files only.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use harness::pipeline::{RunSummary, CSV_FILE, JSONL_FILE, SUMMARY_FILE};
use harness::results::GraspResult;

/// One results folder: its summary and every per-grasp result, in file order.
#[derive(Clone, Debug)]
pub struct Results {
    pub dir: PathBuf,
    pub summary: RunSummary,
    pub grasps: Vec<GraspResult>,
}

impl Results {
    /// The protocol's name from the summary.
    pub fn protocol(&self) -> &str {
        self.summary
            .protocol
            .get("name")
            .and_then(|v| v.as_str())
            .unwrap_or("?")
    }

    /// The protocol's version from the summary.
    pub fn protocol_version(&self) -> u64 {
        protocol_version(&self.summary.protocol)
    }

    /// `strict v3`: the protocol and its version, as plots name them.
    pub fn protocol_label(&self) -> String {
        format!("{} v{}", self.protocol(), self.protocol_version())
    }

    /// The engine (and its version) the run's drop tests used; `None` when none ran.
    pub fn engine(&self) -> Option<&str> {
        self.summary
            .simulation
            .get("engine")
            .and_then(serde_json::Value::as_str)
    }
}

/// A protocol definition's `version` (summaries written before versions existed are 1).
pub fn protocol_version(definition: &serde_json::Value) -> u64 {
    definition
        .get("version")
        .and_then(serde_json::Value::as_u64)
        .unwrap_or(1)
}

/// Reads what a user names on the command line: a results folder (or its
/// `summary.json`), or a folder that holds results folders (as `graspbench demo` and
/// `sweep` write them), each of those in the order of their names.
pub fn load_all(path: &Path) -> Result<Vec<Results>> {
    if path.is_file() || path.join(SUMMARY_FILE).exists() || !path.is_dir() {
        return Ok(vec![load(path)?]);
    }
    // What `eval` writes as it goes (a folder of grasp files may hold a grasps.jsonl).
    if path.join(JSONL_FILE).exists() && path.join(CSV_FILE).exists() {
        bail!(
            "{}: has {JSONL_FILE} but no {SUMMARY_FILE}: the run did not finish; rerun the same `graspbench eval` command to resume it",
            path.display()
        );
    }
    let entries = std::fs::read_dir(path)
        .with_context(|| format!("{}: cannot read the folder", path.display()))?;
    let mut inner: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join(SUMMARY_FILE).is_file())
        .collect();
    if inner.is_empty() {
        bail!(
            "{}: no {SUMMARY_FILE}, and no results folder inside; point to a folder written by `graspbench eval` (or finish that run)",
            path.display()
        );
    }
    inner.sort();
    inner.iter().map(|p| load(p)).collect()
}

/// Reads a results folder, or the folder holding a given `summary.json`.
pub fn load(path: &Path) -> Result<Results> {
    let dir = if path.is_file() {
        path.parent().unwrap_or(Path::new(".")).to_path_buf()
    } else {
        path.to_path_buf()
    };
    let summary_path = dir.join(SUMMARY_FILE);
    if !summary_path.exists() {
        bail!(
            "{}: no {SUMMARY_FILE}; point to a folder written by `graspbench eval` (or finish that run)",
            dir.display()
        );
    }
    let text = std::fs::read_to_string(&summary_path)
        .with_context(|| format!("{}: cannot read", summary_path.display()))?;
    let summary: serde_json::Value = serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: not JSON, so not a graspbench summary",
            summary_path.display()
        )
    })?;
    check_schema(&summary, "summary", &summary_path.display().to_string())?;
    let version = summary["version"].as_str().unwrap_or("?").to_string();
    let summary: RunSummary = serde_json::from_value(summary).with_context(|| {
        if version == harness::VERSION {
            format!("{}: not a graspbench summary", summary_path.display())
        } else {
            format!(
                "{}: graspbench {version} wrote it, and this graspbench ({}) cannot read it: rescore the grasps with this graspbench",
                summary_path.display(),
                harness::VERSION
            )
        }
    })?;
    let jsonl = dir.join(JSONL_FILE);
    let text = std::fs::read_to_string(&jsonl)
        .with_context(|| format!("{}: cannot read", jsonl.display()))?;
    let mut grasps = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let here = || format!("{}:{}", jsonl.display(), i + 1);
        let value: serde_json::Value = serde_json::from_str(line)
            .with_context(|| format!("{}: not JSON, so not a graspbench result line", here()))?;
        check_schema(&value, "result", &here())?;
        let r: GraspResult = serde_json::from_value(value).with_context(|| {
            format!(
                "{}:{}: not a graspbench result line",
                jsonl.display(),
                i + 1
            )
        })?;
        grasps.push(r);
    }
    Ok(Results {
        dir,
        summary,
        grasps,
    })
}

/// Refuses a file whose `schema` another graspbench version wrote (e.g.
/// `graspbench.summary/v2`): its fields may mean other things than this build's. `at`
/// names the file (and line).
fn check_schema(value: &serde_json::Value, kind: &str, at: &str) -> Result<()> {
    match value.get("schema").and_then(|s| s.as_str()) {
        Some(s) => harness::grasp::check_schema(s, kind).map_err(|m| {
            anyhow::anyhow!(
                "{at}: {m}, or rescore with this graspbench (results of other versions are not read)"
            )
        }),
        None => Ok(()),
    }
}

/// A figure of one grasp by key, `None` when the grasp has none.
pub fn figure(r: &GraspResult, key: &str) -> Option<f64> {
    harness::figures::by_key(key).and_then(|f| f.read(r))
}

/// G-HOP Tab. 3's ranking rows: a copy of `r` where every method whose scored grasps
/// carry `key` also appears as `"{method} (best 10% by {key})"` and `"... (worst 10% ...)"`
/// (for `fraction` 0.1). Grasps are ranked within their object, as G-HOP ranks the
/// grasps it made for one object: a score whose level follows the object (G-HOP's does,
/// by far more than an object's grasps differ) would otherwise pick the grasps of the
/// lowest-scoring object. Per object: its grasps sorted in the column's better
/// direction (ties by id), the first and last `ceil(fraction n)`; an object with a
/// single such grasp ranks nothing and is left out. The summary's per-method figures
/// are recomputed over the new methods' grasps as for any method.
pub fn with_rank_split(r: &Results, key: &str, fraction: f64) -> Result<Results> {
    let col =
        harness::figures::by_key(key).with_context(|| format!("--rank-by {key}: not a column"))?;
    if !(fraction > 0.0 && fraction <= 0.5) {
        bail!("--rank-fraction {fraction}: give a fraction in (0, 0.5]");
    }
    let pct = (fraction * 100.0).round();
    let mut extra = Vec::new();
    for method in r.summary.methods.keys() {
        let mut by_object: std::collections::BTreeMap<&str, Vec<(&GraspResult, f64)>> =
            Default::default();
        for g in r.grasps.iter().filter(|g| &g.method == method && g.is_ok()) {
            if let Some(v) = figure(g, key).filter(|v| v.is_finite()) {
                by_object.entry(&g.object).or_default().push((g, v));
            }
        }
        for ranked in by_object.values_mut().filter(|v| v.len() > 1) {
            ranked.sort_by(|a, b| a.1.total_cmp(&b.1).then_with(|| a.0.id.cmp(&b.0.id)));
            if col.better == harness::figures::Better::Higher {
                ranked.reverse();
            }
            let k = (fraction * ranked.len() as f64).ceil() as usize;
            for (label, part) in [
                ("best", &ranked[..k]),
                ("worst", &ranked[ranked.len() - k..]),
            ] {
                for (g, _) in part {
                    let mut g = (*g).clone();
                    g.method = format!("{method} ({label} {pct}% by {key})");
                    extra.push(g);
                }
            }
        }
    }
    let mut out = Results {
        dir: r.dir.clone(),
        summary: r.summary.clone(),
        grasps: r.grasps.clone(),
    };
    for (m, s) in harness::summary::summarize(&extra) {
        out.summary.methods.insert(m, s);
    }
    out.grasps.extend(extra);
    Ok(out)
}
