//! GraspTTA (Jiang et al., ICCV 2021): the `diverse_grasp/ho3d/obj_id_N.json` files that
//! `gen_diverse_grasp_ho3d.py` writes (github.com/hwjiang1510/GraspTTA, commit
//! `ef7fcfa`), one file per HO3D object, up to `--num_grasp` (100) grasps each.
//!
//! # The file (`gen_diverse_grasp_ho3d.py` L138-154)
//!
//! ```text
//! {"recon_params": [ [[p0 .. p60]], ... ],          // per grasp: a [1, 61] list
//!  "R_list":       [ [[r00,r01,r02,t0],[..],[..]], ... ],  // per grasp: [rot | trans], 3x4
//!  "trans_list":   [ [[t0],[t1],[t2]], ... ],         // per grasp: trans, 3x1
//!  "r_list":       [ [theta_x, theta_y, theta_z], ... ]}    // per grasp: rot's angles
//! ```
//!
//! `N` (the file name) is the YCB number of the object; GraspTTA maps it to a name by
//! the first three digits of its `object_names` list (`vis_diverse_grasp.py` L148-152,
//! `dataset/utils_HO3D_FPHA.py` L8), see [`HO3D_OBJECTS`]. The mesh is the YCB
//! `textured_simple.obj` (metres) of `models/HO3D_Object_models/<name>/`, which is
//! graspbench's `ycb/<name>`.
//!
//! # The hand (L77-78, L107-108, L209-214)
//!
//! `p[0..10]` betas, `p[10..13]` global orientation, `p[13..58]` hand pose, `p[58..61]`
//! translation, passed to `mano.load(..., use_pca=True, num_pca_comps=45,
//! flat_hand_mean=True)` of the MANO fork the README names (github.com/hwjiang1510/MANO,
//! `a3a9f6c`). So `p[13..58]` are **45 PCA coefficients**, not axis-angle values: the
//! fork's `forward` makes the articulation `c @ hands_components` (`mano/model.py`
//! L242, L328) and adds a zero mean (`flat_hand_mean`, L251-252). graspbench reads
//! axis-angle only, so the adapter multiplies by MANO's `hands_components` (45x45, from
//! the user's `MANO_RIGHT.pkl` or its `.npz`) and writes `flat_hand_mean: true`. The fork also calls
//! `lbs(self.betas, ...)` (L335), the layer's own zero betas, not the `betas` passed in:
//! the hand the script scored has the mean shape, so the records carry zero betas (the
//! written ones, ~1e-6, are kept in `meta.betas_written`).
//!
//! # The frame (L56-64, L103-110; `metric/simulate.py` L84)
//!
//! The script draws `rot = Rx @ Ry @ Rz` and `trans`, places the object mesh
//! `v_o = rot v + trans` in the MANO frame the hand is generated in, and before scoring
//! maps both meshes by `cam_extr = F = diag(1, -1, -1)` (`verts.dot(F.T)`, i.e. `F v`):
//! penetration, contact and the drop test (gravity `(0, 9.8, 0)`, +y) all run in that
//! flipped frame. The records live in that evaluation frame, so graspbench's default
//! `--gravity-axis y` is GraspTTA's drop direction:
//!
//! * `object_pose`: `rotation = F rot`, `translation = F trans`, so that
//!   `pose.apply(v) = F (rot v + trans)`, exactly the script's `obj_mesh_verts`.
//! * the hand: MANO's global part is `v = R_g (x - J0) + J0 + transl` with `J0` the rest
//!   root joint (mean shape). `F v = (F R_g)(x - J0) + J0 + [F (J0 + transl) - J0]`, so
//!   `global_orient' = log(F exp(global_orient))` and
//!   `transl' = F transl + (F - I) J0 = (t0, -t1 - 2 J0y, -t2 - 2 J0z)`. `J0` comes from
//!   the same MANO file. `F` is a proper rotation (det +1), so nothing is mirrored.
//!
//! (`vis_diverse_grasp.py` L206 shows the other way round, the hand brought into the
//! object's frame by `inv(rot) (v - trans)`: the same relative pose.)

use std::path::{Path, PathBuf};

use std::sync::Arc;

use harness::grasp::{GraspRecord, HandSpec, PoseSpec, RotationSpec, GRASP_SCHEMA};
use harness::hand::skinned::SkinnedHand;
use harness::Pose;
use harness::Side;
use harness::{Error, Result};
use serde_json::{json, Value};

use super::{mano, Adapter, ImportOptions, Imported};

/// GraspTTA's HO3D objects, by the number in `obj_id_N.json` (its `object_names`, with
/// `int(name[:3])` as the number; the ids `gen_diverse_grasp_ho3d.py` L181 accepts).
pub const HO3D_OBJECTS: [(u32, &str); 10] = [
    (3, "003_cracker_box"),
    (4, "004_sugar_box"),
    (6, "006_mustard_bottle"),
    (10, "010_potted_meat_can"),
    (11, "011_banana"),
    (19, "019_pitcher_base"),
    (21, "021_bleach_cleanser"),
    (25, "025_mug"),
    (35, "035_power_drill"),
    (37, "037_scissors"),
];

/// `cam_extr[:3, :3]` of `gen_diverse_grasp_ho3d.py` L103.
pub const CAM_EXTR: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];

/// The `grasptta` adapter. [`GraspTta::default`] reads the right MANO model from
/// `$GRASPBENCH_MANO_DIR` when it imports; [`GraspTta::with_mano`] takes it given.
#[derive(Clone, Debug, Default)]
pub struct GraspTta {
    mano: Option<Arc<SkinnedHand>>,
}

impl GraspTta {
    pub fn with_mano(mano: Arc<SkinnedHand>) -> GraspTta {
        GraspTta { mano: Some(mano) }
    }

    fn mano(&self) -> Result<Arc<SkinnedHand>> {
        match &self.mano {
            Some(m) => Ok(m.clone()),
            None => mano::model_from_env(
                Side::Right,
                "GraspTTA's hand poses are 45 MANO PCA coefficients (use_pca=True); converting \
                 them needs MANO's hands_components",
            ),
        }
    }
}

/// The object number of `obj_id_N.json`, or `None` for another name.
fn file_object_id(path: &Path) -> Option<u32> {
    let name = path.file_name()?.to_str()?;
    name.strip_prefix("obj_id_")?
        .strip_suffix(".json")?
        .parse()
        .ok()
}

/// The YCB name of GraspTTA's object number.
pub fn object_name(id: u32) -> Option<&'static str> {
    HO3D_OBJECTS.iter().find(|(n, _)| *n == id).map(|(_, s)| *s)
}

impl Adapter for GraspTta {
    fn name(&self) -> &'static str {
        "grasptta"
    }

    fn summary(&self) -> &'static str {
        "GraspTTA gen_diverse_grasp_ho3d.py output: diverse_grasp/ho3d/obj_id_N.json (MANO PCA; needs MANO_RIGHT.pkl or .npz)"
    }

    fn import(&self, path: &Path, opts: &ImportOptions) -> Result<Imported> {
        let single = path.is_file();
        let files: Vec<PathBuf> = if single {
            if file_object_id(path).is_none() {
                return Err(Error::file(
                    path,
                    "not named obj_id_N.json as gen_diverse_grasp_ho3d.py names its files (N, the YCB number, says which object)",
                ));
            }
            vec![path.to_path_buf()]
        } else if path.is_dir() {
            let mut found: Vec<(u32, PathBuf)> = std::fs::read_dir(path)
                .map_err(|e| Error::file(path, format!("cannot read the folder: {e}")))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter_map(|p| file_object_id(&p).map(|n| (n, p)))
                .collect();
            found.sort();
            found.into_iter().map(|(_, p)| p).collect()
        } else {
            return Err(Error::file(path, "not found"));
        };
        if files.is_empty() {
            return Err(Error::file(
                path,
                "no obj_id_N.json files (GraspTTA writes diverse_grasp/ho3d/obj_id_N.json)",
            ));
        }
        let hand = self.mano()?;
        let method = opts.method.clone().unwrap_or_else(|| self.name().into());
        let mut out = Imported::default();
        for file in files {
            match read_file(&file, &method, &hand) {
                Ok(records) => out.records.extend(records),
                Err(why) if single => return Err(Error::file(&file, why)),
                Err(why) => out.skipped.push((file, why)),
            }
        }
        Ok(out)
    }
}

/// One file's records, or why the file cannot be read (the caller names the file).
fn read_file(
    path: &Path,
    method: &str,
    hand: &SkinnedHand,
) -> std::result::Result<Vec<GraspRecord>, String> {
    let n = file_object_id(path).ok_or("not named obj_id_N.json")?;
    let name = object_name(n).ok_or_else(|| {
        let known: Vec<String> = HO3D_OBJECTS.iter().map(|(n, _)| n.to_string()).collect();
        format!(
            "object number {n} is not one of GraspTTA's HO3D objects ({})",
            known.join(", ")
        )
    })?;
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read: {e}"))?;
    let data: Value =
        serde_json::from_str(&text).map_err(|e| format!("not valid JSON (truncated?): {e}"))?;
    let list = |key: &str| -> std::result::Result<&Vec<Value>, String> {
        data.get(key)
            .ok_or_else(|| format!("key `{key}` is missing (gen_diverse_grasp_ho3d.py writes recon_params, R_list, trans_list, r_list)"))?
            .as_array()
            .ok_or_else(|| format!("`{key}` is not a list"))
    };
    let params = list("recon_params")?;
    let rs = list("R_list")?;
    let ts = list("trans_list")?;
    let angles = list("r_list")?;
    if [rs.len(), ts.len(), angles.len()] != [params.len(); 3] {
        return Err(format!(
            "the lists differ in length: recon_params {}, R_list {}, trans_list {}, r_list {}",
            params.len(),
            rs.len(),
            ts.len(),
            angles.len()
        ));
    }
    (0..params.len())
        .map(|k| {
            grasp(
                k, &params[k], &rs[k], &ts[k], &angles[k], name, method, path, hand,
            )
            .map_err(|e| format!("grasp {k}: {e}"))
        })
        .collect()
}

/// A flat list of numbers, unwrapping `[[...]]` nesting.
fn numbers(v: &Value, what: &str) -> std::result::Result<Vec<f64>, String> {
    let mut out = Vec::new();
    fn walk(v: &Value, out: &mut Vec<f64>) -> bool {
        match v {
            Value::Number(n) => n.as_f64().map(|x| out.push(x)).is_some(),
            Value::Array(a) => a.iter().all(|x| walk(x, out)),
            _ => false,
        }
    }
    if !walk(v, &mut out) {
        return Err(format!("`{what}` holds something other than numbers"));
    }
    if out.iter().any(|x| !x.is_finite()) {
        return Err(format!("`{what}` has a non-finite value"));
    }
    Ok(out)
}

#[allow(clippy::too_many_arguments)]
fn grasp(
    k: usize,
    param: &Value,
    r: &Value,
    t: &Value,
    angles: &Value,
    name: &str,
    method: &str,
    path: &Path,
    hand: &SkinnedHand,
) -> std::result::Result<GraspRecord, String> {
    let p = numbers(param, "recon_params")?;
    if p.len() != 61 {
        return Err(format!(
            "recon_params has {} values, expected 61 (betas 10, global_orient 3, 45 PCA hand_pose, transl 3)",
            p.len()
        ));
    }
    let rows = r
        .as_array()
        .filter(|rows| rows.len() == 3)
        .ok_or("R_list entry is not 3 rows [rot | trans]")?;
    let mut rt = [[0.0; 4]; 3];
    for (i, row) in rows.iter().enumerate() {
        let row = numbers(row, "R_list")?;
        if row.len() != 4 {
            return Err(format!(
                "R_list row {i} has {} values, expected 4 ([rot | trans])",
                row.len()
            ));
        }
        rt[i].copy_from_slice(&row);
    }
    let rot: [[f64; 3]; 3] = std::array::from_fn(|i| [rt[i][0], rt[i][1], rt[i][2]]);
    let trans = [rt[0][3], rt[1][3], rt[2][3]];
    if let Some(defect) = Pose::rotation_defect(&rot) {
        return Err(format!("R_list: {defect}"));
    }
    let t = numbers(t, "trans_list")?;
    if t.len() != 3 {
        return Err(format!("trans_list has {} values, expected 3", t.len()));
    }
    if t.iter().zip(&trans).any(|(a, b)| (a - b).abs() > 1e-9) {
        return Err("trans_list differs from R_list's last column".into());
    }
    let angles = numbers(angles, "r_list")?;
    if angles.len() != 3 {
        return Err(format!("r_list has {} values, expected 3", angles.len()));
    }

    let f = CAM_EXTR;
    let (go, pca, tr) = (&p[10..13], &p[13..58], &p[58..61]);
    let root = mano::rest_root(hand, &[]);
    let (global_orient, transl) = mano::move_hand(
        [go[0], go[1], go[2]],
        [tr[0], tr[1], tr[2]],
        root,
        &f,
        [0.0; 3],
    );
    let rotation = harness::mat3::mul(&f, &rot);
    let translation = std::array::from_fn(|i| f[i][i] * trans[i]);
    Ok(GraspRecord {
        schema: Some(GRASP_SCHEMA.into()),
        id: format!("{name}/{method}/{k:04}"),
        object: format!("ycb/{name}"),
        method: method.into(),
        seed: None,
        hand: HandSpec {
            model: "mano".into(),
            side: Some("right".into()),
            global_orient: Some(global_orient.to_vec()),
            hand_pose: Some(mano::pca_to_axis_angle(hand, pca)?),
            betas: Some(vec![0.0; 10]),
            transl: Some(transl.to_vec()),
            flat_hand_mean: Some(true),
            path: None,
            v_template: None,
        },
        object_pose: Some(PoseSpec {
            rotation: Some(RotationSpec::Matrix(rotation)),
            translation: Some(translation),
            ..PoseSpec::default()
        }),
        score: None,
        meta: Some(json!({
            "source": path.display().to_string(),
            "index": k,
            "frame": "GraspTTA evaluation frame (cam_extr diag(1,-1,-1) applied to hand and object)",
            "r_list": angles,
            "betas_written": &p[..10],
            "hand_pose_pca": pca,
        })),
    })
}
