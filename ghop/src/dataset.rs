//! Training data for the prior: grasp records (graspbench's own, filtered by the
//! harness's metrics, or a dataset's through the adapters) turned into interaction grids
//! with their category prompts, stored as one safetensors file.
//!
//! `grids.safetensors`: tensor `x` (F32 `[N, C, 16, 16, 16]`), metadata `prompts` and
//! `ids` (JSON arrays, row order) and `config` (the `GhopConfig` JSON the grids were
//! made for: channel layout and field normalisation).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use anyhow::{bail, Context, Result};
use candle_core::{Device, Tensor};
use harness::grasp::GraspRecord;
use harness::ObjectSet;
use harness::Pose;

use crate::grid::{object_sdf_tensor, Normalisation, SDF_RES};
use crate::interaction::{self, FirstStage};
use crate::nn::GhopConfig;
use crate::prior::Prior;

/// Interaction grids with their prompts.
pub struct GridSet {
    pub x: Tensor,
    pub prompts: Vec<String>,
    pub ids: Vec<String>,
}

/// The record's object -> hand transform (`[1, 4, 4]`) and articulation (`[1, 45]`,
/// absolute). The right hand's global rotation `R` about the wrist joint `J0` and
/// `transl` place template points at `x_g = R (x - J0) + J0 + transl` in the grasp
/// frame, where the object sits at `x_g = P x_o` (`object_pose`, identity when absent),
/// so the object enters the template frame by `x_h = R^T (P x_o - J0 - transl) + J0`.
///
/// `open` hands are read as they are. `mano` hands (what the dataset adapters write) are
/// read onto the open hand's skeleton, which is MANO's mean-shape rest skeleton: exact
/// for betas 0 (other betas and a `v_template` are ignored), and only with
/// `flat_hand_mean: true`, since MANO's own mean pose is in the licensed file.
pub fn record_pose(rec: &GraspRecord, prior: &Prior) -> Result<(Tensor, Tensor)> {
    let h = &rec.hand;
    let side = h.side.as_deref().unwrap_or("right");
    let usable = side == "right"
        && (h.model == "open" || (h.model == "mano" && h.flat_hand_mean == Some(true)));
    if !usable {
        bail!(
            "grasp `{}`: the prior takes right `open` hands, or right `mano` hands with \
             flat_hand_mean true (this one: {side} {}, flat_hand_mean {:?})",
            rec.id,
            h.model,
            h.flat_hand_mean
        );
    }
    let full =
        harness::hand::kinematics::full_pose(h.global_orient.as_deref(), h.hand_pose.as_deref())
            .map_err(|e| anyhow::anyhow!("grasp `{}`: {e}", rec.id))?;
    let mut art: Vec<f64> = full[3..].to_vec();
    if !h.flat_hand_mean.unwrap_or(false) {
        let mean = harness::hand::open::hand(harness::hand::mano::Side::Right).mean_pose;
        for (a, m) in art.iter_mut().zip(mean) {
            *a += m;
        }
    }
    let r = Pose::rotation_from_axis_angle([full[0], full[1], full[2]]);
    let tr = h.transl.clone().unwrap_or_else(|| vec![0.0; 3]);
    if tr.len() != 3 {
        bail!(
            "grasp `{}`: hand.transl has {} values, not 3",
            rec.id,
            tr.len()
        );
    }
    let j0 = prior.hand.rest_joint(0);
    // x_h = R^T (x_g - (J0 + transl)) + J0.
    let wrist_g: [f64; 3] = [0, 1, 2].map(|k| j0[k] + tr[k]);
    let m = object_to_hand(rec, r, wrist_g, j0)?;
    let dev = &prior.device;
    Ok((
        Tensor::from_vec(to_f32(&m), (1, 4, 4), dev)?,
        Tensor::from_vec(to_f32(&art), (1, 45), dev)?,
    ))
}

/// The record's object -> hand transform (`[1, 4, 4]`) and its hand's 21 keypoints in
/// the template frame (`[1, 21, 3]`), for a hand known by its keypoints in the grasp
/// frame (a mesh hand: [`harness::hand::mano_mesh`]). The palm gives the hand's
/// rotation: MANO moves the wrist and the four finger bases rigidly with the wrist
/// joint, so the axes from wrist to middle base and from pinky base to index base (made
/// orthogonal) turn the template's into the grasp's exactly; the wrist goes to the
/// template's wrist, as [`record_pose`] puts it.
pub fn keypoint_record_pose(
    rec: &GraspRecord,
    keypoints_g: &[[f64; 3]],
    prior: &Prior,
) -> Result<(Tensor, Tensor)> {
    if keypoints_g.len() != 21 {
        bail!(
            "grasp `{}`: {} hand keypoints, not 21",
            rec.id,
            keypoints_g.len()
        );
    }
    // Keypoints 0, 5, 9, 17 (wrist, index, middle, pinky bases) are MANO joints 0, 1, 4, 7.
    let rest = |j| prior.hand.rest_joint(j);
    let frame_r = palm_frame(rest(0), rest(1), rest(4), rest(7));
    let [w, i, m, p] = [0, 5, 9, 17].map(|k| keypoints_g[k]);
    let frame_g = palm_frame(w, i, m, p)
        .ok_or_else(|| anyhow::anyhow!("grasp `{}`: the hand's palm keypoints are degenerate (wrist and finger bases on a line)", rec.id))?;
    let frame_r = frame_r.expect("the template's palm spans a plane");
    // R = F_g F_r^T turns template directions into grasp ones.
    let r: [[f64; 3]; 3] = std::array::from_fn(|a| {
        std::array::from_fn(|b| (0..3).map(|k| frame_g[k][a] * frame_r[k][b]).sum())
    });
    let m = object_to_hand(rec, r, w, rest(0))?;
    let points: Vec<f32> = keypoints_g
        .iter()
        .flat_map(|x| {
            let d = [0, 1, 2].map(|k| x[k] - w[k]);
            (0..3).map(move |a| ((0..3).map(|k| r[k][a] * d[k]).sum::<f64>() + rest(0)[a]) as f32)
        })
        .collect();
    let dev = &prior.device;
    Ok((
        Tensor::from_vec(to_f32(&m), (1, 4, 4), dev)?,
        Tensor::from_vec(points, (1, 21, 3), dev)?,
    ))
}

/// Orthonormal palm axes (rows): wrist -> middle base, then pinky base -> index base made
/// orthogonal to it, then their cross product; `None` when they span no plane.
fn palm_frame(
    wrist: [f64; 3],
    index: [f64; 3],
    middle: [f64; 3],
    pinky: [f64; 3],
) -> Option<[[f64; 3]; 3]> {
    use harness::mesh::{cross, dot, sub};
    let unit = |v: [f64; 3]| {
        let n = dot(v, v).sqrt();
        (n > 1e-6).then(|| v.map(|c| c / n))
    };
    let e1 = unit(sub(middle, wrist))?;
    let u = sub(index, pinky);
    let e2 = unit(sub(u, e1.map(|c| c * dot(u, e1))))?;
    Some([e1, e2, cross(e1, e2)])
}

/// `[R^T, J0 - R^T wrist_g]` (grasp -> template, the wrist at the template's `j0`) after
/// the record's object pose (object -> grasp), row-major 4x4.
fn object_to_hand(
    rec: &GraspRecord,
    r: [[f64; 3]; 3],
    wrist_g: [f64; 3],
    j0: [f64; 3],
) -> Result<[f64; 16]> {
    let obj = rec
        .pose()
        .map_err(|e| anyhow::anyhow!("grasp `{}`: object_pose: {e}", rec.id))?;
    let mut a = [[0f64; 4]; 3];
    for i in 0..3 {
        let mut rq = 0.0;
        for j in 0..3 {
            a[i][j] = r[j][i];
            rq += r[j][i] * wrist_g[j];
        }
        a[i][3] = j0[i] - rq;
    }
    let mut m = [0f64; 16];
    for i in 0..3 {
        for j in 0..3 {
            m[4 * i + j] = (0..3).map(|k| a[i][k] * obj.rotation[k][j]).sum();
        }
        m[4 * i + 3] = (0..3).map(|k| a[i][k] * obj.translation[k]).sum::<f64>() + a[i][3];
    }
    m[15] = 1.0;
    Ok(m)
}

fn to_f32(v: &[f64]) -> Vec<f32> {
    v.iter().map(|&a| a as f32).collect()
}

/// Grids of `records` (each object's SDF computed once), in record order, and the
/// records left out with why (an object not in `objects` or whose mesh cannot be read,
/// a hand the prior cannot take, e.g. a left one): a bad record never stops the others.
pub fn build(
    cfg: &GhopConfig,
    prior: &Prior,
    records: &[GraspRecord],
    objects: &ObjectSet,
    mut progress: impl FnMut(usize, usize),
) -> Result<(GridSet, Vec<(String, String)>)> {
    let first: FirstStage = prior.first_stage();
    let mut sdfs: HashMap<String, std::result::Result<(Tensor, Normalisation), String>> =
        HashMap::new();
    let (mut grids, mut prompts, mut ids) = (Vec::new(), Vec::new(), Vec::new());
    let mut skipped = Vec::new();
    for (k, rec) in records.iter().enumerate() {
        progress(k + 1, records.len());
        let Some(spec) = objects.get(&rec.object) else {
            skipped.push((
                rec.id.clone(),
                format!("object `{}` is not in the object set", rec.object),
            ));
            continue;
        };
        let sdf = sdfs.entry(spec.id.clone()).or_insert_with(|| {
            spec.load()
                .map_err(anyhow::Error::from)
                .and_then(|mesh| object_sdf_tensor(&mesh, SDF_RES, &prior.device))
                .map_err(|e| format!("object `{}`: {e:#}", spec.id))
        });
        let (sdf_u, norm) = match sdf {
            Ok(s) => (&s.0, &s.1),
            Err(why) => {
                skipped.push((rec.id.clone(), why.clone()));
                continue;
            }
        };
        let (m, art) = match record_pose(rec, prior) {
            Ok(pose) => pose,
            Err(e) => {
                skipped.push((rec.id.clone(), format!("{e:#}")));
                continue;
            }
        };
        grids.push(interaction::build(
            cfg,
            &first,
            &prior.hand,
            sdf_u,
            norm,
            &m,
            &art,
        )?);
        prompts.push(crate::text::prompt(&spec.category, false).map_err(anyhow::Error::msg)?);
        ids.push(rec.id.clone());
    }
    if grids.is_empty() {
        let first = skipped.first().map_or(String::new(), |(id, why)| {
            format!(
                " (all {} left out; the first, `{id}`: {why})",
                skipped.len()
            )
        });
        bail!("no grasps to make training grids from{first}");
    }
    let set = GridSet {
        x: Tensor::cat(&grids, 0)?,
        prompts,
        ids,
    };
    Ok((set, skipped))
}

/// One set of several, in order.
pub fn concat(parts: Vec<GridSet>) -> Result<GridSet> {
    let mut xs = Vec::new();
    let (mut prompts, mut ids) = (Vec::new(), Vec::new());
    for p in parts {
        xs.push(p.x);
        prompts.extend(p.prompts);
        ids.extend(p.ids);
    }
    if xs.is_empty() {
        bail!("no grids");
    }
    Ok(GridSet {
        x: Tensor::cat(&xs, 0)?,
        prompts,
        ids,
    })
}

/// Writes `set` (and the configuration it was made for) to `path`.
pub fn save(set: &GridSet, cfg: &GhopConfig, path: &Path) -> Result<()> {
    let mut meta = BTreeMap::new();
    meta.insert("prompts".to_string(), serde_json::to_string(&set.prompts)?);
    meta.insert("ids".to_string(), serde_json::to_string(&set.ids)?);
    meta.insert("config".to_string(), cfg.to_json()?);
    let data = [("x", set.x.clone())];
    safetensors::serialize_to_file(
        data.iter().map(|(n, t)| (*n, t)),
        Some(meta.into_iter().collect()),
        path,
    )
    .with_context(|| format!("{}: cannot write", path.display()))
}

/// Reads a grid set and the configuration it was made for.
pub fn load(path: &Path, device: &Device) -> Result<(GridSet, GhopConfig)> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes)
        .with_context(|| format!("{}: not a safetensors file", path.display()))?;
    let meta = meta.metadata().clone().unwrap_or_default();
    let get = |k: &str| {
        meta.get(k).with_context(|| {
            format!(
                "{}: metadata `{k}` missing (not written by `graspbench ghop dataset`)",
                path.display()
            )
        })
    };
    let prompts: Vec<String> = serde_json::from_str(get("prompts")?)?;
    let ids: Vec<String> = serde_json::from_str(get("ids")?)?;
    let cfg = GhopConfig::from_json(get("config")?)?;
    let tensors = candle_core::safetensors::load_buffer(&bytes, device)?;
    let x = tensors
        .get("x")
        .with_context(|| format!("{}: tensor `x` missing", path.display()))?
        .clone();
    if x.dim(0)? != prompts.len() || ids.len() != prompts.len() {
        bail!(
            "{}: {} grids but {} prompts",
            path.display(),
            x.dim(0)?,
            prompts.len()
        );
    }
    Ok((GridSet { x, prompts, ids }, cfg))
}
