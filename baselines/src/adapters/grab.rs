//! `--from grab`: GRAB (Taheri et al., ECCV 2020; github.com/otaheri/GRAB, `284cba7`),
//! `<GRAB>/grab/<subject>/<object>_<intent>_<n>.npz`, one sequence per file at 120 fps.
//! Each hand's grasps become records: one per run of grasping frames.
//!
//! # The file (`tools/utils.py::parse_npz` L24-27)
//!
//! `np.savez` of a dict: every member is a 0-d array read back with `.item()`, the
//! nested ones (`rhand`, `object`, `contact`, ...) object arrays holding pickled dicts
//! ([`harness::io::npz`]). What is read (T frames):
//!
//! ```text
//! sbj_id, gender, obj_name, motion_intent, framerate, n_frames, n_comps
//! rhand:   {params: {global_orient (T,3), hand_pose (T,n_comps), transl (T,3), fullpose (T,45)},
//!           vtemp: 'tools/subject_meshes/<gender>/<sbj>_rhand.ply'}
//! object:  {params: {global_orient (T,3), transl (T,3)}, object_mesh: 'tools/object_meshes/contact_meshes/<obj>.ply'}
//! contact: {object: (T, object vertices): 0, or the body part touching that vertex}
//! ```
//!
//! Paths inside are relative to the GRAB root, the folder above `grab/` (every official
//! reader joins them to `grab_path/..`: `grab/grab_preprocessing.py` L162, L178, L278).
//!
//! # The hand (`grab/save_grab_vertices.py` L116-131)
//!
//! GRAB builds `smplx.create(model_type='mano', is_rhand=True, v_template=rh_vtemp,
//! num_pca_comps=n_comps, flat_hand_mean=True)` and calls it with the `params`, no betas:
//! the subject's hand is its own template `vtemp` (778 vertices in MANO's order), joints
//! regressed from it, and the articulation has no mean. Records carry `v_template` (the
//! template file, relative to the output folder), zero betas and `flat_hand_mean: true`.
//! The articulation is `fullpose`, the 45 axis-angle values (`hand_pose @
//! hands_components[:24]`, which smplx never reads: GrabNet trains on it with
//! `flat_hand_mean=True`, `grabnet/train/trainer.py` L79-89), so no MANO file is
//! needed to import.
//!
//! # The object (`tools/objectmodel.py` L95-97)
//!
//! `vertices = v_template @ rodrigues(global_orient) + transl`: rows times `R`, so the
//! rotation acting on the object is `R^T`, i.e. axis-angle `-global_orient`; translation
//! `transl`. Hand and object share GRAB's world, the Vicon frame, metres, z up: score
//! with `--gravity-axis -z`. Objects are named `grab/<obj_name>` with their contact mesh.
//!
//! # Which frames
//!
//! A frame is a right-hand grasp when, in `contact.object`, the right hand touches the
//! object (labels 22 `R_Hand`, 41-55 its fingers: `tools/utils.py` L166-220), the left
//! hand does not (21, 26-40), and the object is lifted at least 5 mm above its first
//! frame (the rules GrabNet's paper gives for its grasps, as GOAL's
//! `process_gnet_data.py` L340-360 applies them); a left-hand grasp the same with the
//! hands swapped (a left MANO hand on its own template: MANO_LEFT's shape blend shapes,
//! whose sign smplx issue 48 is about, play no part with zero betas). Consecutive such
//! frames are one held grasp: each run gives one record, at its middle frame.

use std::path::{Path, PathBuf};

use harness::grasp::{GraspRecord, HandSpec, PoseSpec, GRASP_SCHEMA};
use harness::io::npz;
use harness::io::pickle::PyValue;
use harness::{Error, Result};
use serde_json::json;

use super::{relative, Adapter, ImportOptions, Imported, ImportedObject};

/// Right hand (`R_Hand`) and its fingers' labels in `contact.object`.
const RIGHT: [std::ops::RangeInclusive<i64>; 2] = [22..=22, 41..=55];
/// Left hand (`L_Hand`) and its fingers.
const LEFT: [std::ops::RangeInclusive<i64>; 2] = [21..=21, 26..=40];
/// The lift a grasp needs above the object's first-frame height, metres.
const LIFT: f64 = 0.005;

#[derive(Clone, Copy, Debug, Default)]
pub struct Grab;

impl Adapter for Grab {
    fn name(&self) -> &'static str {
        "grab"
    }

    fn summary(&self) -> &'static str {
        "GRAB: <GRAB>/grab/<subject>/<seq>.npz (one-hand grasps, subject templates, contact meshes)"
    }

    fn import(&self, path: &Path, opts: &ImportOptions) -> Result<Imported> {
        let method = opts.method.clone().unwrap_or_else(|| self.name().into());
        let mut out = Imported::default();
        for file in sequences(path)? {
            let read = npz::read(&file)
                .map_err(|e| e.to_string())
                .and_then(|members| sequence(&members, &file, &method, opts))
                .and_then(|(records, object)| {
                    if records.is_empty() {
                        return Err(format!(
                            "no one-hand grasp frames (one hand touching `{}`, the other not, lifted >= 5 mm)",
                            object.id
                        ));
                    }
                    Ok((records, object))
                });
            out.take(file, read);
        }
        Ok(out)
    }
}

/// The `.npz` files at `path` (a file, a subject folder, `grab/` or the GRAB root), sorted.
fn sequences(path: &Path) -> Result<Vec<PathBuf>> {
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut out = vec![];
    for dir in [path.to_path_buf(), path.join("grab")] {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                if let Ok(files) = std::fs::read_dir(&p) {
                    out.extend(files.flatten().map(|f| f.path()).filter(|f| is_npz(f)));
                }
            } else if is_npz(&p) {
                out.push(p);
            }
        }
    }
    out.sort();
    out.dedup();
    if out.is_empty() {
        return Err(Error::file(
            path,
            "no GRAB sequences in it (expected <GRAB>/grab/<subject>/<seq>.npz)",
        ));
    }
    Ok(out)
}

fn is_npz(p: &Path) -> bool {
    p.is_file() && p.extension().is_some_and(|e| e == "npz")
}

/// One sequence's records and its object, or why not (naming the key).
fn sequence(
    members: &[(String, PyValue)],
    file: &Path,
    method: &str,
    opts: &ImportOptions,
) -> std::result::Result<(Vec<GraspRecord>, ImportedObject), String> {
    let get = |key: &str| {
        members
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v)
            .ok_or_else(|| format!("member `{key}` is missing"))
    };
    let text = |key: &str| get(key)?.text().map_err(|e| format!("member `{key}` {e}"));
    // Mesh paths are relative to the folder above `grab/`: <root>/grab/<subject>/<seq>.npz.
    let root = file
        .parent()
        .and_then(Path::parent)
        .and_then(Path::parent)
        .ok_or("the file is not in <GRAB>/grab/<subject>/")?;
    let resolve = |owner: &PyValue, what: &str| -> std::result::Result<PathBuf, String> {
        let rel = owner.text().map_err(|e| format!("{what} {e}"))?;
        let p = root.join(&rel);
        if p.is_file() {
            Ok(p)
        } else {
            Err(format!(
                "{what} `{rel}` is not a file under the GRAB root {}",
                root.display()
            ))
        }
    };
    let object = get("object")?;
    let oparams = at(object, "object", "params")?;
    let o_orient = table(oparams, "object.params.global_orient", 3)?;
    let o_transl = table(oparams, "object.params.transl", 3)?;
    let n = o_orient.len();
    let labels = match at(get("contact")?, "contact", "object")? {
        PyValue::Array(a) if a.shape.len() == 2 && a.shape[0] as usize == n => a,
        other => {
            return Err(format!(
                "contact.object is {}, not ({n} frames, vertices)",
                other.kind()
            ))
        }
    };
    if o_transl.len() != n {
        return Err(format!(
            "object.params.transl has {} frames, global_orient {n}",
            o_transl.len()
        ));
    }
    let mesh = resolve(at(object, "object", "object_mesh")?, "object.object_mesh")?;
    let obj_name = text("obj_name")?;
    let sbj = text("sbj_id")?;
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let object_id = format!("grab/{obj_name}");
    let width = labels.shape[1] as usize;
    let touches = |t: usize, hand: &[std::ops::RangeInclusive<i64>; 2]| {
        labels.values[t * width..(t + 1) * width]
            .iter()
            .any(|&l| hand.iter().any(|r| r.contains(&(l as i64))))
    };

    let mut records = vec![];
    for (key, side, own, other) in [
        ("rhand", "right", &RIGHT, &LEFT),
        ("lhand", "left", &LEFT, &RIGHT),
    ] {
        let grasping: Vec<bool> = (0..n)
            .map(|t| {
                touches(t, own) && !touches(t, other) && o_transl[t][2] - o_transl[0][2] >= LIFT
            })
            .collect();
        let runs = runs(&grasping);
        if runs.is_empty() {
            continue;
        }
        let hand = get(key)?;
        let params = at(hand, key, "params")?;
        let [global_orient, fullpose, transl] =
            [("global_orient", 3), ("fullpose", 45), ("transl", 3)]
                .map(|(name, width)| table(params, &format!("{key}.params.{name}"), width));
        let (global_orient, fullpose, transl) = (global_orient?, fullpose?, transl?);
        if [global_orient.len(), fullpose.len(), transl.len()] != [n; 3] {
            return Err(format!(
                "{key}.params global_orient/fullpose/transl have {}/{}/{} frames, the object {n}",
                global_orient.len(),
                fullpose.len(),
                transl.len()
            ));
        }
        let vtemp = resolve(at(hand, key, "vtemp")?, &format!("{key}.vtemp"))?;
        let template = relative(&vtemp, &opts.out_dir);
        for (start, end) in runs {
            let t = (start + end) / 2;
            let mut meta = json!({"source": "grab", "file": file.display().to_string(),
                "frame_index": t, "run": [start, end], "sbj_id": sbj, "obj_name": obj_name,
                "frame": "GRAB world (Vicon, metres, z up)"});
            for key in ["gender", "motion_intent", "framerate", "n_comps"] {
                if let Ok(v) = get(key) {
                    meta[key] = match v.text() {
                        Ok(s) => json!(s),
                        Err(_) => json!(v.number().ok()),
                    };
                }
            }
            records.push(GraspRecord {
                schema: Some(GRASP_SCHEMA.into()),
                id: format!("grab/{sbj}/{stem}/{side}/{t:05}"),
                object: object_id.clone(),
                method: method.into(),
                seed: None,
                hand: HandSpec {
                    model: "mano".into(),
                    side: Some(side.into()),
                    global_orient: Some(global_orient[t].clone()),
                    hand_pose: Some(fullpose[t].clone()),
                    betas: Some(vec![0.0; 10]),
                    transl: Some(transl[t].clone()),
                    flat_hand_mean: Some(true),
                    path: None,
                    v_template: Some(template.clone()),
                },
                object_pose: Some(PoseSpec {
                    axis_angle: Some([-o_orient[t][0], -o_orient[t][1], -o_orient[t][2]]),
                    translation: Some([o_transl[t][0], o_transl[t][1], o_transl[t][2]]),
                    ..Default::default()
                }),
                score: None,
                meta: Some(meta),
            });
        }
    }
    let object = ImportedObject {
        id: object_id,
        mesh,
        scale: 1.0,
        category: Some(obj_name),
    };
    Ok((records, object))
}

/// `[start, end]` (inclusive) of each run of `true`s.
fn runs(flags: &[bool]) -> Vec<(usize, usize)> {
    let mut out = vec![];
    let mut start = None;
    for (t, &f) in flags.iter().chain([&false]).enumerate() {
        match (f, start) {
            (true, None) => start = Some(t),
            (false, Some(s)) => {
                out.push((s, t - 1));
                start = None;
            }
            _ => {}
        }
    }
    out
}

/// `owner[key]` of a dict member named `what`.
fn at<'v>(owner: &'v PyValue, what: &str, key: &str) -> std::result::Result<&'v PyValue, String> {
    if !matches!(owner, PyValue::Dict(_)) {
        return Err(format!("{what} is {}, not a dict", owner.kind()));
    }
    owner
        .get(key)
        .ok_or_else(|| format!("{what}.{key} is missing"))
}

/// A (T, `width`) array under `path`'s last key, as rows; finite.
fn table(owner: &PyValue, path: &str, width: usize) -> std::result::Result<Vec<Vec<f64>>, String> {
    let key = path.rsplit('.').next().unwrap_or(path);
    let what = &path[..path.len() - key.len()].trim_end_matches('.');
    match at(owner, what, key)? {
        PyValue::Array(a) if a.shape.len() == 2 && a.shape[1] as usize == width => {
            if a.values.iter().any(|x| !x.is_finite()) {
                return Err(format!("{path} has a NaN or infinite value"));
            }
            Ok(a.values.chunks_exact(width).map(<[f64]>::to_vec).collect())
        }
        other => Err(format!("{path} is {}, expected (T, {width})", other.kind())),
    }
}
