//! The open hand as both native baselines pose it: its rest frame and vertex groups
//! ([`HandFrame`]), a configuration ([`HandConfig`]), surface samples to aim at, and
//! the record a configuration becomes. `heuristic` and `random` each build on this,
//! not on each other.

use std::sync::OnceLock;

use harness::error::{Error, Result};
use harness::generate::GenerateOptions;
use harness::grasp::{GraspRecord, HandSpec};
use harness::hand::kinematics::{forward, RestJoints, Rigid, N_JOINTS, N_POSE};
use harness::hand::skinned::{SkinnedHand, ZONE_NAMES};
use harness::hand::{open, poses};
use harness::mat3::{self, Mat3};
use harness::mesh::{add, cross, dot, norm, scale, sub, Mesh, Vec3};
use harness::placement::{dominated_by, mean, zone_vertices, SignedDistance};
use harness::rng::SplitMix64;
use harness::Pose;
use harness::Side;

/// Flexion limits of each finger's joints, base to tip (degrees; index, middle,
/// pinky, ring, then the thumb, MANO's joint order).
pub const MAX_FLEX_DEG: [[f64; 3]; 5] = [
    [80.0, 95.0, 70.0],
    [80.0, 95.0, 70.0],
    [80.0, 95.0, 70.0],
    [80.0, 95.0, 70.0],
    [50.0, 50.0, 70.0],
];
/// Slight hyperextension allowed (degrees).
pub const MIN_FLEX_DEG: f64 = -10.0;

/// The open hand as the planners use it: rest skeleton, flexion axes, palm frame and
/// vertex groups.
pub struct HandFrame {
    pub side: Side,
    pub hand: &'static SkinnedHand,
    pub joints: [Vec3; N_JOINTS],
    /// Flexion axis of joints 1..15 ([`poses::flexion_axes`]).
    pub axes: [Vec3; N_JOINTS - 1],
    /// Palm-zone centroid, palm normal and wrist-to-fingers direction at rest.
    pub palm_centre: Vec3,
    pub palm_normal: Vec3,
    pub finger_dir: Vec3,
    pub min_flex: [f64; N_JOINTS - 1],
    pub max_flex: [f64; N_JOINTS - 1],
    /// The thumb base's bone at rest (unit), signed so that a positive
    /// [`HandConfig::thumb_twist`] about it turns the thumb's flexion across the palm
    /// toward the fingers (opposition) for either side.
    pub thumb_bone: Vec3,
    /// Whether each vertex moves with the thumb (any skinning weight on its joints).
    pub moved_by_thumb: Vec<bool>,
    /// Vertices of each zone ([`ZONE_NAMES`]).
    pub zones: Vec<Vec<usize>>,
    /// For joint j (index j - 1): the vertices dominated by j or a joint below it.
    pub segments: Vec<Vec<usize>>,
    /// Whether each vertex is in a contact zone.
    pub in_zone: Vec<bool>,
    /// `below[j][k]`: joint k is j or below it.
    pub(crate) below: [[bool; N_JOINTS]; N_JOINTS],
}

/// The hand frame of a side, built on first use.
pub fn frame(side: Side) -> &'static HandFrame {
    static FRAMES: OnceLock<[HandFrame; 2]> = OnceLock::new();
    &FRAMES.get_or_init(|| [HandFrame::new(Side::Right), HandFrame::new(Side::Left)])[side as usize]
}

impl HandFrame {
    fn new(side: Side) -> HandFrame {
        let hand = open::hand(side);
        let RestJoints::Fixed(joints) = &hand.rig.joints else {
            unreachable!("the open hand's joints are fixed")
        };
        let joints = **joints;
        let parents = hand.rig.parents;
        let axes = poses::flexion_axes(&joints, &parents);
        let mut below = [[false; N_JOINTS]; N_JOINTS];
        for (j, row) in below.iter_mut().enumerate() {
            for (k, b) in row.iter_mut().enumerate() {
                let mut a = Some(k);
                while let Some(x) = a {
                    if x == j {
                        *b = true;
                        break;
                    }
                    a = parents[x];
                }
            }
        }
        let segments = (1..N_JOINTS)
            .map(|j| {
                let sub: Vec<usize> = (0..N_JOINTS).filter(|&k| below[j][k]).collect();
                dominated_by(hand, &sub)
            })
            .collect();
        let palm: Vec<Vec3> = zone_vertices(hand, "palm")
            .iter()
            .map(|&i| hand.rig.v_template[i])
            .collect();
        let palm_normal = [0.0, -1.0, 0.0];
        let f = sub(joints[4], joints[0]);
        let f = sub(f, scale(palm_normal, dot(f, palm_normal)));
        let thumb_bone = opposing_bone(&joints, &axes);
        let mut max_flex = [0.0; N_JOINTS - 1];
        for (k, d) in MAX_FLEX_DEG.iter().flatten().enumerate() {
            max_flex[k] = d.to_radians();
        }
        HandFrame {
            side,
            hand,
            joints,
            axes,
            palm_centre: mean(&palm),
            palm_normal,
            finger_dir: scale(f, 1.0 / norm(f)),
            min_flex: [MIN_FLEX_DEG.to_radians(); N_JOINTS - 1],
            max_flex,
            thumb_bone,
            moved_by_thumb: hand
                .rig
                .weights
                .chunks(N_JOINTS)
                .map(|w| w[THUMB_BASE..].iter().any(|&x| x != 0.0))
                .collect(),
            zones: ZONE_NAMES.iter().map(|z| zone_vertices(hand, z)).collect(),
            segments,
            in_zone: hand
                .contact_zones
                .iter()
                .map(|&z| z != harness::hand::skinned::NO_ZONE)
                .collect(),
            below,
        }
    }

    /// The joint transforms of a configuration.
    pub fn posed(&self, cfg: &HandConfig) -> PosedHand {
        let mut rotations = vec![cfg.rotation];
        rotations.extend((1..N_JOINTS).map(|j| self.joint_rotation(cfg, j)));
        let global = forward(&self.hand.rig.parents, &rotations, &self.joints);
        let rel = global
            .iter()
            .zip(&self.joints)
            .map(|(g, p)| {
                let rp = g.apply(*p);
                Rigid {
                    r: g.r,
                    t: add(sub(g.t, sub(rp, g.t)), cfg.transl),
                }
            })
            .collect();
        PosedHand { global, rel }
    }

    /// Joint `j`'s rotation in its parent's frame: its flexion, and for the thumb's base
    /// that flexion turned about the bone by the configuration's twist.
    fn joint_rotation(&self, cfg: &HandConfig, j: usize) -> Mat3 {
        let flex = Pose::rotation_from_axis_angle(scale(self.axes[j - 1], cfg.flex[j - 1]));
        if j == THUMB_BASE && cfg.thumb_twist != 0.0 {
            let twist = Pose::rotation_from_axis_angle(scale(self.thumb_bone, cfg.thumb_twist));
            mat3::mul(&twist, &flex)
        } else {
            flex
        }
    }

    /// Vertex `i` of the posed hand (linear blend skinning, as the harness poses it).
    pub fn vertex(&self, posed: &PosedHand, i: usize) -> Vec3 {
        let v = self.hand.rig.v_template[i];
        let w = &self.hand.rig.weights[i * N_JOINTS..(i + 1) * N_JOINTS];
        let mut out = [0.0; 3];
        for (wk, a) in w.iter().zip(&posed.rel) {
            if *wk != 0.0 {
                let q = a.apply(v);
                for c in 0..3 {
                    out[c] += wk * q[c];
                }
            }
        }
        out
    }

    /// Whether any of `which` is more than `depth` inside.
    pub(crate) fn too_deep(
        &self,
        field: &SignedDistance,
        posed: &PosedHand,
        which: &[usize],
        depth: f64,
    ) -> bool {
        which
            .iter()
            .any(|&i| field.is_below(self.vertex(posed, i), -depth))
    }

    /// A record's hand for a configuration.
    pub fn spec(&self, cfg: &HandConfig, model: &str) -> HandSpec {
        let mut pose = vec![0.0; N_POSE - 3];
        for j in 1..N_JOINTS {
            let a = if j == THUMB_BASE && cfg.thumb_twist != 0.0 {
                Pose::axis_angle_from_rotation(&self.joint_rotation(cfg, j))
            } else {
                scale(self.axes[j - 1], cfg.flex[j - 1])
            };
            pose[3 * (j - 1)..3 * j].copy_from_slice(&a);
        }
        HandSpec {
            model: model.into(),
            side: Some(
                match self.side {
                    Side::Right => "right",
                    Side::Left => "left",
                }
                .into(),
            ),
            global_orient: Some(Pose::axis_angle_from_rotation(&cfg.rotation).to_vec()),
            hand_pose: Some(pose),
            transl: Some(cfg.transl.to_vec()),
            flat_hand_mean: Some(true),
            ..HandSpec::default()
        }
    }
}

/// Joint transforms of a posed hand: `global` (without `transl`) and the skinning
/// transforms `rel` (rest pose removed, `transl` added).
pub struct PosedHand {
    pub global: Vec<Rigid>,
    pub rel: Vec<Rigid>,
}

/// A hand configuration: global rotation (about the wrist joint, as MANO's
/// `global_orient`), translation, each joint's flexion about its axis, and the thumb
/// base's twist.
#[derive(Clone, Debug, PartialEq)]
pub struct HandConfig {
    pub rotation: Mat3,
    pub transl: Vec3,
    pub flex: [f64; N_JOINTS - 1],
    /// The thumb base's turn (rad) about its own bone ([`HandFrame::thumb_bone`]), after
    /// its flexion: it swings the flexing thumb across the palm to oppose the fingers,
    /// which flexion alone (a curl out of the palm's plane) does not.
    pub thumb_twist: f64,
}

impl HandConfig {
    /// The translation that puts the palm centre at `centre` (the palm centre does not
    /// move with the fingers).
    pub fn with_palm_at(
        hand: &HandFrame,
        rotation: Mat3,
        centre: Vec3,
        flex: [f64; N_JOINTS - 1],
    ) -> HandConfig {
        let j0 = hand.joints[0];
        let rc = mat3::mul_vec(&rotation, sub(hand.palm_centre, j0));
        HandConfig {
            rotation,
            transl: sub(sub(centre, rc), j0),
            flex,
            thumb_twist: 0.0,
        }
    }
}

/// The thumb's base joint (MANO's joint order).
pub const THUMB_BASE: usize = 13;

/// The thumb base's rest bone, signed so that twisting a flexed thumb about it brings
/// the thumb tip nearer the middle finger's base: the side's opposition.
fn opposing_bone(joints: &[Vec3; N_JOINTS], axes: &[Vec3; N_JOINTS - 1]) -> Vec3 {
    let b = sub(joints[THUMB_BASE + 1], joints[THUMB_BASE]);
    let b = scale(b, 1.0 / norm(b));
    let tip_gap = |sign: f64| {
        let r = mat3::mul(
            &Pose::rotation_from_axis_angle(scale(b, sign * 0.5)),
            &Pose::rotation_from_axis_angle(scale(axes[THUMB_BASE - 1], 0.7)),
        );
        let tip = add(
            joints[THUMB_BASE],
            mat3::mul_vec(&r, sub(joints[THUMB_BASE + 2], joints[THUMB_BASE])),
        );
        norm(sub(tip, joints[4]))
    };
    if tip_gap(1.0) <= tip_gap(-1.0) {
        b
    } else {
        scale(b, -1.0)
    }
}

/// Area-weighted surface samples with outward face normals (deterministic).
pub struct SurfaceSamples {
    pub points: Vec<(Vec3, Vec3)>,
}

impl SurfaceSamples {
    pub fn new(mesh: &Mesh, n: usize, seed: u64) -> SurfaceSamples {
        let areas = mesh.face_areas();
        let mut cum = Vec::with_capacity(areas.len());
        let mut total = 0.0;
        for a in &areas {
            total += a;
            cum.push(total);
        }
        let mut rng = SplitMix64::seeded(seed);
        let mut points = Vec::with_capacity(n);
        while points.len() < n && total > 0.0 {
            let x = rng.next_f64() * total;
            let f = cum.partition_point(|c| *c < x).min(areas.len() - 1);
            let [a, b, c] = mesh.triangle(f);
            let nrm = cross(sub(b, a), sub(c, a));
            let l = norm(nrm);
            if l <= 0.0 {
                continue;
            }
            let (mut u, mut v) = (rng.next_f64(), rng.next_f64());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            let p = add(a, add(scale(sub(b, a), u), scale(sub(c, a), v)));
            points.push((p, scale(nrm, 1.0 / l)));
        }
        SurfaceSamples { points }
    }

    pub fn pick(&self, rng: &mut SplitMix64) -> (Vec3, Vec3) {
        self.points[rng.below(self.points.len())]
    }
}

/// A generated record (id, object, method and seed are set by the caller).
pub fn record(
    hand: &HandFrame,
    cfg: &HandConfig,
    opts: &GenerateOptions,
    meta: serde_json::Value,
) -> Result<GraspRecord> {
    let model = match opts.hand_model.as_str() {
        m @ ("open" | "mano") => m,
        m => {
            return Err(Error::input(format!(
                "hand model `{m}`: the native baselines make `open` or `mano` hands"
            )))
        }
    };
    Ok(GraspRecord {
        meta: Some(meta),
        ..GraspRecord::generated(hand.spec(cfg, model))
    })
}
