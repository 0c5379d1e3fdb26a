//! The demo's grasps: the built-in open hand placed against each object, so that
//! `graspbench demo` needs no files and no MANO licence. The hand comes from -y, palm
//! facing +y (the legacy test's gravity pulls the object away from the palm), its palm
//! centre over the object's centre, its fingers along -x: across the z axis along which
//! the box, the can and the mug are longest, so that closing fingers wrap around them
//! (with the fingers along z they ran along the can and held 1 wrap of 5 under
//! `strict`, against 4). Four kinds, each a method in the tables:
//! - `wrap`: the flat hand lowered until its palm is 1.5 mm in, then each finger closed
//!   until it is 1.5 mm in (or fully closed);
//! - `deep`: the same at 8 mm;
//! - `touch`: the flat hand, its palm 1 mm short of the surface;
//! - `miss`: the flat hand, its palm 2 cm short.
//!
//! Depths are signed distances to the object's surface (sign by the winding number),
//! found by bisection, so the scores' penetration depth checks the placement.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::grasp::HandSpec;
use crate::hand::kinematics::{RestJoints, N_POSE};
use crate::hand::mano::Side;
use crate::hand::skinned::SkinnedHand;
use crate::hand::{open, poses};
use crate::mesh::{Mesh, Vec3};
use crate::objects::ObjectSet;
use crate::placement::{bisect, dominated_by, mean, zone_vertices, SignedDistance as Field};

/// (method, whether the fingers close, depth of palm and closed fingers (m, negative =
/// gap))
const KINDS: &[(&str, bool, f64)] = &[
    ("wrap", true, 0.0015),
    ("deep", true, 0.008),
    ("touch", false, -0.001),
    ("miss", false, -0.02),
];

/// Full closure of a finger, degrees per joint (base to tip).
const CLOSED_DEGREES: [f64; 3] = [75.0, 90.0, 60.0];

/// Palm facing +y, fingers along -x: a half turn about (1, 0, -1) / sqrt(2) (a half
/// turn about x, then a quarter turn about y).
const GLOBAL_ORIENT: [f64; 3] = [
    std::f64::consts::PI * std::f64::consts::FRAC_1_SQRT_2,
    0.0,
    -std::f64::consts::PI * std::f64::consts::FRAC_1_SQRT_2,
];

/// Writes `dir/grasps.jsonl` (open-hand records) for every object of the set.
pub fn write_demo_grasps(objects: &ObjectSet, dir: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, e))?;
    let path = dir.join("grasps.jsonl");
    let mut out = String::new();
    for spec in &objects.objects {
        let mesh = spec.load()?;
        let field = Field::new(&mesh, &spec.id)?;
        for &(method, closing, depth) in KINDS {
            let hand = place(&field, &mesh, closing, depth);
            let rec = serde_json::json!({
                "schema": crate::grasp::GRASP_SCHEMA,
                "id": format!("{}/{method}", spec.id),
                "object": spec.id,
                "method": method,
                "hand": hand,
            });
            out.push_str(&rec.to_string());
            out.push('\n');
        }
    }
    let mut f = std::fs::File::create(&path).map_err(|e| Error::file(&path, e))?;
    f.write_all(out.as_bytes())
        .map_err(|e| Error::file(&path, e))?;
    Ok(path)
}

/// The open hand's record for one kind of grasp on one object.
fn place(field: &Field, mesh: &Mesh, closing: bool, depth: f64) -> HandSpec {
    let hand = open::hand(Side::Right);
    let mut spec = HandSpec {
        model: "open".into(),
        side: Some("right".into()),
        global_orient: Some(GLOBAL_ORIENT.to_vec()),
        hand_pose: Some(vec![0.0; N_POSE - 3]),
        flat_hand_mean: Some(true),
        transl: Some(vec![0.0; 3]),
        ..HandSpec::default()
    };
    let posed = hand.build(&spec).expect("a valid open-hand pose").vertices;
    let palm_zone: Vec<usize> = zone_vertices(hand, "palm");
    let palm: Vec<usize> = dominated_by(hand, &[0]);
    let centre = mean(&palm_zone.iter().map(|&i| posed[i]).collect::<Vec<_>>());
    let b = mesh.aabb();
    let target: Vec3 = [0, 1, 2].map(|k| 0.5 * (b.min[k] + b.max[k]));
    // Lower the hand along +y until the palm is `depth` in.
    let (dx, dz) = (target[0] - centre[0], target[2] - centre[2]);
    let lowered = |y: f64| -> f64 {
        let p: Vec<Vec3> = posed
            .iter()
            .map(|v| [v[0] + dx, v[1] + y, v[2] + dz])
            .collect();
        field.min_over(&p, &palm)
    };
    let far = target[1] - centre[1] - 0.5;
    let y = bisect(far, target[1] - centre[1], |y| lowered(y) > -depth);
    spec.transl = Some(vec![dx, y, dz]);
    if closing {
        close_fingers(field, hand, &mut spec, depth);
    }
    spec
}

/// Closes each finger (its three joints together, about their flexion axes) as far as
/// it goes before it is `depth` in.
fn close_fingers(field: &Field, hand: &SkinnedHand, spec: &mut HandSpec, depth: f64) {
    let RestJoints::Fixed(joints) = &hand.rig.joints else {
        unreachable!("the open hand's joints are fixed")
    };
    let axes = poses::flexion_axes(joints, &hand.rig.parents);
    // MANO's joint order: index, middle, pinky, ring, thumb; three joints each.
    for finger in 0..5 {
        let chain = [1, 2, 3].map(|k| 3 * finger + k);
        let vertices = dominated_by(hand, &chain);
        let with = |s: f64, spec: &HandSpec| -> HandSpec {
            let mut spec = spec.clone();
            let pose = spec.hand_pose.as_mut().unwrap();
            for (k, &j) in chain.iter().enumerate() {
                let angle = s * CLOSED_DEGREES[k].to_radians();
                for c in 0..3 {
                    pose[3 * (j - 1) + c] = angle * axes[j - 1][c];
                }
            }
            spec
        };
        let ok = |s: f64| {
            let posed = hand.build(&with(s, spec)).expect("a valid open-hand pose");
            field.min_over(&posed.vertices, &vertices) > -depth
        };
        // Step until the finger is too deep, then bisect the last step.
        let mut s = 0.0;
        while s < 1.0 && ok(s + 0.1) {
            s += 0.1;
        }
        let s = if s >= 1.0 {
            1.0
        } else {
            bisect(s, s + 0.1, ok)
        };
        *spec = with(s, spec);
    }
}
