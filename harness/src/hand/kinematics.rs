//! MANO-layout forward kinematics and linear blend skinning, as smplx/manopth compute
//! them: shape and pose blend shapes on the template, joints regressed from the shaped
//! vertices, transforms chained along the kinematic tree, vertices skinned with the
//! rest pose removed, then `transl` added. Pure functions over plain arrays, in f64.

use crate::mat3::{self, Mat3};
use crate::mesh::Vec3;
use crate::pose::Pose;

/// Joints of the MANO layout (wrist, then three per finger).
pub const N_JOINTS: usize = 16;
/// Pose values: 3 global orientation + 15 joints x 3 axis-angle.
pub const N_POSE: usize = 3 * N_JOINTS;
/// Pose-corrective features: the 9 entries of (R - I) for each non-root joint.
pub const N_POSE_FEATURES: usize = 9 * (N_JOINTS - 1);

/// A rigid transform `x -> r x + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    /// Rotation.
    pub r: Mat3,
    /// Translation (m).
    pub t: Vec3,
}

impl Rigid {
    /// `r p + t`.
    pub fn apply(&self, p: Vec3) -> Vec3 {
        let q = mat3::mul_vec(&self.r, p);
        [q[0] + self.t[0], q[1] + self.t[1], q[2] + self.t[2]]
    }

    fn then(&self, child: &Rigid) -> Rigid {
        Rigid {
            r: mat3::mul(&self.r, &child.r),
            t: self.apply(child.t),
        }
    }
}

/// The arrays of a MANO-layout model that posing needs.
#[derive(Clone, Debug)]
pub struct Rig {
    /// The rest mesh's vertices (m), before shape blend shapes.
    pub v_template: Vec<Vec3>,
    /// (V, 3, K) row-major: K shape components.
    pub shapedirs: Vec<f64>,
    /// K, the number of shape components in `shapedirs`; 0 for a hand with one shape.
    pub n_betas: usize,
    /// (V, 3, 135) row-major, or empty for a model without pose correctives.
    pub posedirs: Vec<f64>,
    /// Where the rest joints come from.
    pub joints: RestJoints,
    /// (V, 16) row-major; shared with every posed hand's skeleton.
    pub weights: std::sync::Arc<[f64]>,
    /// Parent of each joint; the root's is `None`. Parents come before children.
    pub parents: [Option<usize>; N_JOINTS],
}

/// A rig's rest joints: regressed from the shaped vertices (MANO, whose joints move
/// with the shape), or fixed (a hand without shape blend shapes).
#[derive(Clone, Debug)]
pub enum RestJoints {
    /// (16, V) row-major, dense.
    Regressed(Vec<f64>),
    /// Fixed rest joints (m), whatever the betas (the open hand).
    Fixed(Box<[Vec3; N_JOINTS]>),
}

/// A posed hand: vertices and the 16 joint positions, both with `transl` added.
#[derive(Clone, Debug)]
pub struct Posed {
    /// Skinned vertices (m).
    pub vertices: Vec<Vec3>,
    /// The 16 posed joints (m), in MANO's joint order.
    pub joints: Vec<Vec3>,
    /// Each joint's global rotation.
    pub rotations: Vec<Mat3>,
    /// The shaped rest joints (before posing and `transl`).
    pub rest_joints: Vec<Vec3>,
}

/// The full 48-value pose from a record's `global_orient` and `hand_pose`: either
/// 3 + 45 values or 48 in `hand_pose` alone (global orientation first); absent parts
/// are zero. Only axis-angle is accepted: PCA coefficients (fewer than 45 values) are not.
pub fn full_pose(
    global_orient: Option<&[f64]>,
    hand_pose: Option<&[f64]>,
) -> Result<[f64; N_POSE], String> {
    let mut pose = [0.0; N_POSE];
    match (global_orient, hand_pose) {
        (Some(g), Some(h)) if h.len() == N_POSE => {
            return Err(format!(
                "hand.hand_pose has 48 values (global orientation included) and hand.global_orient is also given ({} values): give one",
                g.len()
            ))
        }
        (None, Some(h)) if h.len() == N_POSE => pose.copy_from_slice(h),
        (g, h) => {
            if let Some(g) = g {
                if g.len() != 3 {
                    return Err(format!(
                        "hand.global_orient has {} values, not 3 (axis-angle)",
                        g.len()
                    ));
                }
                pose[..3].copy_from_slice(g);
            }
            if let Some(h) = h {
                if h.len() != N_POSE - 3 {
                    return Err(format!(
                        "hand.hand_pose has {} values: give 45 axis-angle values (15 joints x 3) or 48 with the global orientation first; PCA poses are not accepted",
                        h.len()
                    ));
                }
                pose[3..].copy_from_slice(h);
            }
        }
    }
    Ok(pose)
}

/// Template plus shape blend shapes: v + shapedirs . betas (betas may be shorter than K).
pub fn shape(rig: &Rig, template: &[Vec3], betas: &[f64]) -> Vec<Vec3> {
    let k = rig.n_betas;
    template
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let mut p = *v;
            for (c, pc) in p.iter_mut().enumerate() {
                let dirs = &rig.shapedirs[(i * 3 + c) * k..(i * 3 + c + 1) * k];
                *pc += dirs.iter().zip(betas).map(|(d, b)| d * b).sum::<f64>();
            }
            p
        })
        .collect()
}

/// Joint positions regressed from (shaped, unposed) vertices.
pub fn regress_joints(j_regressor: &[f64], vertices: &[Vec3]) -> Vec<Vec3> {
    let n = vertices.len();
    (0..N_JOINTS)
        .map(|j| {
            let row = &j_regressor[j * n..(j + 1) * n];
            let mut p = [0.0; 3];
            for (w, v) in row.iter().zip(vertices) {
                for c in 0..3 {
                    p[c] += w * v[c];
                }
            }
            p
        })
        .collect()
}

/// MANO's pose-corrective features: for joints 1..15, (R - I) row-major.
pub fn pose_features(rotations: &[Mat3]) -> [f64; N_POSE_FEATURES] {
    let mut f = [0.0; N_POSE_FEATURES];
    for (j, r) in rotations[1..].iter().enumerate() {
        for a in 0..3 {
            for b in 0..3 {
                f[9 * j + 3 * a + b] = r[a][b] - if a == b { 1.0 } else { 0.0 };
            }
        }
    }
    f
}

/// Adds posedirs . features to the vertices (no-op for a model without posedirs).
pub fn add_pose_blend(vertices: &mut [Vec3], posedirs: &[f64], features: &[f64]) {
    if posedirs.is_empty() {
        return;
    }
    let k = features.len();
    for (i, v) in vertices.iter_mut().enumerate() {
        for (c, vc) in v.iter_mut().enumerate() {
            let dirs = &posedirs[(i * 3 + c) * k..(i * 3 + c + 1) * k];
            *vc += dirs.iter().zip(features).map(|(d, f)| d * f).sum::<f64>();
        }
    }
}

/// Global transform of each joint: the parent's times [R_j | J_j - J_parent]
/// (the root: [R_0 | J_0]).
pub fn forward(parents: &[Option<usize>], rotations: &[Mat3], joints: &[Vec3]) -> Vec<Rigid> {
    let mut global: Vec<Rigid> = Vec::with_capacity(joints.len());
    for (j, (r, p)) in rotations.iter().zip(joints).enumerate() {
        let g = match parents[j] {
            None => Rigid { r: *r, t: *p },
            Some(pj) => {
                let q = joints[pj];
                global[pj].then(&Rigid {
                    r: *r,
                    t: [p[0] - q[0], p[1] - q[1], p[2] - q[2]],
                })
            }
        };
        global.push(g);
    }
    global
}

/// Linear blend skinning with the rest pose removed: each joint moves a vertex by
/// G_j * translate(-J_j), blended by the skinning weights (V, 16).
pub fn skin(vertices: &[Vec3], weights: &[f64], global: &[Rigid], joints: &[Vec3]) -> Vec<Vec3> {
    let n = global.len();
    let rel: Vec<Rigid> = global
        .iter()
        .zip(joints)
        .map(|(g, p)| {
            let rp = mat3::mul_vec(&g.r, *p);
            Rigid {
                r: g.r,
                t: [g.t[0] - rp[0], g.t[1] - rp[1], g.t[2] - rp[2]],
            }
        })
        .collect();
    vertices
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let mut out = [0.0; 3];
            for (w, a) in weights[i * n..(i + 1) * n].iter().zip(&rel) {
                if *w != 0.0 {
                    let q = a.apply(*v);
                    for c in 0..3 {
                        out[c] += w * q[c];
                    }
                }
            }
            out
        })
        .collect()
}

/// Poses the rig: `pose` is the full 48 axis-angle values (mean already added).
pub fn pose_rig(rig: &Rig, pose: &[f64; N_POSE], betas: &[f64], transl: Vec3) -> Posed {
    pose_rig_on(rig, &rig.v_template, pose, betas, transl)
}

/// [`pose_rig`] with `template` (as many vertices as the rig's) in place of the rig's
/// rest vertices: a subject's own MANO template, from which the joints are regressed.
pub fn pose_rig_on(
    rig: &Rig,
    template: &[Vec3],
    pose: &[f64; N_POSE],
    betas: &[f64],
    transl: Vec3,
) -> Posed {
    let rotations: Vec<Mat3> = pose
        .chunks_exact(3)
        .map(|a| Pose::rotation_from_axis_angle([a[0], a[1], a[2]]))
        .collect();
    let mut rest = shape(rig, template, betas);
    let joints = match &rig.joints {
        RestJoints::Regressed(r) => regress_joints(r, &rest),
        RestJoints::Fixed(j) => j.to_vec(),
    };
    add_pose_blend(&mut rest, &rig.posedirs, &pose_features(&rotations));
    let global = forward(&rig.parents, &rotations, &joints);
    let add = |p: Vec3| [p[0] + transl[0], p[1] + transl[1], p[2] + transl[2]];
    Posed {
        vertices: skin(&rest, &rig.weights, &global, &joints)
            .into_iter()
            .map(add)
            .collect(),
        joints: global.iter().map(|g| add(g.t)).collect(),
        rotations: global.iter().map(|g| g.r).collect(),
        rest_joints: joints,
    }
}
