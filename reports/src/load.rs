//! Reading a results folder (`grasps.jsonl` + `summary.json`, as `graspbench eval`
//! writes it). Reports read these files only.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use harness::pipeline::{RunSummary, JSONL_FILE, SUMMARY_FILE};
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
    let summary: RunSummary = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a graspbench summary", summary_path.display()))?;
    let jsonl = dir.join(JSONL_FILE);
    let text = std::fs::read_to_string(&jsonl)
        .with_context(|| format!("{}: cannot read", jsonl.display()))?;
    let mut grasps = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let r: GraspResult = serde_json::from_str(line).with_context(|| {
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

/// A figure of one grasp by column key, `None` when the grasp has none.
pub fn figure(r: &GraspResult, key: &str) -> Option<f64> {
    if key == "score" {
        return r.score;
    }
    harness::summary::FIGURES
        .iter()
        .find(|(k, _)| *k == key)
        .and_then(|(_, get)| get(r))
}
