//! Per-grasp result records (`graspbench.result/v1`): the JSONL line that keeps
//! everything, and the CSV row with one column per figure, units in the header.

use serde::{Deserialize, Serialize};

pub const RESULT_SCHEMA: &str = "graspbench.result/v1";

/// The figures of one grasp (cm, cm^3, fractions).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Figures {
    pub max_depth_cm: f64,
    pub mean_depth_cm: f64,
    pub n_inside: usize,
    pub volume_cm3: f64,
    pub contact: bool,
    pub n_contact: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_2mm: Option<bool>,
    pub contact_area_frac: f64,
    /// `None` when the drop test was off or failed (strict).
    pub displacement_cm: Option<f64>,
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

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimOutcome {
    pub mode: String,
    pub engine: String,
    pub failed: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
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
    pub directions: Vec<DirectionResult>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DirectionResult {
    /// `+y`, `-x`, ...: the direction gravity pulled in, in the grasp frame.
    pub gravity: String,
    pub translation_cm: f64,
    pub rotation_deg: f64,
}

/// One line of `grasps.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspResult {
    pub schema: String,
    pub version: String,
    pub protocol: String,
    /// The protocol's version (results written before versions existed are 1).
    #[serde(default = "first_version")]
    pub protocol_version: u32,
    pub id: String,
    pub object: String,
    pub method: String,
    /// Line of the grasp in its input file.
    pub line: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score: Option<f64>,
    /// `ok`, or why the grasp could not be scored.
    pub status: String,
    #[serde(flatten)]
    pub figures: Option<Figures>,
}

/// The version of results and runs that carry none.
pub fn first_version() -> u32 {
    1
}

impl GraspResult {
    pub fn is_ok(&self) -> bool {
        self.status == "ok"
    }
}

/// CSV header: one column a figure, units in the names.
pub const CSV_COLUMNS: &[&str] = &[
    "id",
    "object",
    "method",
    "protocol",
    "protocol_version",
    "status",
    "max_depth_cm",
    "mean_depth_cm",
    "volume_cm3",
    "contact",
    "contact_2mm",
    "contact_area_frac",
    "displacement_cm",
    "sim_success",
    "sim_failed",
    "score",
    "graspbench_version",
];

pub fn csv_row(r: &GraspResult) -> Vec<String> {
    let num = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
    let flag = |v: Option<bool>| {
        v.map(|b| if b { "1" } else { "0" }.to_string())
            .unwrap_or_default()
    };
    let f = r.figures.as_ref();
    let sim = f.and_then(|f| f.sim.as_ref());
    vec![
        r.id.clone(),
        r.object.clone(),
        r.method.clone(),
        r.protocol.clone(),
        r.protocol_version.to_string(),
        r.status.clone(),
        num(f.map(|f| f.max_depth_cm)),
        num(f.map(|f| f.mean_depth_cm)),
        num(f.map(|f| f.volume_cm3)),
        flag(f.map(|f| f.contact)),
        flag(f.and_then(|f| f.contact_2mm)),
        num(f.map(|f| f.contact_area_frac)),
        num(f.and_then(|f| f.displacement_cm)),
        flag(sim.and_then(|s| s.success)),
        flag(sim.map(|s| s.failed)),
        num(r.score),
        r.version.clone(),
    ]
}
