//! `strict`'s articulated hand, built from a parametric hand's posed skeleton: the palm
//! and 15 finger links (three per finger) for the `sim` crate, with each joint's human
//! range, torque cap, pregrasp and squeeze target.
//!
//! - **Links**: each vertex belongs to the joint with its largest skinning weight, and
//!   also to any finger joint that moves it by at least [`SHARED_WEIGHT`]; a link's shape
//!   is the convex hull of its posed vertices; the palm (joint 0's vertices), which is
//!   fixed, keeps its own triangles.
//! - **Axes**: each finger joint turns about flexion, spread and twist axes: twist along
//!   the bone at rest, flexion the bone crossed with the rest palm normal (so a positive
//!   angle curls toward the palm, as [`poses::flexion_axes`]), spread completing the
//!   frame; at the grasp they are the rest axes turned by the parent's rotation. A joint's
//!   angles are its axis-angle pose projected on those rest axes (exact for a turn about
//!   one axis, a first-order reading otherwise).
//! - **Pregrasp**: each finger's flexion angles scaled toward 0 (the flat hand) in steps
//!   of [`OPEN_STEP`] until each of its links is [`CLEARANCE_M`] clear of the object, or
//!   as clear as it is in the flat pose (a proximal link next to a palm in contact never
//!   clears); the squeeze target is BODex's `q_g + (q_g - q_p)` scaled by
//!   [`SQUEEZE_FRACTION`]: a further flexion by a share of what the opening took.

use crate::hand::kinematics::N_JOINTS;
use crate::hand::{poses, HandMesh, Skeleton};
use crate::mat3::Mat3;
use crate::mesh::{add, cross, dot, norm, scale, sub, Vec3};
use crate::placement::mean;
use crate::pose::Pose;

/// What shapes the articulated hand beyond the hand model.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ArticulationParams {
    /// A finger link is clear of the object when every vertex is this far from it (m).
    pub clearance_m: f64,
    /// Scales every torque cap (1 for `strict`).
    pub torque_scale: f64,
    /// The squeeze target is `q_g + f (q_g - q_p)`: BODex's rule is f = 1.
    pub squeeze_fraction: f64,
    /// Every finger's middle and end joints (the thumb's MCP and IP too) are hinges about
    /// flexion, as anatomy has them, instead of MANO's ball joints; the bases stay balls.
    pub hinges: bool,
    /// When set, the squeeze is sized by force instead: the finger contacts press with
    /// this total normal force (N), shared so that the pushes cancel on the object
    /// ([`crate::grip::balanced_forces`]), each joint's target offset the torque that
    /// takes over the position control's stiffness (the second field, N m/rad).
    pub balanced_force: Option<(f64, f64)>,
    /// The friction coefficient the balanced squeeze may use (0: normal pushes only).
    pub balance_friction: f64,
}

impl ArticulationParams {
    /// The parameters `strict` runs with: 1 cm clearance, full torques, 0.3 squeeze, hinges.
    pub fn strict() -> Self {
        Self {
            clearance_m: CLEARANCE_M,
            torque_scale: 1.0,
            squeeze_fraction: SQUEEZE_FRACTION,
            hinges: true,
            balanced_force: None,
            balance_friction: 0.0,
        }
    }
}

/// `strict`'s pregrasp clearance (m).
pub const CLEARANCE_M: f64 = 0.01;
/// `strict`'s squeeze, a fraction of BODex's: on the HO3D objects' `heuristic` grasps
/// the full squeeze (1) pushed every object out of the hand, 0.3 held 3 of 30
/// (docs/protocols.md, The articulated hand).
pub const SQUEEZE_FRACTION: f64 = 0.3;
/// A hand vertex this close to the object (m) is in contact, for the balanced squeeze.
pub const CONTACT_BAND_M: f64 = 0.005;
/// The palm's contacts are at most this many of its vertices in contact (every k-th).
const PALM_CONTACTS: usize = 16;

/// A link has come as far as it can when within this of its gap at the flat pose (m).
pub const GAP_TOLERANCE_M: f64 = 5e-4;
/// The pregrasp opens a finger by this fraction of its flexion per step.
pub const OPEN_STEP: f64 = 0.1;

/// MANO's joint order: index, middle, pinky, ring, thumb; three joints each.
const LINK_NAMES: [&str; N_JOINTS] = [
    "palm", "index1", "index2", "index3", "middle1", "middle2", "middle3", "pinky1", "pinky2",
    "pinky3", "ring1", "ring2", "ring3", "thumb1", "thumb2", "thumb3",
];
/// A vertex also belongs to a finger link whose joint moves it with at least this
/// weight: the open hand's thumb base (joint 13) has the largest weight at no vertex,
/// though it moves 33 thenar vertices by 15-21%.
pub const SHARED_WEIGHT: f64 = 0.15;
/// The tip (in [`HandMesh::fingertips`], thumb to pinky) each MANO finger ends at.
const TIP_OF_FINGER: [usize; 5] = [1, 2, 4, 3, 0];

/// Human range of motion (degrees) of flexion, spread and twist, per joint of a finger
/// (base to tip) and of the thumb: flexion after Hume et al. 1990 (MCP 0-100, PIP 0-105,
/// DIP 0-85 in daily use) with room for hyperextension; spread and twist, which fingers
/// barely have, small; the thumb's base, which these axes describe poorly, wide.
pub const FINGER_RANGE_DEG: [[[f64; 2]; 3]; 3] = [
    [[-20.0, 100.0], [-25.0, 25.0], [-15.0, 15.0]],
    [[-5.0, 110.0], [-10.0, 10.0], [-10.0, 10.0]],
    [[-10.0, 90.0], [-10.0, 10.0], [-10.0, 10.0]],
];
/// See [`FINGER_RANGE_DEG`].
pub const THUMB_RANGE_DEG: [[[f64; 2]; 3]; 3] = [
    [[-30.0, 80.0], [-45.0, 45.0], [-45.0, 45.0]],
    [[-15.0, 80.0], [-20.0, 20.0], [-20.0, 20.0]],
    [[-20.0, 90.0], [-10.0, 10.0], [-10.0, 10.0]],
];
/// Largest flexion torque (N m) per joint, base to tip, of a finger and of the thumb:
/// about a third of maximal voluntary strength (a 30-40 N index tip force at a 9 cm
/// lever is ~3 N m at the MCP), the share everyday grips use. Spread and twist get half.
pub const FINGER_TORQUE_NM: [f64; 3] = [1.0, 0.6, 0.3];
/// See [`FINGER_TORQUE_NM`].
pub const THUMB_TORQUE_NM: [f64; 3] = [1.5, 1.0, 0.5];
/// Spread and twist torques are this fraction of the flexion torque.
const OFF_AXIS_TORQUE: f64 = 0.5;

/// The articulated hand of one grasp, and what building it had to change.
#[derive(Clone, Debug)]
pub struct Articulation {
    /// The palm, then the 15 finger links in MANO's joint order, for `sim::ArticulatedHand`.
    pub links: Vec<sim::LinkSpec>,
    /// Joints whose grasp pose is outside the human range, by name: they start where the
    /// grasp puts them and are not driven farther out.
    pub clamped: Vec<String>,
    /// Per finger (MANO order), the fraction of its flexion the pregrasp opened.
    pub opened: [f64; 5],
    /// Per joint (0, the palm: zeros), the grasp's flexion, spread and twist (rad).
    pub angles: [[f64; 3]; N_JOINTS],
    /// With a balanced squeeze, the net wrench its pushes leave on the object, as a share
    /// of their total ([`crate::grip::balanced_forces`]; `None` without contacts).
    pub balance_residual: Option<f64>,
}

/// Builds the articulated hand of a posed parametric hand (`None` for a mesh hand).
/// `gap(points, cap)` is the distance of grasp-frame points from the object, at most
/// `cap` (0 when one is inside).
pub fn articulate(
    hand: &HandMesh,
    gap: &dyn Fn(&[Vec3], f64) -> f64,
    near: &dyn Fn(Vec3, f64) -> Option<(f64, Vec3)>,
    params: &ArticulationParams,
) -> Option<Articulation> {
    let sk = hand.skeleton.as_deref()?;
    let tips = hand.fingertips?;
    let member_ids: Vec<Vec<usize>> = (0..N_JOINTS)
        .map(|j| {
            (0..hand.vertices.len())
                .filter(|&i| {
                    usize::from(sk.bone_of_vertex[i]) == j
                        || j > 0 && sk.weights[i * N_JOINTS + j] >= SHARED_WEIGHT
                })
                .collect()
        })
        .collect();
    let members: Vec<Vec<Vec3>> = member_ids
        .iter()
        .map(|ids| ids.iter().map(|&i| hand.vertices[i]).collect())
        .collect();
    let rest_flexion = poses::flexion_axes(&sk.rest_joints, &sk.parents);
    let frames: Vec<Option<JointFrame>> = (0..N_JOINTS)
        .map(|j| (j > 0).then(|| joint_frame(sk, j, rest_flexion[j - 1])))
        .collect();

    // Per finger: open until clear, which sets each joint's squeeze.
    let mut opened = [0.0; 5];
    for (finger, open) in opened.iter_mut().enumerate() {
        let chain = [1, 2, 3].map(|k| 3 * finger + k);
        let posed_at = |t: f64| -> Vec<Vec3> {
            let mut moved = Vec::new();
            let mut motion: Vec<(Vec3, Vec3, f64)> = Vec::new();
            for &j in &chain {
                let f = frames[j].as_ref().expect("finger joints have frames");
                motion.push((f.origin, f.axes[0], -t * f.angles[0]));
                moved.extend(members[j].iter().map(|&p| turn_chain(&motion, p)));
            }
            moved
        };
        // A link near the palm may never clear: it only has to come as far as it can.
        let link_gaps = |t: f64| -> [f64; 3] {
            let moved = posed_at(t);
            let mut at = 0;
            chain.map(|j| {
                let n = members[j].len();
                let g = gap(&moved[at..at + n], params.clearance_m);
                at += n;
                g
            })
        };
        let flat = link_gaps(1.0);
        let mut t = 0.0;
        loop {
            let g = link_gaps(t);
            let done = (0..3).all(|k| g[k] >= flat[k].min(params.clearance_m) - GAP_TOLERANCE_M);
            if done || t >= 1.0 {
                break;
            }
            t = (t + OPEN_STEP).min(1.0);
        }
        *open = t;
    }

    let (by_force, balance_residual) = match params.balanced_force {
        Some((total, stiffness)) => {
            let (q, residual) = force_squeeze(&members, &frames, near, total, stiffness, params);
            (Some(q), residual)
        }
        None => (None, None),
    };

    let mut clamped = Vec::new();
    let mut links = Vec::with_capacity(N_JOINTS);
    for j in 0..N_JOINTS {
        let bone_end = match (1..N_JOINTS).find(|&c| sk.parents[c] == Some(j)) {
            Some(c) if j > 0 => sk.joints[c],
            _ if j == 0 => sk.joints[4],
            _ => hand.vertices[tips[TIP_OF_FINGER[(j - 1) / 3]]],
        };
        let joint = frames[j].as_ref().map(|f| {
            let finger = (j - 1) / 3;
            let segment = (j - 1) % 3;
            let range = if finger == 4 {
                THUMB_RANGE_DEG[segment]
            } else {
                FINGER_RANGE_DEG[segment]
            };
            let limits: [[f64; 2]; 3] = std::array::from_fn(|k| {
                let [lo, hi] = range[k].map(f64::to_radians);
                [(lo - f.angles[k]).min(0.0), (hi - f.angles[k]).max(0.0)]
            });
            if (0..3).any(|k| {
                limits[k][0] == 0.0 && f.angles[k] < range[k][0].to_radians()
                    || limits[k][1] == 0.0 && f.angles[k] > range[k][1].to_radians()
            }) {
                clamped.push(LINK_NAMES[j].to_string());
            }
            let squeeze = match &by_force {
                Some(q) => std::array::from_fn(|k| q[j][k].clamp(limits[k][0], limits[k][1])),
                None => [
                    (params.squeeze_fraction * opened[finger] * f.angles[0])
                        .clamp(limits[0][0], limits[0][1]),
                    0.0,
                    0.0,
                ],
            };
            sim::JointSpec {
                origin: f.origin,
                axes: f.axes,
                limits,
                squeeze,
                max_torque: max_torque(j, params),
                hinge: is_hinge(j, params),
            }
        });
        links.push(sim::LinkSpec {
            name: LINK_NAMES[j].to_string(),
            parent: sk.parents[j],
            points: members[j].clone(),
            faces: if j == 0 {
                palm_faces(hand, &member_ids[0])
            } else {
                vec![]
            },
            bone: [sk.joints[j], bone_end],
            joint,
        });
    }
    let angles = std::array::from_fn(|j| frames[j].as_ref().map_or([0.0; 3], |f| f.angles));
    Some(Articulation {
        links,
        clamped,
        opened,
        angles,
        balance_residual,
    })
}

/// Finger joint `j`'s torque caps (N m) about flexion, spread and twist.
fn max_torque(j: usize, params: &ArticulationParams) -> [f64; 3] {
    let segment = (j - 1) % 3;
    let table = if (j - 1) / 3 == 4 {
        THUMB_TORQUE_NM
    } else {
        FINGER_TORQUE_NM
    };
    let cap = table[segment] * params.torque_scale;
    [cap, cap * OFF_AXIS_TORQUE, cap * OFF_AXIS_TORQUE]
}

/// Whether finger joint `j` turns about flexion only.
fn is_hinge(j: usize, params: &ArticulationParams) -> bool {
    params.hinges && (j - 1) % 3 > 0
}

/// Per joint, the target offsets (rad) whose stiffness torque presses the hand's
/// contacts (vertices within [`CONTACT_BAND_M`]) with `total` N of balanced force
/// (a negative `total`: that fraction of the push at which a joint reaches its cap),
/// and the net wrench left ([`crate::grip::balanced_forces`]).
fn force_squeeze(
    members: &[Vec<Vec3>],
    frames: &[Option<JointFrame>],
    near: &dyn Fn(Vec3, f64) -> Option<(f64, Vec3)>,
    total: f64,
    stiffness: f64,
    params: &ArticulationParams,
) -> ([[f64; 3]; N_JOINTS], Option<f64>) {
    let mut contacts = Vec::new();
    for (link, points) in members.iter().enumerate() {
        let touching: Vec<(Vec3, Vec3)> = points
            .iter()
            .filter_map(|&p| near(p, CONTACT_BAND_M).map(|(_, n)| (p, n)))
            .collect();
        if touching.is_empty() {
            continue;
        }
        if link == 0 {
            let every = touching.len().div_ceil(PALM_CONTACTS);
            contacts.extend(touching.iter().step_by(every).map(|&(point, normal)| {
                crate::grip::Contact {
                    link,
                    point,
                    normal,
                }
            }));
        } else {
            let point = mean(&touching.iter().map(|t| t.0).collect::<Vec<_>>());
            let n = touching.iter().fold([0.0; 3], |s, t| add(s, t.1));
            if norm(n) > 1e-9 {
                contacts.push(crate::grip::Contact {
                    link,
                    point,
                    normal: scale(n, 1.0 / norm(n)),
                });
            }
        }
    }
    let mut out = [[0.0; 3]; N_JOINTS];
    if !contacts.iter().any(|c| c.link > 0) {
        return (out, None);
    }
    let centre = mean(&contacts.iter().map(|c| c.point).collect::<Vec<_>>());
    let (forces, residual) =
        crate::grip::balanced_forces(&contacts, centre, 0.05, params.balance_friction);
    // Per joint and axis, the torque of a unit total push.
    let mut torque = [[0.0; 3]; N_JOINTS];
    for (j, t) in torque.iter_mut().enumerate().skip(1) {
        let f = frames[j].as_ref().expect("finger joints have frames");
        let last = 3 * ((j - 1) / 3) + 3;
        for (c, l) in contacts.iter().zip(&forces) {
            if (j..=last).contains(&c.link) {
                for (k, tk) in t.iter_mut().enumerate() {
                    *tk += crate::grip::joint_torque(f.origin, f.axes[k], c.point, *l);
                }
            }
        }
    }
    // A negative total asks for that fraction of the push at which the first joint
    // reaches its torque cap.
    let total = if total >= 0.0 {
        total
    } else {
        let worst = (1..N_JOINTS)
            .flat_map(|j| {
                let caps = max_torque(j, params);
                let axes = if is_hinge(j, params) { 1 } else { 3 };
                (0..axes).map(move |k| torque[j][k].abs() / caps[k])
            })
            .fold(0.0, f64::max);
        if worst > 0.0 {
            -total / worst
        } else {
            0.0
        }
    };
    for (q, t) in out.iter_mut().zip(&torque) {
        *q = t.map(|x| x * total / stiffness);
    }
    (out, Some(residual))
}

/// The closed hand's faces whose three vertices are all the palm's, renumbered over
/// the palm's vertices: the fixed palm keeps its own surface, where a convex hull would
/// fill its hollow and push the object away at the first step.
fn palm_faces(hand: &HandMesh, palm: &[usize]) -> Vec<[u32; 3]> {
    let mut index = vec![u32::MAX; hand.vertices.len()];
    for (k, &i) in palm.iter().enumerate() {
        index[i] = k as u32;
    }
    hand.closed_faces
        .iter()
        .map(|f| f.map(|v| index[v as usize]))
        .filter(|f| f.iter().all(|&v| v != u32::MAX))
        .collect()
}

/// A joint's frame at the grasp and its angles in it.
struct JointFrame {
    origin: Vec3,
    /// Flexion, spread, twist (grasp frame).
    axes: [Vec3; 3],
    /// The grasp's flexion, spread and twist (rad).
    angles: [f64; 3],
}

fn joint_frame(sk: &Skeleton, j: usize, flexion: Vec3) -> JointFrame {
    let parent = sk.parents[j].expect("a finger joint has a parent");
    let bone = match (1..N_JOINTS).find(|&c| sk.parents[c] == Some(j)) {
        Some(c) => sub(sk.rest_joints[c], sk.rest_joints[j]),
        None => sub(sk.rest_joints[j], sk.rest_joints[parent]),
    };
    let twist = scale(bone, 1.0 / norm(bone));
    let spread = cross(twist, flexion);
    let rest = [flexion, spread, twist];
    let pose = [sk.pose[3 * j], sk.pose[3 * j + 1], sk.pose[3 * j + 2]];
    let r: &Mat3 = &sk.rotations[parent];
    let rotate = |v: Vec3| [0, 1, 2].map(|a| dot(r[a], v));
    JointFrame {
        origin: sk.joints[j],
        axes: rest.map(rotate),
        angles: rest.map(|a| dot(a, pose)),
    }
}

/// A point of a finger link moved by the chain's turns (origin, axis, angle), applied
/// from the last joint to the first: each joint turns what lies beyond it.
fn turn_chain(chain: &[(Vec3, Vec3, f64)], p: Vec3) -> Vec3 {
    chain.iter().rev().fold(p, |q, &(origin, axis, angle)| {
        let r = Pose::rotation_from_axis_angle(scale(axis, angle));
        let d = sub(q, origin);
        add(origin, [0, 1, 2].map(|a| dot(r[a], d)))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::HandSpec;
    use crate::hand::mano::Side;
    use crate::hand::{open, poses};

    fn posed(hand_pose: Vec<f64>) -> HandMesh {
        let spec = HandSpec {
            model: "open".into(),
            global_orient: Some(vec![0.3, -0.5, 1.0]),
            hand_pose: Some(hand_pose),
            flat_hand_mean: Some(true),
            transl: Some(vec![0.01, 0.02, -0.03]),
            ..HandSpec::default()
        };
        open::hand(Side::Right).build(&spec).unwrap()
    }

    /// `strict`'s articulation of a hand with no object near.
    fn far_from_everything(hand: &HandMesh) -> Articulation {
        articulate(
            hand,
            &|_, cap| cap,
            &|_, _| None,
            &ArticulationParams::strict(),
        )
        .unwrap()
    }

    #[test]
    fn the_fist_reads_back_as_its_flexion_degrees() {
        // `fist` turns each joint by FIST_DEGREES about its rest flexion axis only.
        let hand = posed(poses::fist(Side::Right).to_vec());
        let art = far_from_everything(&hand);
        for j in 1..N_JOINTS {
            let want = poses::FIST_DEGREES[(j - 1) / 3][(j - 1) % 3].to_radians();
            let a = art.angles[j];
            assert!(
                (a[0] - want).abs() < 1e-9 && a[1].abs() < 1e-9 && a[2].abs() < 1e-9,
                "{j}: {a:?}"
            );
        }
        // Clear from the start, no finger opens and none squeezes.
        assert_eq!(art.opened, [0.0; 5]);
        assert!(art
            .links
            .iter()
            .skip(1)
            .all(|l| l.joint.as_ref().unwrap().squeeze == [0.0; 3]));
    }

    #[test]
    fn positive_flexion_curls_a_fingertip_toward_the_palm() {
        // The flat hand's palm faces its rest -y, turned by the global orientation.
        let hand = posed(vec![0.0; 45]);
        let art = far_from_everything(&hand);
        let r = Pose::rotation_from_axis_angle([0.3, -0.5, 1.0]);
        let palm_normal = [0, 1, 2].map(|a| -r[a][1]);
        for (finger, tip) in [(0, 1), (1, 2), (3, 3), (2, 4)] {
            let j = 3 * finger + 3;
            let joint = art.links[j].joint.as_ref().unwrap();
            let p = hand.vertices[hand.fingertips.unwrap()[tip]];
            let moved = turn_chain(&[(joint.origin, joint.axes[0], 0.5)], p);
            assert!(dot(sub(moved, p), palm_normal) > 0.005, "finger {finger}");
        }
        // Every link of the open hand has a hull (thumb1 through its shared vertices).
        let hull = sim::ArticulatedHand::new(&art.links).unwrap();
        assert!(
            hull.fallback_links().is_empty(),
            "{:?}",
            hull.fallback_links()
        );
    }

    #[test]
    fn a_finger_opens_until_its_links_clear_and_squeezes_as_far() {
        // A fake object: points below the plane 4 cm along the palm normal of the fist
        // are 0 away, others clear. Opening fingers that reach past it clears them.
        let hand = posed(poses::fist(Side::Right).to_vec());
        let gap = |points: &[Vec3], cap: f64| {
            if points.iter().any(|p| p[2] < -0.05) {
                0.0
            } else {
                cap
            }
        };
        let art = articulate(&hand, &gap, &|_, _| None, &ArticulationParams::strict()).unwrap();
        for (finger, t) in art.opened.iter().enumerate() {
            for k in 0..3 {
                let j = 3 * finger + k + 1;
                let joint = art.links[j].joint.as_ref().unwrap();
                let want = (SQUEEZE_FRACTION * t * art.angles[j][0])
                    .clamp(joint.limits[0][0], joint.limits[0][1]);
                assert!((joint.squeeze[0] - want).abs() < 1e-12);
            }
        }
    }
}
