//! What the dataset adapters need from the user's MANO model, and the one frame change
//! they all make. Sources store hands in ways graspbench's records do not (PCA
//! coefficients, a translation of the root joint, another frame); converting exactly
//! needs MANO's own arrays (`hands_components`, `hands_mean`, the shaped rest root
//! joint), which are licensed and so are read from the user's MANO folder at import.

use std::path::Path;
use std::sync::Arc;

use harness::hand::kinematics::{pose_rig, N_POSE};
use harness::hand::skinned::SkinnedHand;
use harness::mesh::Vec3;
use harness::Pose;
use harness::Side;
use harness::{Error, Result};

/// The MANO model of `side` from `$GRASPBENCH_MANO_DIR`; `purpose` says in the error why
/// the source needs it.
pub fn model_from_env(side: Side, purpose: &str) -> Result<Arc<SkinnedHand>> {
    let dir = std::env::var_os("GRASPBENCH_MANO_DIR").ok_or_else(|| {
        Error::input(format!(
            "{purpose}: set GRASPBENCH_MANO_DIR to the folder with {}.pkl (or its .npz conversion)",
            side.file_stem()
        ))
    })?;
    harness::hand::mano::load(Path::new(&dir), side).map(Arc::new)
}

/// `c @ hands_components`: PCA coefficients (up to 45) to 45 axis-angle values, without
/// the mean.
pub fn pca_to_axis_angle(
    hand: &SkinnedHand,
    coefficients: &[f64],
) -> std::result::Result<Vec<f64>, String> {
    let components = hand.pca_components.as_deref().ok_or(
        "the MANO model has no `hands_components` (MANO_*.pkl ships them; keep them in an .npz conversion)",
    )?;
    if coefficients.len() > components.len() {
        return Err(format!(
            "{} PCA coefficients, but the MANO model has {} components",
            coefficients.len(),
            components.len()
        ));
    }
    let mut out = vec![0.0; 45];
    for (c, row) in coefficients.iter().zip(components) {
        for (o, r) in out.iter_mut().zip(row) {
            *o += c * r;
        }
    }
    Ok(out)
}

/// The shaped rest root joint `J0(betas)`: the pivot of MANO's global rotation, which
/// does not move with the pose (metres).
pub fn rest_root(hand: &SkinnedHand, betas: &[f64]) -> Vec3 {
    let betas = &betas[..betas.len().min(hand.rig.n_betas)];
    pose_rig(&hand.rig, &[0.0; N_POSE], betas, [0.0; 3]).joints[0]
}

/// A MANO hand (`global_orient`, `transl`, rest root `root`) after the rigid map
/// `p -> rotation p + translation`. MANO rotates about the root, `v = R_g (x - J0) + J0 +
/// transl`, so the new hand has `R' = rotation R_g` and `transl' = rotation (J0 + transl)
/// + translation - J0`; the articulation is unchanged.
pub fn move_hand(
    global_orient: Vec3,
    transl: Vec3,
    root: Vec3,
    rotation: &[[f64; 3]; 3],
    translation: Vec3,
) -> (Vec3, Vec3) {
    let moved = Pose {
        rotation: *rotation,
        translation,
    };
    let r = harness::mat3::mul(rotation, &Pose::rotation_from_axis_angle(global_orient));
    let p = moved.apply([
        root[0] + transl[0],
        root[1] + transl[1],
        root[2] + transl[2],
    ]);
    (
        Pose::axis_angle_from_rotation(&r),
        std::array::from_fn(|i| p[i] - root[i]),
    )
}
