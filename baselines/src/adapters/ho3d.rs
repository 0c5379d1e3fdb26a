//! `--from ho3d`: HO-3D (v2 or v3) annotations, `<root>/<split>/<SEQ>/meta/<FRAME>.pkl`,
//! one record per frame file. Each file is a pickle (Python 2 for v2, Python 3 for v3;
//! HO3D's `utils/vis_utils.py::load_pickle_data` reads either) of a dict with numpy
//! arrays: `handPose` (48: global orientation, then 15 joints' axis-angle), `handTrans`
//! (3), `handBeta` (10), `objRot` ((3, 1) Rodrigues vector), `objTrans` (3), `objName`
//! (the YCB model, e.g. `006_mustard_bottle`), `camMat` (3x3 intrinsics), ...
//!
//! Frames. Hand and object are both given in the same camera frame (HO3D's OpenGL
//! convention: y up, the scene along -z; `project_3D_points` flips with
//! `coordChangeMat = diag(1, -1, -1)` only to project): `vis_HO3D.py` poses the YCB mesh
//! `models/<objName>/textured_simple.obj` as `v @ Rodrigues(objRot).T + objTrans` and
//! the hand with MANO's `fullpose = handPose`, `trans = handTrans`, `betas = handBeta`,
//! so the object pose into the hand's frame is that rigid transform unchanged, and the
//! hand is the MANO parameters as given. HO3D's MANO layer is loaded with
//! `flat_hand_mean=True` (`vis_HO3D.py::forwardKinematics`), so records say
//! `flat_hand_mean: true`. Gravity in this frame is -y (score with `--gravity-axis -y`).
//!
//! Frames without hand parameters (the evaluation split has only `handJoints3D` and
//! `handBoundingBox`) or without an object pose (`objRot` None) are skipped with why.

use std::path::{Path, PathBuf};

use harness::grasp::{GraspRecord, HandSpec, PoseSpec, GRASP_SCHEMA};
use harness::io::pickle::{self, PyValue};
use harness::{Error, Result};
use serde_json::json;

use super::{Adapter, ImportOptions, Imported};

#[derive(Clone, Copy, Debug, Default)]
pub struct Ho3d;

impl Adapter for Ho3d {
    fn name(&self) -> &'static str {
        "ho3d"
    }

    fn summary(&self) -> &'static str {
        "HO-3D v2/v3 annotations: <root>/<split>/<SEQ>/meta/<FRAME>.pkl (MANO hand, YCB object)"
    }

    fn import(&self, path: &Path, opts: &ImportOptions) -> Result<Imported> {
        let method = opts.method.clone().unwrap_or_else(|| self.name().into());
        let files = meta_files(path)?;
        let mut out = Imported::default();
        for file in files {
            match pickle::read(&file)
                .map_err(|e| e.to_string())
                .and_then(|top| frame(&top, &file, &method))
            {
                Ok(rec) => out.records.push(rec),
                Err(why) => out.skipped.push((file, why)),
            }
        }
        Ok(out)
    }
}

/// One frame's record, or why not (naming the key).
fn frame(top: &PyValue, file: &Path, method: &str) -> std::result::Result<GraspRecord, String> {
    if !matches!(top, PyValue::Dict(_)) {
        return Err(format!("the pickle is {}, not a dict", top.kind()));
    }
    let present = |k: &str| top.get(k).is_some_and(|v| *v != PyValue::None);
    if !present("handPose") {
        let what = if present("handJoints3D") {
            " (an evaluation-split frame: only handJoints3D/handBoundingBox)"
        } else {
            ""
        };
        return Err(format!(
            "no hand annotation: key `handPose` is absent or None{what}"
        ));
    }
    if !present("objRot") {
        return Err("no object annotation: key `objRot` is absent or None".into());
    }
    let pose = numbers(top, "handPose", 48)?;
    let transl = numbers(top, "handTrans", 3)?;
    let betas = numbers(top, "handBeta", 10)?;
    let rot = numbers(top, "objRot", 3)?;
    let trans = numbers(top, "objTrans", 3)?;
    let name = text(top, "objName")?;
    let mut meta = json!({"source": "ho3d", "file": file.display().to_string(),
        "frame": "HO3D camera, OpenGL convention (y up, -z forward)"});
    if let Some(cam) = top.get("camMat").and_then(|v| v.numbers().ok()) {
        meta["camMat"] = json!(cam);
    }
    Ok(GraspRecord {
        schema: Some(GRASP_SCHEMA.into()),
        id: frame_id("ho3d", file),
        object: format!("ycb/{name}"),
        method: method.into(),
        seed: None,
        hand: HandSpec {
            model: "mano".into(),
            side: Some("right".into()),
            global_orient: Some(pose[..3].to_vec()),
            hand_pose: Some(pose[3..].to_vec()),
            betas: Some(betas),
            transl: Some(transl),
            flat_hand_mean: Some(true),
            path: None,
            v_template: None,
        },
        object_pose: Some(PoseSpec {
            axis_angle: Some([rot[0], rot[1], rot[2]]),
            translation: Some([trans[0], trans[1], trans[2]]),
            ..Default::default()
        }),
        score: None,
        meta: Some(meta),
    })
}

/// `<prefix>/<split>/<SEQ>/<FRAME>` from `.../<split>/<SEQ>/meta/<FRAME>.pkl` (the split
/// only when it is one of HO3D's/ObMan's split names).
pub(super) fn frame_id(prefix: &str, file: &Path) -> String {
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut parts = vec![stem];
    let meta_dir = file.parent();
    if let Some(seq) = meta_dir.and_then(Path::parent) {
        if let Some(name) = seq.file_name() {
            let name = name.to_string_lossy().into_owned();
            let is_split = matches!(name.as_str(), "train" | "evaluation" | "test" | "val");
            parts.push(name);
            if !is_split {
                if let Some(split) = seq.parent().and_then(Path::file_name) {
                    let split = split.to_string_lossy().into_owned();
                    if matches!(split.as_str(), "train" | "evaluation" | "test" | "val") {
                        parts.push(split);
                    }
                }
            }
        }
    }
    parts.push(prefix.into());
    parts.reverse();
    parts.join("/")
}

/// The `.pkl` files in `meta/` folders under `path` (or `path` itself if a file), sorted.
pub(super) fn meta_files(path: &Path) -> Result<Vec<PathBuf>> {
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    if !path.is_dir() {
        return Err(Error::file(path, "not found"));
    }
    let mut out = vec![];
    walk(path, 0, &mut out).map_err(|e| Error::file(path, format!("cannot list: {e}")))?;
    out.sort();
    if out.is_empty() {
        return Err(Error::file(
            path,
            "no meta/*.pkl files in it (expected <root>/<split>/<SEQ>/meta/<FRAME>.pkl or <root>/meta/<FRAME>.pkl)",
        ));
    }
    Ok(out)
}

fn walk(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    let in_meta = dir.file_name().is_some_and(|n| n == "meta");
    for entry in std::fs::read_dir(dir)? {
        let p = entry?.path();
        if p.is_dir() {
            if depth < 6 {
                walk(&p, depth + 1, out)?;
            }
        } else if in_meta && p.extension().is_some_and(|e| e == "pkl") {
            out.push(p);
        }
    }
    Ok(())
}

/// The numbers under `key`, exactly `n` of them and finite.
pub(super) fn numbers(top: &PyValue, key: &str, n: usize) -> std::result::Result<Vec<f64>, String> {
    let v = top
        .get(key)
        .ok_or_else(|| format!("key `{key}` is missing"))?;
    let xs = v.numbers().map_err(|e| format!("key `{key}`: {e}"))?;
    if xs.len() != n {
        return Err(format!("key `{key}` has {} values, expected {n}", xs.len()));
    }
    if xs.iter().any(|x| !x.is_finite()) {
        return Err(format!("key `{key}` has a NaN or infinite value"));
    }
    Ok(xs)
}

/// The string under `key`.
pub(super) fn text(top: &PyValue, key: &str) -> std::result::Result<String, String> {
    let v = top
        .get(key)
        .ok_or_else(|| format!("key `{key}` is missing"))?;
    v.text().map_err(|e| format!("key `{key}` {e}"))
}
