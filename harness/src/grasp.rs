//! Grasp records (`graspbench.grasp/v1`, JSON Lines) and their streaming reader.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::pose::Pose;

/// The `schema` value of the grasp records this build reads and writes.
pub const GRASP_SCHEMA: &str = "graspbench.grasp/v1";

/// One grasp: one line of a `graspbench.grasp/v1` JSON Lines file.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GraspRecord {
    /// `graspbench.grasp/v1` ([`GRASP_SCHEMA`]) or absent; other versions are refused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub schema: Option<String>,
    /// Grasp id, non-empty and unique in the file (a repeat fails); results are keyed by it.
    pub id: String,
    /// Id of the object in the object set, e.g. `ycb/025_mug`.
    pub object: String,
    /// Method that made the grasp; the summary groups by it. `unknown` when absent.
    #[serde(default = "unknown_method")]
    pub method: String,
    /// The per-grasp seed a generator used, so the grasp can be regenerated alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// The hand: a model and its parameters, or a mesh file.
    pub hand: HandSpec,
    /// Maps object-mesh coordinates into the hand's frame; `None` is the identity.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_pose: Option<PoseSpec>,
    /// The generator's ranking score (lower is better); carried into the results as is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score: Option<f64>,
    /// Free-form JSON from the generator or adapter (e.g. the source file); not scored.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub meta: Option<serde_json::Value>,
}

fn unknown_method() -> String {
    "unknown".into()
}

/// The hand of a grasp: a parametric model (`mano`, `open`) or a mesh file (`mesh`).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct HandSpec {
    /// Hand model name: `mesh`, `mano` or `open` (see [`crate::hand::hand_model`]).
    pub model: String,
    /// `right` or `left`; `None` is `right`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side: Option<String>,
    /// Global orientation: 3 axis-angle values (radians); `None` is zero.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub global_orient: Option<Vec<f64>>,
    /// 45 axis-angle values (15 joints x 3, radians), or 48 with the global orientation
    /// first; PCA coefficients are refused. `None` is zero.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hand_pose: Option<Vec<f64>>,
    /// Shape coefficients, up to the model's count (MANO: 10), zero-padded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub betas: Option<Vec<f64>>,
    /// Translation of the posed hand: 3 values in metres; `None` is zero.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transl: Option<Vec<f64>>,
    /// `true`: `hand_pose` is the pose itself; `false` or `None` (MANO's default): the
    /// model's mean pose is added to it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flat_hand_mean: Option<bool>,
    /// For `mesh`: an OBJ/PLY/STL file, relative to the grasp file's folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    /// For `mano`: a subject's own rest template (a mesh file of MANO's 778 vertices in
    /// MANO's order, metres, relative to the grasp file's folder) used in place of
    /// MANO's `v_template`, as GRAB's per-subject hands are; joints are regressed from it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v_template: Option<String>,
}

/// `object_pose`: a rotation (3x3 matrix, `quat_wxyz` or `axis_angle`) and a translation.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// The rotation in any of its forms. At most one of this, `quat_wxyz` and `axis_angle`
    /// may be given; none is the identity.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<RotationSpec>,
    /// The rotation as a quaternion (w, x, y, z); normalised when read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quat_wxyz: Option<[f64; 4]>,
    /// The rotation as its axis scaled by its angle (radians).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis_angle: Option<[f64; 3]>,
    /// Translation in metres, in the hand's frame; `None` is zero.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub translation: Option<[f64; 3]>,
}

/// `object_pose.rotation`: a matrix, or an object holding `quat_wxyz` or `axis_angle`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(untagged)]
pub enum RotationSpec {
    /// A 3x3 rotation matrix, row-major (each inner array is a row).
    Matrix([[f64; 3]; 3]),
    /// `{"quat_wxyz": [w, x, y, z]}`; normalised when read.
    Quat {
        /// The quaternion, scalar first.
        quat_wxyz: [f64; 4],
    },
    /// `{"axis_angle": [x, y, z]}`.
    AxisAngle {
        /// The rotation axis scaled by the angle (radians).
        axis_angle: [f64; 3],
    },
}

impl PoseSpec {
    /// The pose this spec gives, or why it is not one: a rotation given twice, a zero
    /// quaternion, a non-finite entry, or a matrix that is not a rotation (to 1e-4).
    pub fn resolve(&self) -> Result<Pose> {
        let given = [
            self.rotation.is_some(),
            self.quat_wxyz.is_some(),
            self.axis_angle.is_some(),
        ];
        if given.iter().filter(|g| **g).count() > 1 {
            return Err(Error::input(
                "object_pose gives its rotation twice: use one of rotation, quat_wxyz, axis_angle",
            ));
        }
        let rotation = match (self.rotation.clone(), self.quat_wxyz, self.axis_angle) {
            (Some(RotationSpec::Matrix(m)), _, _) => m,
            (Some(RotationSpec::Quat { quat_wxyz: q }), _, _) | (None, Some(q), _) => {
                Pose::rotation_from_quat_wxyz(q)
                    .ok_or_else(|| Error::input("object_pose quat_wxyz is zero or not finite"))?
            }
            (Some(RotationSpec::AxisAngle { axis_angle: a }), _, _) | (None, None, Some(a)) => {
                if a.iter().any(|c| !c.is_finite()) {
                    return Err(Error::input(
                        "object_pose axis_angle has a NaN or infinite entry",
                    ));
                }
                Pose::rotation_from_axis_angle(a)
            }
            (None, None, None) => Pose::IDENTITY.rotation,
        };
        if let Some(defect) = Pose::rotation_defect(&rotation) {
            return Err(Error::input(format!(
                "object_pose: {defect}: give a rotation (orthonormal rows to 1e-4, determinant +1); \
                 an object's scale belongs in the manifest's `scale`"
            )));
        }
        let translation = self.translation.unwrap_or([0.0; 3]);
        if translation.iter().any(|c| !c.is_finite()) {
            return Err(Error::input(
                "object_pose translation has a NaN or infinite entry",
            ));
        }
        Ok(Pose {
            rotation,
            translation,
        })
    }
}

impl GraspRecord {
    /// A record as a generator returns it: its hand, the rest empty, for
    /// [`crate::generate::generate_file`] to fill in (id, object, method, seed, schema).
    pub fn generated(hand: HandSpec) -> GraspRecord {
        GraspRecord {
            schema: None,
            id: String::new(),
            object: String::new(),
            method: String::new(),
            seed: None,
            hand,
            object_pose: None,
            score: None,
            meta: None,
        }
    }

    /// The record's object pose, resolved and checked; the identity when it has none.
    pub fn pose(&self) -> Result<Pose> {
        self.object_pose
            .as_ref()
            .map(PoseSpec::resolve)
            .unwrap_or(Ok(Pose::IDENTITY))
    }
}

/// Refuses a schema whose kind or major version this build does not read.
pub fn check_schema(schema: &str, kind: &str) -> std::result::Result<(), String> {
    let want = format!("graspbench.{kind}/v1");
    if schema == want {
        return Ok(());
    }
    Err(match schema.strip_prefix(&format!("graspbench.{kind}/v")) {
        Some(v) => format!(
            "schema `{schema}`: version {v} is not known to graspbench {} (it reads `{want}`); upgrade graspbench",
            crate::VERSION
        ),
        None => format!("schema `{schema}` is not `{want}`"),
    })
}

/// One line of a grasp file: the record, or why it could not be read.
pub struct GraspLine {
    /// 1-based line number.
    pub line: usize,
    /// The parsed, checked record, or why the line is not one (the grasp then fails).
    pub record: std::result::Result<GraspRecord, String>,
}

/// The longest grasp-file line kept, its line end included (64 MiB): a record is a few
/// kilobytes, so a longer line is not one. It fails as a grasp (the rest of it is read
/// past, not kept) and the next lines are read as usual.
pub const MAX_LINE_BYTES: usize = 64 << 20;

/// Streams a JSON Lines grasp file; blank lines are skipped.
pub struct GraspReader {
    path: PathBuf,
    input: Box<dyn BufRead + Send>,
    line: usize,
    buf: Vec<u8>,
    /// The line just read was over [`MAX_LINE_BYTES`].
    too_long: bool,
}

impl GraspReader {
    /// Opens a grasp file for reading; fails only if it cannot be opened.
    pub fn open(path: &Path) -> Result<GraspReader> {
        let f = std::fs::File::open(path)
            .map_err(|e| Error::file(path, format!("cannot open the grasp file: {e}")))?;
        Ok(GraspReader::from_reader(path, BufReader::new(f)))
    }

    /// Reads grasp lines from `input`; `path` names it in errors and is the folder that
    /// `mesh` hands are relative to.
    pub fn from_reader(path: &Path, input: impl BufRead + Send + 'static) -> GraspReader {
        GraspReader {
            path: path.to_path_buf(),
            input: Box::new(input),
            line: 0,
            // Reserved, not touched: a long line is never copied while it grows, so the
            // memory it takes is its length, at most the limit.
            buf: Vec::with_capacity(MAX_LINE_BYTES),
            too_long: false,
        }
    }

    /// The grasp file's path; `mesh` hands and `v_template`s are relative to its folder.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The next line into `self.buf` without its line end; `Ok(false)` at the end of the
    /// file. A line over [`MAX_LINE_BYTES`] is read past to its end, and `self.buf` left
    /// empty with `self.too_long` set.
    fn read_line(&mut self) -> std::io::Result<bool> {
        self.buf.clear();
        self.too_long = false;
        let n = (&mut self.input)
            .take(MAX_LINE_BYTES as u64)
            .read_until(b'\n', &mut self.buf)?;
        if n == MAX_LINE_BYTES && !self.buf.ends_with(b"\n") {
            self.buf.clear();
            self.too_long = true;
            loop {
                let block = self.input.fill_buf()?;
                if block.is_empty() {
                    break;
                }
                match block.iter().position(|&b| b == b'\n') {
                    Some(i) => {
                        self.input.consume(i + 1);
                        break;
                    }
                    None => {
                        let len = block.len();
                        self.input.consume(len);
                    }
                }
            }
            return Ok(true);
        }
        if self.buf.ends_with(b"\n") {
            self.buf.pop();
            if self.buf.ends_with(b"\r") {
                self.buf.pop();
            }
        }
        Ok(n > 0)
    }
}

impl Iterator for GraspReader {
    type Item = Result<GraspLine>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let read = self.read_line();
            self.line += 1;
            let failed = |why: String| {
                Some(Ok(GraspLine {
                    line: self.line,
                    record: Err(why),
                }))
            };
            let text = match read {
                Ok(false) => return None,
                Ok(true) if self.too_long => {
                    return failed(format!(
                    "the line is longer than {} MiB, the limit of a grasp record: is this a grasp \
                         file (JSON Lines, one record a line)? Split it into one record a line",
                    MAX_LINE_BYTES >> 20
                ))
                }
                Ok(true) => match std::str::from_utf8(&self.buf) {
                    Ok(t) => t,
                    Err(e) => {
                        return failed(format!(
                            "not UTF-8 text ({e}): save the grasp file as UTF-8"
                        ))
                    }
                },
                Err(e) => return Some(Err(Error::line(&self.path, self.line, e))),
            };
            if text.trim().is_empty() {
                continue;
            }
            return Some(Ok(GraspLine {
                line: self.line,
                record: parse_line(text),
            }));
        }
    }
}

/// What to do with a line that is not a JSON object at all: most often a table (CSV,
/// TSV) given where a grasp file goes.
fn not_json_hint(text: &str) -> &'static str {
    let t = text.trim_start();
    if t.starts_with('{') {
        ""
    } else if t.contains(',') || t.contains('\t') {
        "; the line looks like CSV, not JSON: a grasp file holds one graspbench.grasp/v1 JSON \
         record a line; convert the table, or read it with `graspbench import`"
    } else {
        "; a grasp file holds one graspbench.grasp/v1 JSON record a line"
    }
}

/// Parses and checks one record.
pub fn parse_line(text: &str) -> std::result::Result<GraspRecord, String> {
    let rec: GraspRecord = serde_json::from_str(text).map_err(|e| {
        if ["NaN", "Infinity"].iter().any(|w| text.contains(w)) {
            format!(
                "not valid JSON ({e}); NaN and Infinity are not JSON numbers: write finite values"
            )
        } else {
            format!("not a valid grasp record: {e}{}", not_json_hint(text))
        }
    })?;
    if let Some(s) = &rec.schema {
        check_schema(s, "grasp")?;
    }
    if rec.id.is_empty() {
        return Err("the grasp has an empty id".into());
    }
    let h = &rec.hand;
    for (name, v) in [
        ("global_orient", &h.global_orient),
        ("hand_pose", &h.hand_pose),
        ("betas", &h.betas),
        ("transl", &h.transl),
    ] {
        if v.as_ref().is_some_and(|v| v.iter().any(|c| !c.is_finite())) {
            return Err(format!(
                "grasp `{}`: hand.{name} has a NaN or infinite value",
                rec.id
            ));
        }
    }
    rec.pose().map_err(|e| format!("grasp `{}`: {e}", rec.id))?;
    Ok(rec)
}
