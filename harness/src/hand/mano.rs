//! `hand.model = "mano"`: the user's MANO model, read from the original pickle
//! (`MANO_RIGHT.pkl`, `MANO_LEFT.pkl` in the MANO folder) or from the `.npz` conversion
//! that smplx/manopth users make, which is preferred when both are there. Poses are 45
//! axis-angle articulation values (PCA coefficients are not accepted, so
//! `hands_components` is not read).

use std::path::Path;
use std::sync::Arc;

use super::kinematics::{RestJoints, Rig, N_JOINTS, N_POSE, N_POSE_FEATURES};
use super::skinned::{SkinnedHand, NO_ZONE};
use super::{HandContext, HandMesh, HandModel};
use crate::error::{Error, Result};
use crate::grasp::HandSpec;

mod pickle;

/// Vertices of the MANO topology; the index facts below need it.
pub const N_VERTICES: usize = 778;

/// MANO's parents (shared/reference/mano_indices.json `parents_16`).
pub(super) const PARENTS: [Option<usize>; N_JOINTS] = [
    None,
    Some(0),
    Some(1),
    Some(2),
    Some(0),
    Some(4),
    Some(5),
    Some(0),
    Some(7),
    Some(8),
    Some(0),
    Some(10),
    Some(11),
    Some(0),
    Some(13),
    Some(14),
];

/// The right hand's wrist boundary loop as HALO's evaluation code seals it (its `seal`:
/// a centre vertex and a fan), for the `halo` protocol.
pub const HALO_SEAL_RING: [u32; 16] = [
    108, 79, 78, 121, 214, 215, 279, 239, 234, 92, 38, 122, 118, 117, 119, 120,
];

/// Faces that close the right hand's wrist (`wrist_cap_faces_right`): what the closed
/// faces add to MANO's 1538.
pub const WRIST_CAP_RIGHT: [[u32; 3]; 14] = [
    [92, 38, 122],
    [234, 92, 122],
    [239, 234, 122],
    [279, 239, 122],
    [215, 279, 122],
    [215, 122, 118],
    [215, 118, 117],
    [215, 117, 119],
    [215, 119, 120],
    [215, 120, 108],
    [215, 108, 79],
    [215, 79, 78],
    [215, 78, 121],
    [214, 215, 121],
];

/// Fingertip vertices (thumb, index, middle, ring, pinky) as manopth takes them; it
/// uses 445 for the left hand's middle tip.
pub const TIPS_RIGHT: [usize; 5] = [745, 317, 444, 556, 673];
/// The left hand's fingertip vertices, same order.
pub const TIPS_LEFT: [usize; 5] = [745, 317, 445, 556, 673];

/// ObMan's six contact zones (`contact_zones`): palm, index, middle, ring, pinky, thumb.
const ZONES: [&[u16]; 6] = [
    &[
        73, 96, 97, 98, 99, 243, 244, 595, 596, 604, 607, 769, 770, 771, 772, 774, 775, 776, 777,
    ],
    &[
        317, 318, 319, 320, 323, 324, 325, 326, 327, 328, 329, 330, 332, 333, 337, 338, 339, 342,
        343, 347, 348, 349, 350, 351, 352, 353, 354, 355,
    ],
    &[
        429, 433, 434, 435, 436, 437, 438, 439, 440, 442, 443, 444, 455, 461, 462, 463, 465, 466,
        467,
    ],
    &[547, 548, 550, 553, 566, 573, 578],
    &[
        657, 661, 662, 664, 665, 666, 667, 670, 671, 672, 677, 678, 682, 683, 684, 686, 687, 688,
        689, 690, 691, 692, 693, 694, 695,
    ],
    &[
        737, 739, 740, 741, 743, 753, 754, 755, 756, 760, 761, 762, 763, 764, 766, 767, 768,
    ],
];

/// Each MANO vertex's zone, or [`NO_ZONE`].
fn zone_labels() -> Arc<[u8]> {
    let mut labels = vec![NO_ZONE; N_VERTICES];
    for (zone, vertices) in ZONES.iter().enumerate() {
        for &v in *vertices {
            labels[v as usize] = zone as u8;
        }
    }
    labels.into()
}

/// Which hand: MANO's right or left model (the open hand's left is its right mirrored in x).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The right hand (`hand.side` absent or `right`).
    Right,
    /// The left hand (`hand.side = "left"`).
    Left,
}

impl Side {
    /// Reads a record's `hand.side`; absent means right.
    pub fn parse(side: Option<&str>) -> Result<Side> {
        match side.unwrap_or("right") {
            "right" => Ok(Side::Right),
            "left" => Ok(Side::Left),
            s => Err(Error::input(format!(
                "hand.side `{s}` is not `right` or `left`"
            ))),
        }
    }

    /// The MANO file's name without its extension (`MANO_RIGHT`, `MANO_LEFT`).
    pub fn file_stem(self) -> &'static str {
        match self {
            Side::Right => "MANO_RIGHT",
            Side::Left => "MANO_LEFT",
        }
    }
}

/// Loads `MANO_RIGHT` or `MANO_LEFT` from the MANO folder: the `.npz` if there is one,
/// else the `.pkl`.
pub fn load(dir: &Path, side: Side) -> Result<SkinnedHand> {
    if !dir.is_dir() {
        return Err(Error::file(
            dir,
            "MANO folder not found (--mano-dir / GRASPBENCH_MANO_DIR)",
        ));
    }
    let stem = side.file_stem();
    let found = ["npz", "pkl"]
        .map(|ext| dir.join(format!("{stem}.{ext}")))
        .into_iter()
        .find(|p| p.exists());
    match found {
            Some(path) => read(&path, side),
            None => Err(Error::file(
                dir,
                format!("not found: the MANO folder needs {stem}.pkl (as MANO ships it) or its {stem}.npz conversion"),
            )),
        }
}

/// Reads and checks one `.pkl` or `.npz` file.
pub fn read(path: &Path, side: Side) -> Result<SkinnedHand> {
    if path.extension().is_some_and(|e| e == "pkl") {
        let mut arrays = pickle::read(path, &ARRAYS)?;
        return check(path, side, |name| Ok(arrays.remove(name)));
    }
    let mut arrays = std::collections::BTreeMap::new();
    for (name, value) in crate::io::npz::read_named(path, &ARRAYS)? {
        let a =
            pickle::array(&value).map_err(|e| Error::file(path, format!("array `{name}` {e}")))?;
        arrays.insert(name, a);
    }
    check(path, side, |name| Ok(arrays.remove(name)))
}

/// Builds the model from the arrays `source` gives by name, whichever file they came
/// from, checking their shapes and values.
fn check(
    path: &Path,
    side: Side,
    mut source: impl FnMut(&str) -> Result<Option<Array>>,
) -> Result<SkinnedHand> {
    let mut get = |name: &str, required: bool| -> Result<Option<Array>> {
        match source(name)? {
            None if required => Err(Error::file(path, format!("array `{name}` is missing"))),
            a => Ok(a),
        }
    };
    let bad = |name: &str, want: &str, a: &Array| {
        Error::file(
            path,
            format!("array `{name}` has shape {:?}, expected {want}", a.shape),
        )
    };
    let v = N_VERTICES as u64;
    let j = N_JOINTS as u64;
    let arrays = (
        get("v_template", true)?.unwrap(),
        get("shapedirs", false)?,
        get("posedirs", false)?,
        get("J_regressor", true)?.unwrap(),
        get("weights", true)?.unwrap(),
        get("kintree_table", true)?.unwrap(),
        get("f", true)?.unwrap(),
        get("hands_mean", true)?.unwrap(),
        get("hands_components", false)?,
    );
    let (v_template, shapedirs, posedirs, j_regressor, weights, kintree, f, mean, components) =
        arrays;
    if v_template.shape != [v, 3] {
        return Err(bad("v_template", "(778, 3)", &v_template));
    }
    let (shapedirs, n_betas) = match shapedirs {
        Some(s) if s.shape.len() == 3 && s.shape[..2] == [v, 3] => {
            let k = s.shape[2] as usize;
            (s.values, k)
        }
        Some(s) => return Err(bad("shapedirs", "(778, 3, K)", &s)),
        None => (Vec::new(), 0),
    };
    let posedirs = match posedirs {
        Some(p) if p.shape == [v, 3, N_POSE_FEATURES as u64] => p.values,
        Some(p) => return Err(bad("posedirs", "(778, 3, 135)", &p)),
        None => Vec::new(),
    };
    if j_regressor.shape != [j, v] {
        return Err(bad(
            "J_regressor",
            "(16, 778), dense (convert a sparse one with .todense())",
            &j_regressor,
        ));
    }
    if weights.shape != [v, j] {
        return Err(bad("weights", "(778, 16)", &weights));
    }
    if kintree.shape != [2, j] {
        return Err(bad("kintree_table", "(2, 16)", &kintree));
    }
    // Row 0 holds the parents; the root's is -1 or 2^32 - 1, so only the others count.
    let parents_ok = PARENTS
        .iter()
        .zip(&kintree.values[..N_JOINTS])
        .all(|(want, got)| want.is_none_or(|p| p as f64 == *got));
    if !parents_ok {
        return Err(Error::file(
            path,
            format!(
                "array `kintree_table` has parents {:?}, not MANO's joint layout",
                &kintree.values[..N_JOINTS]
            ),
        ));
    }
    if f.shape.len() != 2 || f.shape[1] != 3 {
        return Err(bad("f", "(F, 3)", &f));
    }
    let faces = f
        .values
        .chunks_exact(3)
        .map(|t| {
            let idx = [t[0] as u32, t[1] as u32, t[2] as u32];
            let valid = t
                .iter()
                .all(|x| x.fract() == 0.0 && *x >= 0.0 && *x < v as f64);
            valid.then_some(idx).ok_or_else(|| {
                Error::file(path, format!("array `f` has a face {t:?} outside 0..778"))
            })
        })
        .collect::<Result<Vec<_>>>()?;
    if mean.values.len() != N_POSE - 3 {
        return Err(bad("hands_mean", "(45,)", &mean));
    }
    let mut hands_mean = [0.0; N_POSE - 3];
    hands_mean.copy_from_slice(&mean.values);
    // MANO ships all 45 components; a model may keep fewer rows, never other columns.
    let pca_components = match components {
        Some(c) if c.values.iter().any(|x| !x.is_finite()) => {
            return Err(Error::file(
                path,
                "array `hands_components` has a NaN or infinite value",
            ))
        }
        Some(c) if c.shape.len() == 2 && c.shape[1] == 45 && c.shape[0] <= 45 => Some(
            c.values
                .chunks_exact(45)
                .map(|row| std::array::from_fn(|j| row[j]))
                .collect::<Arc<[[f64; 45]]>>(),
        ),
        Some(c) => return Err(bad("hands_components", "(45, 45)", &c)),
        None => None,
    };
    let all = [
        ("v_template", &v_template.values),
        ("shapedirs", &shapedirs),
        ("posedirs", &posedirs),
        ("J_regressor", &j_regressor.values),
        ("weights", &weights.values),
        ("hands_mean", &mean.values),
    ];
    if let Some((name, _)) = all.iter().find(|(_, a)| a.iter().any(|x| !x.is_finite())) {
        return Err(Error::file(
            path,
            format!("array `{name}` has a NaN or infinite value"),
        ));
    }
    let mut closed_faces = faces.clone();
    closed_faces.extend(WRIST_CAP_RIGHT.iter().map(|&[a, b, c]| match side {
        Side::Right => [a, b, c],
        Side::Left => [c, b, a],
    }));
    Ok(SkinnedHand {
        side,
        bone_of_vertex: super::skinned::bones_of_vertices(&weights.values),
        rig: Rig {
            v_template: v_template
                .values
                .chunks_exact(3)
                .map(|p| [p[0], p[1], p[2]])
                .collect(),
            shapedirs,
            n_betas,
            posedirs,
            joints: RestJoints::Regressed(j_regressor.values),
            weights: weights.values.into(),
            parents: PARENTS,
        },
        open_faces: faces.into(),
        closed_faces: closed_faces.into(),
        seal_ring: Some(match side {
            Side::Right => HALO_SEAL_RING.iter().copied().collect(),
            Side::Left => HALO_SEAL_RING.iter().rev().copied().collect(),
        }),
        mean_pose: hands_mean,
        pca_components,
        fingertips: match side {
            Side::Right => TIPS_RIGHT,
            Side::Left => TIPS_LEFT,
        },
        contact_zones: zone_labels(),
    })
}

/// `hand.model = "mano"`: the model comes from the run's MANO folder, read once.
pub struct Mano;

impl HandModel for Mano {
    fn name(&self) -> &'static str {
        "mano"
    }

    fn build(&self, spec: &HandSpec, ctx: &HandContext) -> Result<HandMesh> {
        let model = ctx.mano(Side::parse(spec.side.as_deref())?)?;
        match &spec.v_template {
            None => model.build(spec),
            Some(rel) => model.build_with_template(spec, &ctx.v_template(rel, N_VERTICES)?),
        }
    }
}

/// The arrays the model is built from.
const ARRAYS: [&str; 9] = [
    "v_template",
    "shapedirs",
    "posedirs",
    "J_regressor",
    "weights",
    "kintree_table",
    "f",
    "hands_mean",
    "hands_components",
];

/// A numeric array in C order, as f64.
struct Array {
    shape: Vec<u64>,
    values: Vec<f64>,
}

/// Where `ctx` finds a side's model: the MANO folder, or why there is none.
pub(super) fn load_for(dir: Option<&Path>, side: Side) -> Result<SkinnedHand> {
    let dir = dir.ok_or_else(|| {
        Error::input(format!(
            "hand.model `mano` needs the MANO model: pass --mano-dir DIR or set GRASPBENCH_MANO_DIR to the folder with {}.pkl (or .npz)",
            side.file_stem()
        ))
    })?;
    load(dir, side)
}
