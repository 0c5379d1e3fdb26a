//! `--from obman`: ObMan, `<root>/<split>/meta/<FRAME>.pkl` (split `train`, `val`,
//! `test`), one record per frame file. Each file is a pickle of the dict
//! obman_render's `blender_grasps.py` writes: `hand_pose` (48: the GraspIt grasp's MANO
//! full pose, global orientation first), `hand_trans` (3; `mano_trans` when the grasp
//! had one), `pca_pose`, `hand_global_rot`, `affine_transform` (4x4, float32),
//! `obj_scale`, `obj_path`, `class_id`, `sample_id`, `side`, `verts_3d`, `coords_3d`, ...
//!
//! Frames. The grasp was made by GraspIt with the right MANO hand, betas 0, in the
//! object's frame (ObMan's MANO layer is MANO's plain `load_model`, no `hands_mean`:
//! `flat_hand_mean: true`). `blender_grasps.py` scales the ShapeNet mesh by
//! `obj_scale`, moves hand and object by the same rigid `rigid_transform`, and stores
//! `affine_transform = rigid_transform @ diag(s, s, s, 1)`; ObMan's loader
//! (`obman/obman.py::get_obj_verts_faces`) then puts a mesh vertex `v` at
//! `cam_extr[:3, :3] @ (affine_transform @ [v, 1])[:3]`, `cam_extr = diag(1, -1, -1)`
//! (an OpenCV camera: y down, z forward), where `get_verts3d` puts the hand. The
//! records use that camera frame:
//!
//! - `object_pose`: rotation `M = C A3 / s`, translation `C t_A`, and the manifest's
//!   `scale = s` (object ids carry the scale: `shapenet/<class_id>/<sample_id>@<s>`);
//! - the hand: MANO's global rotation acts about the root joint `J0` (betas 0: MANO's
//!   mean-shape rest root, `J0_RIGHT`), so moving the MANO hand by `(M, u)` is
//!   `global_orient = log(M R(g))`, `transl = M (J0 + t) + u - J0`; articulation
//!   unchanged.
//!
//! Meshes: `<ShapeNet root>/<class_id>/<sample_id>/models/model_normalized.obj`, the
//! root from [`ObMan::shapenet_root`] (`GRASPBENCH_SHAPENET_DIR` for `--from obman`);
//! without one the manifest keeps the file's `obj_path` (`.pkl` read as `.obj`).

use std::path::{Path, PathBuf};

use harness::grasp::{GraspRecord, HandSpec, PoseSpec, RotationSpec, GRASP_SCHEMA};
use harness::io::pickle::{self, PyValue};
use harness::Pose;
use harness::Result;
use serde_json::json;

use super::ho3d::{frame_id, meta_files, numbers, text};
use super::mano::move_hand;
use super::{Adapter, ImportOptions, Imported, ImportedObject};

/// MANO right hand, betas 0: rest position of the root joint, metres
/// (shared/reference/mano_rest_joints.json, joint 0).
pub const J0_RIGHT: [f64; 3] = [0.09566994, 0.00638343, 0.0061863];

/// ObMan's `cam_extr[:3, :3]`.
const CAM: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];

#[derive(Clone, Debug, Default)]
pub struct ObMan {
    /// The user's `ShapeNetCore.v2` folder.
    pub shapenet_root: Option<PathBuf>,
}

impl ObMan {
    /// With the ShapeNet root from `GRASPBENCH_SHAPENET_DIR`, if set.
    pub fn from_env() -> ObMan {
        ObMan {
            shapenet_root: std::env::var_os("GRASPBENCH_SHAPENET_DIR").map(PathBuf::from),
        }
    }
}

impl Adapter for ObMan {
    fn name(&self) -> &'static str {
        "obman"
    }

    fn summary(&self) -> &'static str {
        "ObMan: <root>/<split>/meta/<FRAME>.pkl (MANO hand, ShapeNet object; GRASPBENCH_SHAPENET_DIR)"
    }

    fn import(&self, path: &Path, opts: &ImportOptions) -> Result<Imported> {
        let method = opts.method.clone().unwrap_or_else(|| self.name().into());
        let mut out = Imported::default();
        for file in meta_files(path)? {
            let read = pickle::read(&file)
                .map_err(|e| e.to_string())
                .and_then(|top| self.frame(&top, &file, &method))
                .map(|(rec, obj)| (vec![rec], obj));
            out.take(file, read);
        }
        Ok(out)
    }
}

impl ObMan {
    fn frame(
        &self,
        top: &PyValue,
        file: &Path,
        method: &str,
    ) -> std::result::Result<(GraspRecord, ImportedObject), String> {
        if !matches!(top, PyValue::Dict(_)) {
            return Err(format!("the pickle is {}, not a dict", top.kind()));
        }
        if let Some(side) = top.get("side") {
            let side = side.text().map_err(|e| format!("key `side` {e}"))?;
            if side != "right" {
                return Err(format!(
                    "key `side` is `{side}`: ObMan's GraspIt grasps are right hands"
                ));
            }
        }
        if top.get("hand_pose").is_none() && top.get("pca_pose").is_some() {
            return Err("key `hand_pose` is missing (only `pca_pose`, which is not read)".into());
        }
        let pose = match top.get("hand_pose").map(PyValue::numbers) {
            Some(Ok(p)) if p.len() == 45 => {
                let mut full = numbers(top, "hand_global_rot", 3)?;
                full.extend(p);
                full
            }
            _ => numbers(top, "hand_pose", 48)?,
        };
        let trans_key = if top.get("mano_trans").is_some() {
            "mano_trans"
        } else {
            "hand_trans"
        };
        let t = numbers(top, trans_key, 3)?;
        let a = numbers(top, "affine_transform", 16)?;
        let a3 = [[a[0], a[1], a[2]], [a[4], a[5], a[6]], [a[8], a[9], a[10]]];
        let ta = [a[3], a[7], a[11]];
        let det = det3(&a3);
        if det <= 0.0 {
            return Err(format!(
                "key `affine_transform` has a determinant {det} (not a scaled rotation)"
            ));
        }
        let s_affine = det.cbrt();
        let s = match top.get("obj_scale") {
            Some(v) => {
                let s = v.number().map_err(|e| format!("key `obj_scale` {e}"))?;
                if s.is_nan() || s <= 0.0 || ((s - s_affine) / s).abs() > 1e-3 {
                    return Err(format!(
                        "key `obj_scale` is {s} but `affine_transform` scales by {s_affine}"
                    ));
                }
                s
            }
            None => s_affine,
        };
        let ra = a3.map(|row| row.map(|x| x / s));
        if let Some(defect) = Pose::rotation_defect(&ra) {
            return Err(format!("key `affine_transform` / obj_scale: {defect}"));
        }
        let m = harness::mat3::mul(&CAM, &ra);
        let u = Pose {
            rotation: CAM,
            translation: [0.0; 3],
        }
        .apply(ta);
        let (global, transl) = move_hand(
            [pose[0], pose[1], pose[2]],
            [t[0], t[1], t[2]],
            J0_RIGHT,
            &m,
            u,
        );

        let (class_id, sample_id) = ids(top)?;
        let object_id = format!("shapenet/{class_id}/{sample_id}@{s}");
        let relative: PathBuf = [&class_id, &sample_id, "models", "model_normalized.obj"]
            .iter()
            .collect();
        let mesh = match (&self.shapenet_root, top.get("obj_path")) {
            (Some(root), _) => root.join(&relative),
            (None, Some(p)) => {
                let p = p.text().map_err(|e| format!("key `obj_path` {e}"))?;
                PathBuf::from(
                    p.strip_suffix(".pkl")
                        .map_or(p.clone(), |s| format!("{s}.obj")),
                )
            }
            (None, None) => PathBuf::from("ShapeNetCore.v2").join(&relative),
        };
        let mut meta = json!({"source": "obman", "file": file.display().to_string(),
            "frame": "ObMan camera (cam_extr applied: OpenCV, y down, z forward)",
            "obj_scale": s, "affine_transform": a});
        for key in ["grasp_quality", "grasp_epsilon", "grasp_volume"] {
            if let Some(x) = top.get(key).and_then(|v| v.number().ok()) {
                meta[key] = json!(x);
            }
        }
        let rec = GraspRecord {
            schema: Some(GRASP_SCHEMA.into()),
            id: frame_id("obman", file),
            object: object_id.clone(),
            method: method.into(),
            seed: None,
            hand: HandSpec {
                model: "mano".into(),
                side: Some("right".into()),
                global_orient: Some(global.to_vec()),
                hand_pose: Some(pose[3..].to_vec()),
                betas: Some(vec![0.0; 10]),
                transl: Some(transl.to_vec()),
                flat_hand_mean: Some(true),
                path: None,
                v_template: None,
            },
            object_pose: Some(PoseSpec {
                rotation: Some(RotationSpec::Matrix(m)),
                translation: Some(u),
                ..Default::default()
            }),
            score: None,
            meta: Some(meta),
        };
        let obj = ImportedObject {
            id: object_id,
            mesh,
            scale: s,
            category: None,
        };
        Ok((rec, obj))
    }
}

/// `class_id` and `sample_id`, or the two folders after `ShapeNetCore.v2/` in `obj_path`.
fn ids(top: &PyValue) -> std::result::Result<(String, String), String> {
    if let (Some(_), Some(_)) = (top.get("class_id"), top.get("sample_id")) {
        return Ok((text(top, "class_id")?, text(top, "sample_id")?));
    }
    let p = text(top, "obj_path")
        .map_err(|e| format!("{e} (and `class_id`/`sample_id` are missing)"))?;
    let parts: Vec<&str> = p.split('/').collect();
    match parts.iter().position(|s| *s == "ShapeNetCore.v2") {
        Some(i) if parts.len() > i + 2 => Ok((parts[i + 1].into(), parts[i + 2].into())),
        _ => Err(format!(
            "key `obj_path` `{p}` is not under ShapeNetCore.v2/ (and `class_id`/`sample_id` are missing)"
        )),
    }
}

type M3 = [[f64; 3]; 3];

fn det3(a: &M3) -> f64 {
    a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
}
