//! `--from dexycb`: DexYCB (Chao et al., CVPR 2021) sequences, as the toolkit reads them
//! (github.com/NVlabs/dex-ycb-toolkit, commit `64551b0`), one record per time step from
//! each sequence's world-frame `pose.npz` (not the eight per-camera `labels_*.npz`
//! copies).
//!
//! # The files (`dex_ycb.py` L11-57, L208-233; `sequence_loader.py` L55-107, L172-214)
//!
//! ```text
//! <root>/<date>-subject-NN/<YYYYMMDD_HHMMSS>/meta.yml   ycb_ids, ycb_grasp_ind, mano_sides, mano_calib, extrinsics
//! <root>/<date>-subject-NN/<YYYYMMDD_HHMMSS>/pose.npz   pose_y [F, O, 7] (qx qy qz qw tx ty tz), pose_m [F, 1, 51]
//! <root>/calibration/mano_<mano_calib[0]>/mano.yml      betas (10)
//! <root>/calibration/extrinsics_<extrinsics>/extrinsics.yml   extrinsics: {<serial>: 12, apriltag: 12}
//! ```
//!
//! The path given is the root, a subject folder or a sequence folder (or its
//! `meta.yml`); `calibration/` is looked for in the sequence's folder and those above it.
//! A sequence with a bad file is skipped naming the file and key; the others go on.
//!
//! # The hand (`layers/mano_layer.py` L27-31, manopth `manolayer.py` L89-143, L262-273)
//!
//! `pose_m = [rot (3), 45 PCA coefficients, trans (3, metres)]`, posed by manopth with
//! `flat_hand_mean=False, ncomps=45, side=mano_sides[0]`, no centering: the articulation
//! is `pca @ hands_components + hands_mean` of that side's model (MANO_LEFT's own for a
//! left hand, no mirroring), so records carry that sum with `flat_hand_mean: true`.
//! Frames with `pose_m` all zero have no hand (`sequence_loader.py` L211).
//!
//! # The object (`sequence_loader.py` L189-194, L367-372)
//!
//! The grasped object is `ycb_ids[ycb_grasp_ind]` ([`YCB_CLASSES`]), posed `R(q) v + t`
//! (scipy's `from_quat`, x y z w) on the toolkit's `models/<name>/textured_simple.obj`,
//! which is graspbench's `ycb/<name>`. `[0, 0, 0, 1, 0, 0, 0]` marks a missing pose.
//!
//! # The frame (`sequence_loader.py` L87-107, L319-332)
//!
//! `pose.npz` is in the world (master camera) frame. Records are in the AprilTag table
//! frame, `p_tag = R_tag^T (p_world - t_tag)` with `[R_tag | t_tag]` the row-major 3x4
//! `extrinsics.apriltag`. That its z is up is **inferred**: the toolkit crops the
//! point cloud to tag-frame z in [-0.1, 0.7] m above the table (L107, L325-332), and
//! handover-sim (NVlabs/handover-sim `292bb04`, `handover/dex_ycb.py` L100-154) maps
//! DexYCB into this frame and simulates with gravity -z. Score with
//! `--gravity-axis -z`. MANO's global rotation pivots about the shaped rest root `J0`,
//! so the hand moves by `R' = R_w R`, `t' = R_w (t + J0) + t_w - J0` ([`mano::move_hand`],
//! as handover-sim L138-154 does).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use harness::grasp::{GraspRecord, HandSpec, PoseSpec, RotationSpec, GRASP_SCHEMA};
use harness::hand::skinned::SkinnedHand;
use harness::io::pickle::PyValue;
use harness::Pose;
use harness::Side;
use harness::{Error, Result};
use serde_json::json;
use yaml_rust2::{Yaml, YamlLoader};

use super::{mano, Adapter, ImportOptions, Imported};

/// Why a sequence is skipped: the file at fault and what is wrong in it.
type Skip = (PathBuf, String);
type Res<T> = std::result::Result<T, String>;

/// DexYCB's `_YCB_CLASSES` (`dex_ycb.py` L35-57; `layers/ycb_layer.py` L28-36 with 0 the
/// background): class id `k` is `YCB_CLASSES[k - 1]`.
#[rustfmt::skip]
pub const YCB_CLASSES: [&str; 21] = [
    "002_master_chef_can", "003_cracker_box", "004_sugar_box", "005_tomato_soup_can",
    "006_mustard_bottle", "007_tuna_fish_can", "008_pudding_box", "009_gelatin_box",
    "010_potted_meat_can", "011_banana", "019_pitcher_base", "021_bleach_cleanser",
    "024_bowl", "025_mug", "035_power_drill", "036_wood_block", "037_scissors",
    "040_large_marker", "051_large_clamp", "052_extra_large_clamp", "061_foam_brick",
];

/// What `meta["frame"]` of every record says.
pub const FRAME: &str = "DexYCB AprilTag table frame (z up)";

/// The `dexycb` adapter. [`DexYcb::default`] loads MANO_RIGHT/MANO_LEFT from
/// `$GRASPBENCH_MANO_DIR` when a sequence of that side needs it (a missing model stops
/// the import); [`DexYcb::with_mano`] takes the models given.
#[derive(Clone, Debug, Default)]
pub struct DexYcb {
    /// Right, left; `None`: from the environment.
    mano: Option<[Option<Arc<SkinnedHand>>; 2]>,
}

impl DexYcb {
    /// Uses these models and never reads the environment; a sequence whose side has no
    /// model is skipped.
    pub fn with_mano(right: Option<Arc<SkinnedHand>>, left: Option<Arc<SkinnedHand>>) -> DexYcb {
        DexYcb {
            mano: Some([right, left]),
        }
    }
}

impl Adapter for DexYcb {
    fn name(&self) -> &'static str {
        "dexycb"
    }

    fn summary(&self) -> &'static str {
        "DexYCB: <root>/<subject>/<sequence>/{meta.yml,pose.npz} + <root>/calibration (MANO PCA; needs MANO_RIGHT/LEFT)"
    }

    fn import(&self, path: &Path, opts: &ImportOptions) -> Result<Imported> {
        let method = opts.method.clone().unwrap_or_else(|| self.name().into());
        let mut models = self.mano.clone().unwrap_or_default();
        let mut out = Imported::default();
        for seq in sequences(path)? {
            let meta = match Meta::read(&seq) {
                Ok(m) => m,
                Err(skip) => {
                    out.skipped.push(skip);
                    continue;
                }
            };
            let slot = &mut models[(meta.side == Side::Left) as usize];
            if slot.is_none() && self.mano.is_none() {
                let why = "DexYCB's hand poses are MANO PCA coefficients (pose_m[3:48]); \
                           expanding them needs that side's hands_components and hands_mean";
                match mano::model_from_env(meta.side, why) {
                    Ok(m) => *slot = Some(m),
                    // No MANO folder at all: one error, not one skip per sequence.
                    Err(e) if std::env::var_os("GRASPBENCH_MANO_DIR").is_none() => return Err(e),
                    // A folder without this side's model: that side's sequences are skipped.
                    Err(e) => {
                        out.skipped.push((seq.join("meta.yml"), e.to_string()));
                        continue;
                    }
                }
            }
            let Some(hand) = slot.clone() else {
                let why = format!("no {} model was given", meta.side.file_stem());
                out.skipped.push((seq.join("meta.yml"), why));
                continue;
            };
            match sequence(&seq, &meta, &hand, &method, &mut out.records) {
                Ok(None) => {}
                Ok(Some(why)) => out.skipped.push((seq.join("pose.npz"), why)),
                Err(skip) => out.skipped.push(skip),
            }
        }
        Ok(out)
    }
}

/// A sequence's `meta.yml`, with its calibration read.
struct Meta {
    side: Side,
    object: &'static str,
    /// The grasped object's index in `ycb_ids` (and `pose_y`), and their number.
    grasp: usize,
    n_objects: usize,
    betas: Vec<f64>,
    /// World -> tag: `p_tag = R_tag^T (p_world - t_tag)`.
    to_tag: Pose,
}

fn yaml(file: &Path) -> std::result::Result<Yaml, Skip> {
    let fail = |why: String| (file.to_path_buf(), why);
    let text = std::fs::read_to_string(file).map_err(|e| fail(format!("cannot read: {e}")))?;
    let docs = YamlLoader::load_from_str(&text).map_err(|e| fail(format!("not YAML: {e}")))?;
    docs.into_iter()
        .next()
        .ok_or_else(|| fail("an empty YAML file".into()))
}

fn key<'a>(y: &'a Yaml, k: &str) -> Res<&'a Yaml> {
    Some(&y[k])
        .filter(|v| !v.is_badvalue())
        .ok_or(format!("key `{k}` is missing"))
}

fn list<'a>(y: &'a Yaml, k: &str) -> Res<&'a [Yaml]> {
    Ok(key(y, k)?
        .as_vec()
        .ok_or(format!("key `{k}` is not a list"))?)
}

/// A string, or an integer as text (an id YAML read as a number).
fn text(y: &Yaml, k: &str) -> Res<String> {
    match y {
        Yaml::String(s) => Ok(s.clone()),
        Yaml::Integer(i) => Ok(i.to_string()),
        _ => Err(format!("key `{k}` is not a string")),
    }
}

fn index(y: &Yaml, k: &str) -> Res<usize> {
    y.as_i64()
        .and_then(|i| usize::try_from(i).ok())
        .ok_or(format!("key `{k}` is not a non-negative integer"))
}

fn floats(y: &Yaml, k: &str, n: usize) -> Res<Vec<f64>> {
    let xs: Vec<f64> = list(y, k)?
        .iter()
        .map(|v| v.as_f64().or_else(|| v.as_i64().map(|i| i as f64)))
        .collect::<Option<_>>()
        .ok_or(format!("key `{k}` holds something other than numbers"))?;
    if xs.len() != n || xs.iter().any(|x| !x.is_finite()) {
        return Err(format!(
            "key `{k}` has {} values, expected {n} finite numbers",
            xs.len()
        ));
    }
    Ok(xs)
}

impl Meta {
    fn read(seq: &Path) -> std::result::Result<Meta, Skip> {
        let file = seq.join("meta.yml");
        let y = yaml(&file)?;
        let fail = |why: String| (file.clone(), why);
        let ids = list(&y, "ycb_ids")
            .and_then(|v| {
                v.iter()
                    .map(|i| index(i, "ycb_ids"))
                    .collect::<Res<Vec<_>>>()
            })
            .map_err(fail)?;
        let grasp = key(&y, "ycb_grasp_ind")
            .and_then(|v| index(v, "ycb_grasp_ind"))
            .map_err(fail)?;
        let id = *ids.get(grasp).ok_or_else(|| {
            fail(format!(
                "key `ycb_grasp_ind` is {grasp}, but `ycb_ids` has {} entries",
                ids.len()
            ))
        })?;
        let object = *id
            .checked_sub(1)
            .and_then(|i| YCB_CLASSES.get(i))
            .ok_or_else(|| {
                fail(format!(
                    "key `ycb_ids`: class id {id} is not one of DexYCB's 1..21"
                ))
            })?;
        let first = |k: &str| -> Res<String> {
            text(
                list(&y, k)?
                    .first()
                    .ok_or(format!("key `{k}` is an empty list"))?,
                k,
            )
        };
        let side = first("mano_sides").map_err(fail)?;
        let side = Side::parse(Some(&side)).map_err(|_| {
            fail(format!(
                "key `mano_sides`: `{side}` is not `right` or `left`"
            ))
        })?;
        let calib = first("mano_calib").map_err(fail)?;
        let extr = key(&y, "extrinsics")
            .and_then(|v| text(v, "extrinsics"))
            .map_err(fail)?;

        let canon = std::fs::canonicalize(seq).unwrap_or_else(|_| seq.to_path_buf());
        let calibration = canon
            .ancestors()
            .map(|a| a.join("calibration"))
            .find(|c| c.is_dir());
        let calibration = calibration.ok_or_else(|| {
            fail(format!(
                "no `calibration/` folder in {} or above it (the DexYCB root holds \
                 calibration/mano_<id>/mano.yml and calibration/extrinsics_<id>/extrinsics.yml): \
                 import from inside the DexYCB root",
                seq.display()
            ))
        })?;
        let mano_yml = calibration.join(format!("mano_{calib}/mano.yml"));
        let betas = floats(&yaml(&mano_yml)?, "betas", 10).map_err(|e| (mano_yml.clone(), e))?;
        let extr_yml = calibration.join(format!("extrinsics_{extr}/extrinsics.yml"));
        let tag = key(&yaml(&extr_yml)?, "extrinsics")
            .and_then(|e| floats(e, "apriltag", 12))
            .map_err(|e| (extr_yml.clone(), format!("{e} (under `extrinsics`)")))?;
        // Row-major [R | t]; its inverse is [R^T | -R^T t].
        let rotation = std::array::from_fn(|i| std::array::from_fn(|j| tag[4 * j + i]));
        if let Some(defect) = Pose::rotation_defect(&rotation) {
            return Err((extr_yml, format!("key `extrinsics.apriltag`: {defect}")));
        }
        let inverse = Pose {
            rotation,
            translation: [0.0; 3],
        };
        let translation = inverse.apply([-tag[3], -tag[7], -tag[11]]);
        Ok(Meta {
            side,
            object,
            grasp,
            n_objects: ids.len(),
            betas,
            to_tag: Pose {
                rotation,
                translation,
            },
        })
    }
}

/// An array of `pose.npz` as f64 (numpy's float32 or float64), checked to have `shape`
/// where it is `Some`; read within harness's `.npz` bounds.
fn array(file: &Path, name: &str, shape: [Option<u64>; 3]) -> Res<(Vec<u64>, Vec<f64>)> {
    let value = harness::io::npz::read_named(file, &[name])
        .map_err(|e| e.to_string())?
        .pop()
        .ok_or(format!("array `{name}` is missing"))?
        .1;
    let PyValue::Array(arr) = value else {
        return Err(format!(
            "array `{name}` is {}, not a numeric array",
            value.kind()
        ));
    };
    if !matches!(arr.dtype.as_str(), "f4" | "f8") {
        return Err(format!("array `{name}`: dtype {} is not f4/f8", arr.dtype));
    }
    let got = arr.shape;
    if got.len() != 3
        || shape
            .iter()
            .zip(&got)
            .any(|(w, g)| w.is_some_and(|w| w != *g))
    {
        let want: Vec<String> = shape
            .iter()
            .map(|w| w.map_or("_".into(), |w| w.to_string()))
            .collect();
        return Err(format!(
            "array `{name}` has shape {got:?}, expected [{}]",
            want.join(", ")
        ));
    }
    if arr.values.iter().any(|x| !x.is_finite()) {
        return Err(format!("array `{name}` has a NaN or infinite value"));
    }
    Ok((got, arr.values))
}

/// Appends one sequence's records; `Ok(Some(why))` counts the frames left out.
fn sequence(
    seq: &Path,
    meta: &Meta,
    hand: &SkinnedHand,
    method: &str,
    records: &mut Vec<GraspRecord>,
) -> std::result::Result<Option<String>, Skip> {
    let file = seq.join("pose.npz");
    let fail = |why: String| (file.clone(), why);
    let (sy, pose_y) = array(
        &file,
        "pose_y",
        [None, Some(meta.n_objects as u64), Some(7)],
    )
    .map_err(fail)?;
    let (sm, pose_m) = array(&file, "pose_m", [Some(sy[0]), None, Some(51)]).map_err(fail)?;
    let (frames, hands) = (sy[0] as usize, sm[1] as usize);
    if hands == 0 {
        return Err(fail(
            "array `pose_m` holds no hand (shape [_, 0, 51])".into(),
        ));
    }
    let root = mano::rest_root(hand, &meta.betas);
    let name = |p: &Path| {
        p.file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned())
    };
    let canon = std::fs::canonicalize(seq).unwrap_or_else(|_| seq.to_path_buf());
    let sequence = format!(
        "{}/{}",
        canon.parent().map(name).unwrap_or_default(),
        name(&canon)
    );
    let (mut no_hand, mut no_object) = (0, 0);
    for f in 0..frames {
        let pm = &pose_m[f * hands * 51..][..51];
        let o = &pose_y[(f * meta.n_objects + meta.grasp) * 7..][..7];
        if pm.iter().all(|&x| x == 0.0) {
            no_hand += 1;
            continue;
        }
        // The missing value, or a zero quaternion (labels_*.npz mark missing with zeros).
        let q = Pose::rotation_from_quat_wxyz([o[3], o[0], o[1], o[2]]);
        let Some(q) = q.filter(|_| o != [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]) else {
            no_object += 1;
            continue;
        };
        let mut hand_pose = mano::pca_to_axis_angle(hand, &pm[3..48])
            .map_err(|e| fail(format!("frame {f}: {e}")))?;
        for (p, m) in hand_pose.iter_mut().zip(&hand.mean_pose) {
            *p += m;
        }
        let to_tag = &meta.to_tag;
        let (global_orient, transl) = mano::move_hand(
            [pm[0], pm[1], pm[2]],
            [pm[48], pm[49], pm[50]],
            root,
            &to_tag.rotation,
            to_tag.translation,
        );
        records.push(GraspRecord {
            schema: Some(GRASP_SCHEMA.into()),
            id: format!("dexycb/{sequence}/{f:06}"),
            object: format!("ycb/{}", meta.object),
            method: method.into(),
            seed: None,
            hand: HandSpec {
                model: "mano".into(),
                side: Some(
                    if meta.side == Side::Left {
                        "left"
                    } else {
                        "right"
                    }
                    .into(),
                ),
                global_orient: Some(global_orient.to_vec()),
                hand_pose: Some(hand_pose),
                betas: Some(meta.betas.clone()),
                transl: Some(transl.to_vec()),
                flat_hand_mean: Some(true),
                ..HandSpec::default()
            },
            object_pose: Some(PoseSpec {
                rotation: Some(RotationSpec::Matrix(harness::mat3::mul(
                    &to_tag.rotation,
                    &q,
                ))),
                translation: Some(to_tag.apply([o[4], o[5], o[6]])),
                ..PoseSpec::default()
            }),
            score: None,
            meta: Some(json!({
                "source": file.display().to_string(),
                "sequence": sequence,
                "frame_index": f,
                "frame": FRAME,
                "pose_m": pm,
            })),
        });
    }
    Ok((no_hand + no_object > 0).then(|| {
        format!(
            "{} of {frames} frames left out: {no_hand} without a hand annotation (pose_m all \
             zero), {no_object} without a pose of the grasped object {} (pose_y [0,0,0,1,0,0,0])",
            no_hand + no_object,
            meta.object
        )
    }))
}

/// The sequence folders (those with a `meta.yml`) at or under `path`, sorted.
fn sequences(path: &Path) -> Result<Vec<PathBuf>> {
    if path.is_file() && path.file_name().is_some_and(|n| n == "meta.yml") {
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
        return Ok(vec![dir.unwrap_or(Path::new(".")).to_path_buf()]);
    }
    if !path.is_dir() {
        return Err(Error::file(
            path,
            "not found (give the DexYCB root, a subject or a sequence folder)",
        ));
    }
    /// Stops at a sequence, so never lists the camera folders' images.
    fn walk(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
        if dir.join("meta.yml").is_file() {
            out.push(dir.to_path_buf());
            return Ok(());
        }
        for entry in std::fs::read_dir(dir)? {
            let p = entry?.path();
            let other = p
                .file_name()
                .is_some_and(|n| n == "calibration" || n == "models");
            if depth < 3 && !other && p.is_dir() {
                walk(&p, depth + 1, out)?;
            }
        }
        Ok(())
    }
    let mut out = vec![];
    walk(path, 0, &mut out).map_err(|e| Error::file(path, format!("cannot list: {e}")))?;
    out.sort();
    if out.is_empty() {
        return Err(Error::file(
            path,
            "no DexYCB sequences in it (expected <root>/<date>-subject-NN/<YYYYMMDD_HHMMSS>/meta.yml)",
        ));
    }
    Ok(out)
}
