//! Per-grasp result records (`graspbench.result/v1`): the JSONL line that keeps
//! everything, and the CSV row with one column per figure, units in the header.

use serde::{Deserialize, Serialize};

/// The `schema` of every result line.
pub const RESULT_SCHEMA: &str = "graspbench.result/v1";

/// The figures of one grasp (cm, cm^3, fractions).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Figures {
    /// Deepest inside hand vertex's distance to the object (cm): to its surface, or to its
    /// nearest vertex under `oakink`; 0 when no vertex is inside.
    pub max_depth_cm: f64,
    /// Mean of that distance over the inside vertices (cm; G-HOP's avgD); 0 when none is inside.
    pub mean_depth_cm: f64,
    /// Hand vertices inside the object by the protocol's inside test.
    pub n_inside: usize,
    /// Hand-object intersection volume (cm^3), counted by the protocol's volume rule.
    pub volume_cm3: f64,
    /// A hand vertex is in contact: inside, or within the protocol's `contact_m` of the surface.
    pub contact: bool,
    /// Hand vertices in contact by that rule.
    pub n_contact: usize,
    /// `strict`: contact by the tighter 2 mm rule; `None` for protocols without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_2mm: Option<bool>,
    /// Fraction of the open hand's area whose faces have all three vertices in contact.
    pub contact_area_frac: f64,
    /// `None` when the drop test was off or failed (strict).
    pub displacement_cm: Option<f64>,
    /// The drop (or `strict` squeeze) test; `None` when it did not run (`--no-sim`, `halo`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sim: Option<SimOutcome>,
    /// Hand vertices in contact (5 mm rule), for contact-map plots.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_vertices: Option<Vec<u32>>,
    /// The 21 keypoints in the hand's canonical frame (cm, 63 values), for the
    /// diversity figures; parametric hands only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub keypoints_cm: Option<Vec<f64>>,
}

/// How one grasp's simulation went: the legacy drop, or `strict`'s squeeze and holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimOutcome {
    /// The protocol's simulation rule: `legacy`, `legacy-from-origin` (`oakink`) or `strict`.
    pub mode: String,
    /// The physics engine and its version (`rapier3d 0.36.1`, `mujoco 3.17.0`).
    pub engine: String,
    /// The simulation could not run or diverged (`sim_failed` in the CSV).
    pub failed: bool,
    /// Why it failed; `None` when it did not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// How far the object moved (cm): the worst direction under `strict`, OakInk's distance
    /// from the origin under `oakink`, 10 cm for a failed legacy run; `None` for a failed
    /// strict one.
    pub displacement_cm: Option<f64>,
    /// Held: moved less than 2 cm (`strict`: and turned less than 15 deg, in every
    /// direction).
    pub success: Option<bool>,
    /// `strict`: `actuated` (the articulated hand squeezed) or `static` (a mesh hand,
    /// which has no joints, held still).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sim_mode: Option<String>,
    /// What the simulation changed or skipped: the penetration gate, joints outside their
    /// human range, links replaced by capsules.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sim_status: Option<String>,
    /// The motion per direction: one for the legacy drop, six under `strict`; empty when the grasp
    /// was gated or the simulation failed before any direction.
    pub directions: Vec<DirectionResult>,
}

/// The object's motion under one direction of gravity (or of the pulling force, `strict`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DirectionResult {
    /// `+y`, `-x`, ...: the direction gravity pulled in, in the grasp frame.
    pub gravity: String,
    /// How far the object moved (cm).
    pub translation_cm: f64,
    /// How far the object turned (degrees).
    pub rotation_deg: f64,
}

/// One line of `grasps.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspResult {
    /// [`RESULT_SCHEMA`].
    pub schema: String,
    /// The graspbench version that wrote the line.
    pub version: String,
    /// The protocol's name (`strict`, `grasptta`, ...).
    pub protocol: String,
    /// The protocol's version (results written before versions existed are 1).
    #[serde(default = "first_version")]
    pub protocol_version: u32,
    /// The grasp's id; `FILE:LINE` when the line could not be read.
    pub id: String,
    /// The object's id in the object set; empty when the line could not be read.
    pub object: String,
    /// The method that made the grasp; `unknown` when the record names none or cannot be read.
    pub method: String,
    /// Line of the grasp in its input file.
    pub line: usize,
    /// The grasp record's seed, copied through.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// The method's own score of the grasp, copied through from the record.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score: Option<f64>,
    /// `ok`, or why the grasp could not be scored.
    pub status: String,
    /// The figures, flattened into the line; `None` unless `status` is `ok`.
    #[serde(flatten)]
    pub figures: Option<Figures>,
}

/// The version of results and runs that carry none.
pub fn first_version() -> u32 {
    1
}

impl GraspResult {
    /// Whether the grasp was scored (`status` is `ok`).
    pub fn is_ok(&self) -> bool {
        self.status == "ok"
    }
}

/// The record's own columns, before the figures.
const CSV_LEADING: [&str; 6] = [
    "id",
    "object",
    "method",
    "protocol",
    "protocol_version",
    "status",
];
/// After the figures: the drop test's failure flag, the record's score, the version.
const CSV_TRAILING: [&str; 3] = ["sim_failed", "score", "graspbench_version"];

/// CSV header: the record's columns, one column per measured figure (in
/// [`FIGURES`](crate::figures::FIGURES) order, units in the names), then `sim_failed`,
/// `score` and the version.
pub fn csv_columns() -> Vec<&'static str> {
    let figures = crate::figures::per_grasp().map(|(f, ..)| f.key);
    CSV_LEADING
        .into_iter()
        .chain(figures)
        .chain(CSV_TRAILING)
        .collect()
}

/// One CSV row, in [`csv_columns`] order; an absent value is an empty cell.
pub fn csv_row(r: &GraspResult) -> Vec<String> {
    let num = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
    let flag = |v: Option<bool>| {
        v.map(|b| if b { "1" } else { "0" }.to_string())
            .unwrap_or_default()
    };
    let sim = r.figures.as_ref().and_then(|f| f.sim.as_ref());
    let mut row = vec![
        r.id.clone(),
        r.object.clone(),
        r.method.clone(),
        r.protocol.clone(),
        r.protocol_version.to_string(),
        r.status.clone(),
    ];
    row.extend(
        crate::figures::per_grasp().map(|(_, read, csv, _)| match csv {
            crate::figures::Csv::Number => num(read(r)),
            crate::figures::Csv::Flag => flag(read(r).map(|v| v != 0.0)),
        }),
    );
    row.extend([flag(sim.map(|s| s.failed)), num(r.score), r.version.clone()]);
    row
}
