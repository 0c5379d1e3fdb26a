//! Hands to look at (`graspbench hand export`): MANO's named poses, kept here as data,
//! or the hand of one grasp record.
//!
//! The named poses, as a record's `hand` (`model = "mano"`, zero `global_orient`):
//! - `flat`: all 45 articulation values zero, `flat_hand_mean = true`: the template.
//! - `mean`: zero `hand_pose`, `flat_hand_mean = false`: MANO's own `hands_mean`.
//! - `fist`: [`FIST_DEGREES`] added to `flat`, each joint flexed about `+z`, the axis
//!   of finger flexion in the right hand's rest frame (fingers along `-x`, palm facing
//!   `-y`); the left hand's frame is the right's mirrored in `x`, so its axis-angle
//!   values are mirrored too (`(x, y, z) -> (x, -y, -z)`).

use std::path::Path;

use super::kinematics::N_POSE;
use super::mano::Side;
use crate::error::{Error, Result};
use crate::grasp::{GraspReader, HandSpec};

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

/// `fist` as 45 axis-angle values (15 joints x 3) for `side`.
pub fn fist(side: Side) -> [f64; N_POSE - 3] {
    let mirror = match side {
        Side::Right => 1.0,
        Side::Left => -1.0,
    };
    let mut pose = [0.0; N_POSE - 3];
    for (joint, deg) in FIST_DEGREES.iter().flatten().enumerate() {
        pose[3 * joint + 2] = mirror * deg.to_radians();
    }
    pose
}

/// The named pose as a MANO hand of `side`, or `None` for a name not in [`NAMES`].
pub fn named(name: &str, side: Side) -> Option<HandSpec> {
    let (hand_pose, flat_hand_mean) = match name {
        "flat" => ([0.0; N_POSE - 3], true),
        "mean" => ([0.0; N_POSE - 3], false),
        "fist" => (fist(side), true),
        _ => return None,
    };
    Some(HandSpec {
        model: "mano".into(),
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
            let spec = named(name, Side::Left).unwrap();
            assert_eq!(spec.model, "mano");
            assert_eq!(spec.side.as_deref(), Some("left"));
            assert_eq!(spec.hand_pose.map(|p| p.len()), Some(45));
        }
        assert!(named("open", Side::Right).is_none());
    }
}
