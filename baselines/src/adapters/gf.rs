//! Grasping Field (Karunratanakul et al., 3DV 2020): the folder `reconstruct.py` writes
//! (github.com/korrawe/grasping_field, commit `c569fc3`), default `./output`.
//!
//! # The layout (`reconstruct.py` L51-57, L112-133, L152-172)
//!
//! * `mano/<X>_hand_mano.ply`: the MANO hand fitted to the labelled SDF hand
//!   (`pcl2mano/pcl2mano.py` `fit_mano`, L275-295): fitted in millimetres, divided by
//!   1000 back to **metres**, sealed at the wrist (778 + 1 vertices), written by
//!   trimesh's `export` (binary little-endian PLY). This is the hand the records name.
//! * `meshes/<X>_hand.ply`: the raw marching-cubes hand (`utils/mesh.py`
//!   `convert_sdf_samples_to_ply`, then `write_color_labeled_ply` as ASCII with colours
//!   when `--label`); used only when `mano/<X>_hand_mano.ply` is not there.
//! * `meshes/<X>_hand_label.npz`: points and part labels (not read).
//! * `meshes/<X>_obj.ply`: the reconstructed object, written only by the image tasks
//!   (`rgb_recon_obman`, `rgb_recon_fhb`: `obj_branch = True`, L159); grasp sampling sets
//!   `obj_branch_tmp = False` (L120) and writes no object.
//!
//! `<X>` is `<stem>_<i>` for grasp sampling (`stem` the input mesh's file name without
//! folder or extension, `i` the sample, 0..4; L112) and `<stem>` for the image tasks
//! (L152).
//!
//! # The frame
//!
//! GF does not move the object: the input mesh is loaded with `process=False` and
//! sampled as is, times `global_scale = 5` (`utils/data.py` L39-43); the decoder's grid
//! lives at half that scale (training: `normalize_obj_center(..., scale=2.0)`,
//! `utils/data.py` L350-362) and the meshes are divided by `recon_scale = 0.5 *
//! global_scale = 2.5` (`reconstruct.py` L409-410, `utils/mesh.py` L77-79), so the hand
//! comes out in the input object's frame and units (the README: "load the object and
//! hand together"; objects must be reachable with the wrist at the origin). The records
//! therefore carry no `object_pose` (identity) and the object's own mesh at scale 1.
//!
//! # Objects
//!
//! * Image tasks: `meshes/<X>_obj.ply` is GF's object, listed as `gf/<X>`.
//! * Grasp sampling: the object is the input mesh, which the output folder does not
//!   hold. Records name it by its stem (`power_drill`). When the output folder sits in
//!   GF's default layout (`reconstruct.py` defaults `-i ./input -s input.json -o
//!   ./output`: `<out>/../input.json` lists `filenames` under `<out>/../input/`), those
//!   meshes are listed as objects with that id; otherwise the user's manifest must give
//!   ids equal to the stems (or [`GraspingField::with_inputs`] names the folder and split).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use harness::grasp::{GraspRecord, HandSpec, GRASP_SCHEMA};
use harness::{Error, Result};
use serde_json::json;

use super::{relative, Adapter, ImportOptions, Imported, ImportedObject};

/// A hand mesh larger than this (bounding-box diagonal, in file units) is not in metres.
const MAX_HAND_DIAGONAL_M: f64 = 1.0;

/// The `gf` adapter.
#[derive(Clone, Debug, Default)]
pub struct GraspingField {
    /// GF's `--input` folder and `--split` file, when not the default layout.
    inputs: Option<(PathBuf, PathBuf)>,
}

impl GraspingField {
    /// The input folder (`-i`) and split file (`-s`) GF ran with.
    pub fn with_inputs(input_dir: &Path, split: &Path) -> GraspingField {
        GraspingField {
            inputs: Some((input_dir.to_path_buf(), split.to_path_buf())),
        }
    }
}

impl Adapter for GraspingField {
    fn name(&self) -> &'static str {
        "gf"
    }

    fn summary(&self) -> &'static str {
        "Grasping Field reconstruct.py output folder: mano/<name>_<i>_hand_mano.ply (metres, object frame)"
    }

    fn import(&self, path: &Path, opts: &ImportOptions) -> Result<Imported> {
        let method = opts.method.clone().unwrap_or_else(|| self.name().into());
        let (root, hands) = hand_files(path)?;
        if hands.is_empty() {
            return Err(Error::file(
                path,
                "no Grasping Field hands: expected mano/<name>_hand_mano.ply (or meshes/<name>_hand.ply) as reconstruct.py writes them",
            ));
        }
        let inputs = match &self.inputs {
            Some((dir, split)) => Some(read_split(dir, split)?),
            None => root.as_deref().and_then(default_inputs),
        };
        let mut out = Imported::default();
        let mut listed: BTreeMap<String, ImportedObject> = BTreeMap::new();
        for (x, file) in hands {
            let (object, sample, own) = match root
                .as_ref()
                .map(|r| r.join("meshes").join(format!("{x}_obj.ply")))
                .filter(|p| p.is_file())
            {
                Some(obj) => (format!("gf/{x}"), None, Some(obj)),
                None => {
                    let (stem, i) = split_sample(&x);
                    (stem.to_string(), i, None)
                }
            };
            if let Err(why) = check_hand(&file) {
                out.skipped.push((file, why));
                continue;
            }
            let mesh = own.or_else(|| inputs.as_ref().and_then(|m| m.get(&object).cloned()));
            if let Some(mesh) = mesh {
                listed.entry(object.clone()).or_insert(ImportedObject {
                    id: object.clone(),
                    mesh,
                    scale: 1.0,
                    category: None,
                });
            }
            out.records.push(GraspRecord {
                schema: Some(GRASP_SCHEMA.into()),
                id: format!("{object}/{method}/{x}"),
                object,
                method: method.clone(),
                seed: None,
                hand: HandSpec {
                    model: "mesh".into(),
                    path: Some(relative(&file, &opts.out_dir)),
                    ..HandSpec::default()
                },
                object_pose: None,
                score: None,
                meta: Some(json!({
                    "source": file.display().to_string(),
                    "sample": sample,
                })),
            });
        }
        out.objects = listed.into_values().collect();
        Ok(out)
    }
}

/// The output folder (when known) and its hands by `<X>`, sorted.
type HandFiles = (Option<PathBuf>, Vec<(String, PathBuf)>);

/// The output folder (when `path` is one) and the hands in it by `<X>`, sorted.
fn hand_files(path: &Path) -> Result<HandFiles> {
    if path.is_file() {
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default();
        let x = name
            .strip_suffix("_hand_mano.ply")
            .or_else(|| name.strip_suffix("_hand.ply"))
            .ok_or_else(|| {
                Error::file(
                    path,
                    "not a Grasping Field hand (<name>_hand_mano.ply or <name>_hand.ply)",
                )
            })?;
        let root = path.parent().and_then(Path::parent).map(Path::to_path_buf);
        return Ok((root, vec![(x.to_string(), path.to_path_buf())]));
    }
    if !path.is_dir() {
        return Err(Error::file(path, "not found"));
    }
    let list = |dir: &Path, suffix: &str| -> Result<BTreeMap<String, PathBuf>> {
        if !dir.is_dir() {
            return Ok(BTreeMap::new());
        }
        Ok(std::fs::read_dir(dir)
            .map_err(|e| Error::file(dir, format!("cannot read the folder: {e}")))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter_map(|p| {
                let name = p.file_name()?.to_str()?;
                let x = name.strip_suffix(suffix)?.to_string();
                Some((x, p))
            })
            .collect())
    };
    let mut hands = list(&path.join("meshes"), "_hand.ply")?;
    // The fitted MANO hand wins over the raw SDF hand of the same grasp.
    hands.extend(list(&path.join("mano"), "_hand_mano.ply")?);
    Ok((Some(path.to_path_buf()), hands.into_iter().collect()))
}

/// `<stem>_<i>` to (`stem`, `i`); a name without a numeric tail is all stem.
fn split_sample(x: &str) -> (&str, Option<u32>) {
    match x.rsplit_once('_') {
        Some((stem, i))
            if !stem.is_empty() && !i.is_empty() && i.bytes().all(|b| b.is_ascii_digit()) =>
        {
            (stem, i.parse().ok())
        }
        _ => (x, None),
    }
}

/// The hand must be a readable mesh in metres.
fn check_hand(file: &Path) -> std::result::Result<(), String> {
    let mesh = harness::io::load_mesh(file, 1.0).map_err(|e| e.to_string())?;
    let b = mesh.aabb();
    let d = (0..3)
        .map(|k| (b.max[k] - b.min[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    if d > MAX_HAND_DIAGONAL_M {
        return Err(format!(
            "the hand is {d:.1} units across: Grasping Field writes metres (about 0.2), so this is not its output (millimetres?)"
        ));
    }
    Ok(())
}

/// GF's default layout: `<out>/../input.json` and `<out>/../input/`.
fn default_inputs(out: &Path) -> Option<BTreeMap<String, PathBuf>> {
    let parent = std::fs::canonicalize(out).ok()?.parent()?.to_path_buf();
    let (dir, split) = (parent.join("input"), parent.join("input.json"));
    (dir.is_dir() && split.is_file())
        .then(|| read_split(&dir, &split).ok())
        .flatten()
}

/// Input stems to their meshes, from GF's split file (`{"filenames": [...]}`).
fn read_split(dir: &Path, split: &Path) -> Result<BTreeMap<String, PathBuf>> {
    let text = std::fs::read_to_string(split)
        .map_err(|e| Error::file(split, format!("cannot read: {e}")))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Error::file(split, format!("not valid JSON: {e}")))?;
    let names = v
        .get("filenames")
        .and_then(|f| f.as_array())
        .ok_or_else(|| Error::file(split, "no `filenames` list (GF's split file)"))?;
    let mut out = BTreeMap::new();
    for n in names {
        let n = n
            .as_str()
            .ok_or_else(|| Error::file(split, "`filenames` holds a non-string"))?;
        let p = dir.join(n);
        if let Some(stem) = p.file_stem().and_then(|s| s.to_str()) {
            out.insert(stem.to_string(), p);
        }
    }
    Ok(out)
}
