//! `eval` as a library call: stream a grasp file, score grasps in parallel, write each
//! result as it is ready and in input order (appended and flushed, so an interrupted
//! run loses nothing and a rerun in the same folder resumes), then summarise.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::fsutil::write_atomic;
use crate::results::GraspResult;
use crate::summary::MethodSummary;

mod merge;
mod resume;
mod run;
mod shard;

pub use merge::merge;
pub use run::run;
pub use shard::Shard;

/// How a run reports progress and warnings; the command line draws bars, tests and
/// libraries stay quiet.
pub trait Progress: Sync {
    /// `total` grasps in the input, `done` of them already scored by an earlier run.
    fn start(&self, total: u64, done: u64);
    /// `n` more lines of the grasp file read and done (those outside the shard included).
    fn advance(&self, n: u64);
    /// A warning; the run also records it in `summary.json`.
    fn warn(&self, message: &str);
    /// Scoring is done; the summary is still to be written.
    fn finish(&self);
}

/// Reports nothing.
pub struct Quiet;

impl Progress for Quiet {
    fn start(&self, _: u64, _: u64) {}
    fn advance(&self, _: u64) {}
    fn warn(&self, _: &str) {}
    fn finish(&self) {}
}

/// How a run is carried out: threads and share (neither changes any grasp's figures).
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Worker threads; results do not depend on it.
    pub threads: usize,
    /// Score only this share of the grasps; [`merge`] joins the shards.
    pub shard: Option<Shard>,
}

/// The settings a run's results depend on; a resumed run must match them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// `graspbench.run/v1`.
    pub schema: String,
    /// The graspbench version that wrote the results.
    pub version: String,
    /// The protocol's name, e.g. `strict`.
    pub protocol: String,
    /// Runs written before protocols had versions are version 1.
    #[serde(default = "crate::results::first_version")]
    pub protocol_version: u32,
    /// The object set as given: a manifest path or `builtin:NAME`.
    pub objects: String,
    /// SHA-256 (hex) of the grasp file's bytes.
    pub grasps_sha256: String,
    /// Whether drop tests ran (`false`: `--no-sim`).
    pub simulate: bool,
    /// The drop tests' engine and its version; `none` when no drop test ran (runs
    /// written before engines could be chosen: `rapier3d`).
    #[serde(default = "first_engine")]
    pub engine: String,
    /// The legacy drop test's gravity axis in the grasp frame, e.g. `+y`.
    pub gravity_axis: String,
    /// The `--hand-model` override; `None`: each record's own `hand.model`.
    pub hand_model: Option<String>,
    /// The folder of the user's MANO files, if one was given.
    pub mano_dir: Option<PathBuf>,
    /// The convex decomposition the drop tests use, with the protocol's vertex cap.
    pub decomposition: sim::DecompositionParams,
    /// `K/N` for one share of the grasps; absent for a whole run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
}

/// The engine of runs written before `--engine`.
fn first_engine() -> String {
    "rapier3d".into()
}

/// What a run read: `summary.json`'s `inputs` (fields in the order the file has them).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunInputs {
    /// The grasp file, as given.
    #[serde(default)]
    pub grasps: String,
    /// SHA-256 (hex) of the grasp file's bytes.
    #[serde(default)]
    pub grasps_sha256: String,
    /// The set's name (`ho3d`, `primitives`, a manifest's `name`).
    #[serde(default)]
    pub object_set: String,
    /// The set as given: a manifest path or `builtin:NAME`.
    #[serde(default)]
    pub objects: String,
}

impl RunInputs {
    /// The set a run scored, for tables and keys: its name, else how it was given
    /// (summaries that predate the name), else `?`.
    pub fn object_set(&self) -> &str {
        [&self.object_set, &self.objects]
            .into_iter()
            .find(|s| !s.is_empty())
            .map_or("?", |s| s.as_str())
    }
}

/// `summary.json`: the aggregated figures per method, and what produced them.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunSummary {
    /// `graspbench.summary/v1` (`summary::SUMMARY_SCHEMA`).
    pub schema: String,
    /// The graspbench version that wrote it.
    pub version: String,
    /// The protocol with all its parameters, as serialised from `Protocol`.
    pub protocol: serde_json::Value,
    /// Figure key -> its unit, or what its value means (e.g. `cm`, `cm^3`).
    pub units: BTreeMap<String, String>,
    /// `"off"`, or the engine, mode, gravity axis, parameters and decomposition.
    pub simulation: serde_json::Value,
    /// The `--hand-model` override, or `per record`.
    pub hand_model: String,
    /// The grasp file and object set read.
    pub inputs: RunInputs,
    /// Results, one per non-blank input line (of this share), failed ones included.
    pub n_grasps: usize,
    /// Results whose status is not `ok` (unreadable line, duplicate id, scoring error).
    pub n_failed: usize,
    /// The bootstrap interval's settings: `resamples`, `seed`, `interval` (0.95).
    pub bootstrap: serde_json::Value,
    /// Each method's figures, keyed by the records' `method`.
    pub methods: BTreeMap<String, MethodSummary>,
    /// Sorted and without repeats, so the bytes do not depend on the thread count.
    pub warnings: Vec<String>,
    /// `K/N` when these are the results of one share of the grasps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
}

/// What [`run()`] returns: where the results went and how many there are.
#[derive(Debug)]
pub struct RunReport {
    /// The results folder.
    pub out_dir: PathBuf,
    /// Results in the folder, resumed ones included (`RunSummary::n_grasps`).
    pub n_grasps: usize,
    /// Results that are not `ok` (`RunSummary::n_failed`).
    pub n_failed: usize,
    /// Results kept from an earlier, interrupted run in the same folder.
    pub n_resumed: usize,
    /// The summary, as written to `summary.json`.
    pub summary: RunSummary,
}

const RUN_FILE: &str = "run.json";

/// Per-grasp results, one `graspbench.result/v1` record a line, in input order.
pub const JSONL_FILE: &str = "grasps.jsonl";

/// The same results as a table: one row a grasp, columns as `results::csv_columns`.
pub const CSV_FILE: &str = "grasps.csv";

/// The run's summary ([`RunSummary`]), written atomically at the end.
pub const SUMMARY_FILE: &str = "summary.json";

/// `summary.json`'s `units`: what each aggregated figure's value means.
fn units() -> BTreeMap<String, String> {
    crate::figures::FIGURES
        .iter()
        .filter(|f| !matches!(f.source, crate::figures::Source::Record(_)))
        .map(|f| (f.key.to_string(), (f.meaning)()))
        .collect()
}

/// Writes the summary and reports the run.
fn finish(out_dir: &Path, summary: RunSummary, n_resumed: usize) -> Result<RunReport> {
    write_atomic(
        &out_dir.join(SUMMARY_FILE),
        &serde_json::to_vec_pretty(&summary).expect("summary serialises"),
    )?;
    Ok(RunReport {
        out_dir: out_dir.to_path_buf(),
        n_grasps: summary.n_grasps,
        n_failed: summary.n_failed,
        n_resumed,
        summary,
    })
}

/// Lines in order, each once.
fn sorted_unique(mut v: Vec<String>) -> Vec<String> {
    v.sort();
    v.dedup();
    v
}

/// The part of a result the summary needs (drops the contact map).
fn light(mut r: GraspResult) -> GraspResult {
    if let Some(f) = &mut r.figures {
        f.contact_vertices = None;
    }
    r
}
