//! Hands to look at (`graspbench hand export`): named poses of a MANO-layout hand
//! (`mano` or `open`), kept here as data, or the hand of one grasp record.
//!
//! The named poses, as a record's `hand` (zero `global_orient`):
//! - `flat`: all 45 articulation values zero, `flat_hand_mean = true`: the template.
//! - `mean`: zero `hand_pose`, `flat_hand_mean = false`: the model's mean pose (MANO's
//!   `hands_mean`; the open hand's relaxed pose).
//! - `fist`: [`FIST_DEGREES`] added to `flat`, each joint flexed about its
//!   [`flexion_axes`] on MANO's mean rest skeleton (the open hand's); the left hand's
//!   skeleton is the right's mirrored in `x`, so its axes come out mirrored as
//!   axis-angle values mirror (`(x, y, z) -> (x, -y, -z)`).

use std::path::Path;

use super::kinematics::{RestJoints, N_JOINTS, N_POSE};
use super::mano::Side;
use super::open;
use crate::error::{Error, Result};
use crate::grasp::{GraspReader, HandSpec};
use crate::mesh::{cross, norm, scale, sub, Vec3};

/// The names [`named`] knows.
pub const NAMES: [&str; 3] = ["flat", "mean", "fist"];

/// `fist`'s flexion in degrees of each finger's three joints, base to tip, in MANO's
/// joint order (index, middle, pinky, ring, thumb). The thumb curls less: it folds
/// over the fingers rather than into the palm.
pub const FIST_DEGREES: [[f64; 3]; 5] = [
    [70.0, 80.0, 60.0],
    [70.0, 80.0, 60.0],
    [70.0, 80.0, 60.0],
    [70.0, 80.0, 60.0],
    [20.0, 30.0, 30.0],
];

/// Each articulated joint's flexion axis (joints 1..15): its bone (to its child; a
/// finger's last bone takes its parent's) crossed with the palm normal `-y`, so that a
/// positive angle curls the finger toward the palm. scripts/open-hand/convert.py
/// computes the open hand's relaxed pose with the same axes.
pub fn flexion_axes(
    joints: &[Vec3; N_JOINTS],
    parents: &[Option<usize>; N_JOINTS],
) -> [Vec3; N_JOINTS - 1] {
    let child = |j: usize| (0..N_JOINTS).find(|&c| parents[c] == Some(j));
    std::array::from_fn(|k| {
        let j = k + 1;
        let (a, b) = match child(j) {
            Some(c) => (j, c),
            None => (parents[j].expect("a finger joint has a parent"), j),
        };
        let axis = cross(sub(joints[b], joints[a]), [0.0, -1.0, 0.0]);
        scale(axis, 1.0 / norm(axis))
    })
}

/// `fist` as 45 axis-angle values (15 joints x 3) for `side`.
pub fn fist(side: Side) -> [f64; N_POSE - 3] {
    let rig = &open::hand(side).rig;
    let RestJoints::Fixed(joints) = &rig.joints else {
        unreachable!("the open hand's joints are fixed")
    };
    let axes = flexion_axes(joints, &rig.parents);
    let mut pose = [0.0; N_POSE - 3];
    for (k, deg) in FIST_DEGREES.iter().flatten().enumerate() {
        pose[3 * k..3 * k + 3].copy_from_slice(&scale(axes[k], deg.to_radians()));
    }
    pose
}

/// The named pose as a hand of `model` (`mano` or `open`) and `side`, or `None` for a
/// name not in [`NAMES`].
pub fn named(name: &str, model: &str, side: Side) -> Option<HandSpec> {
    let (hand_pose, flat_hand_mean) = match name {
        "flat" => ([0.0; N_POSE - 3], true),
        "mean" => ([0.0; N_POSE - 3], false),
        "fist" => (fist(side), true),
        _ => return None,
    };
    Some(HandSpec {
        model: model.into(),
        side: Some(side_name(side).into()),
        hand_pose: Some(hand_pose.to_vec()),
        flat_hand_mean: Some(flat_hand_mean),
        ..HandSpec::default()
    })
}

fn side_name(side: Side) -> &'static str {
    match side {
        Side::Right => "right",
        Side::Left => "left",
    }
}

/// The hand of the record `id` in a grasp file, or of its first record; a bad line met
/// before it is an error, since the record asked for may be the one that is broken.
pub fn record_hand(path: &Path, id: Option<&str>) -> Result<HandSpec> {
    for line in GraspReader::open(path)? {
        let line = line?;
        let record = line.record.map_err(|e| Error::line(path, line.line, e))?;
        if id.is_none_or(|id| record.id == id) {
            return Ok(record.hand);
        }
    }
    Err(Error::file(
        path,
        match id {
            Some(id) => format!("no grasp record has id `{id}`"),
            None => "no grasp records".into(),
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fist_is_45_finite_angles_within_pi() {
        for side in [Side::Right, Side::Left] {
            let pose = fist(side);
            assert_eq!(pose.len(), 45);
            assert!(pose
                .iter()
                .all(|a| a.is_finite() && a.abs() <= std::f64::consts::PI));
            assert!(pose.iter().any(|a| *a != 0.0));
        }
    }

    #[test]
    fn named_poses_are_mano_hands() {
        for name in NAMES {
            let spec = named(name, "mano", Side::Left).unwrap();
            assert_eq!(spec.model, "mano");
            assert_eq!(spec.side.as_deref(), Some("left"));
            assert_eq!(spec.hand_pose.map(|p| p.len()), Some(45));
        }
        assert!(named("open", "mano", Side::Right).is_none());
    }
}
