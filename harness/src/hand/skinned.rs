//! A skinned hand in MANO's layout, whichever files it came from (the user's MANO model
//! or the built-in open hand): a grasp record's `hand` in, a [`HandMesh`] out.

use std::sync::Arc;

use super::kinematics::{full_pose, pose_rig_on, RestJoints, Rig, N_POSE};
use super::mano::Side;
use super::{HandMesh, Skeleton};
use crate::error::{Error, Result};
use crate::grasp::HandSpec;
use crate::mesh::Vec3;

/// Fingers in the order of [`SkinnedHand::fingertips`] and of the 21 keypoints.
pub const FINGERS: [&str; 5] = ["thumb", "index", "middle", "ring", "pinky"];

/// ObMan's contact zones, the numbering of [`SkinnedHand::contact_zones`].
pub const ZONE_NAMES: [&str; 6] = ["palm", "index", "middle", "ring", "pinky", "thumb"];
/// A vertex in no contact zone.
pub const NO_ZONE: u8 = u8::MAX;

/// The 16 joints then the 5 tips, reordered to wrist, thumb1-4, index1-4, middle1-4,
/// ring1-4, pinky1-4 (`keypoints_21_from_16_plus_tips`).
pub const KEYPOINTS_21: [usize; 21] = [
    0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20,
];

/// A hand model in MANO's layout, ready to pose: one side of the MANO model or of the
/// open hand.
#[derive(Clone, Debug)]
pub struct SkinnedHand {
    /// Which hand this is; a left hand is the right one mirrored in x.
    pub side: Side,
    /// The template, blend shapes, skinning weights and skeleton that posing reads.
    pub rig: Rig,
    /// The faces as published (MANO: open at the wrist).
    pub open_faces: Arc<[[u32; 3]]>,
    /// Watertight and outward: the open faces plus the wrist cap.
    pub closed_faces: Arc<[[u32; 3]]>,
    /// Added to the articulation unless `flat_hand_mean`: MANO's `hands_mean`, or the
    /// open hand's relaxed pose.
    pub mean_pose: [f64; N_POSE - 3],
    /// MANO's `hands_components` (row `i` is PCA component `i`), for the adapters whose
    /// sources store PCA coefficients; `None` for the open hand.
    pub pca_components: Option<Arc<[[f64; N_POSE - 3]]>>,
    /// Tip vertices, thumb to pinky ([`FINGERS`]).
    pub fingertips: [usize; 5],
    /// Each vertex's zone ([`ZONE_NAMES`]) or [`NO_ZONE`].
    pub contact_zones: Arc<[u8]>,
    /// The wrist's boundary loop for HALO's seal ([`HandMesh::sealed`]); `None` where the
    /// closed faces already are that seal.
    pub seal_ring: Option<Arc<[u32]>>,
    /// Per vertex, the joint with the largest skinning weight (ties: the later joint).
    pub bone_of_vertex: Arc<[u8]>,
}

/// Per vertex of a (V, 16) weight matrix, the joint with the largest weight: the bone
/// whose link the vertex belongs to in `strict`'s articulated hand.
pub fn bones_of_vertices(weights: &[f64]) -> Arc<[u8]> {
    weights
        .chunks_exact(super::kinematics::N_JOINTS)
        .map(|w| {
            (0..w.len())
                .max_by(|&a, &b| w[a].total_cmp(&w[b]))
                .unwrap_or(0) as u8
        })
        .collect()
}

impl SkinnedHand {
    /// Poses the hand of a grasp record. Betas shape the hand where the model has shape
    /// blend shapes; a model without them (the open hand) has one shape and reads none.
    /// A record's `v_template` is a file: see [`SkinnedHand::build_with_template`].
    pub fn build(&self, spec: &HandSpec) -> Result<HandMesh> {
        if spec.v_template.is_some() {
            return Err(Error::input(format!(
                "hand.v_template is a MANO vertex template: it is read for model `mano` only, not `{}`",
                spec.model
            )));
        }
        self.posed(spec, &self.rig.v_template)
    }

    /// [`SkinnedHand::build`] on another rest template (a subject's own, GRAB's `vtemp`):
    /// MANO's vertex count, and a rig whose joints are regressed from the vertices.
    pub fn build_with_template(&self, spec: &HandSpec, template: &[Vec3]) -> Result<HandMesh> {
        if template.len() != self.rig.v_template.len() {
            return Err(Error::input(format!(
                "hand.v_template has {} vertices; the model has {}",
                template.len(),
                self.rig.v_template.len()
            )));
        }
        if !matches!(self.rig.joints, RestJoints::Regressed(_)) {
            return Err(Error::input(
                "hand.v_template needs a model whose joints are regressed from its vertices (MANO)",
            ));
        }
        self.posed(spec, template)
    }

    fn posed(&self, spec: &HandSpec, template: &[Vec3]) -> Result<HandMesh> {
        let mut pose = full_pose(spec.global_orient.as_deref(), spec.hand_pose.as_deref())
            .map_err(Error::input)?;
        if !spec.flat_hand_mean.unwrap_or(false) {
            for (p, m) in pose[3..].iter_mut().zip(&self.mean_pose) {
                *p += m;
            }
        }
        let mut betas = spec.betas.as_deref().unwrap_or(&[]);
        if self.rig.n_betas == 0 {
            betas = &[];
        } else if betas.len() > self.rig.n_betas {
            return Err(Error::input(format!(
                "hand.betas has {} values; this MANO model has {} shape components",
                betas.len(),
                self.rig.n_betas
            )));
        }
        let transl: Vec3 = match spec.transl.as_deref() {
            None => [0.0; 3],
            Some([x, y, z]) => [*x, *y, *z],
            Some(t) => {
                return Err(Error::input(format!(
                    "hand.transl has {} values, not 3: give x, y, z in metres",
                    t.len()
                )))
            }
        };
        let posed = pose_rig_on(&self.rig, template, &pose, betas, transl);
        let skeleton = Skeleton {
            parents: self.rig.parents,
            rest_joints: std::array::from_fn(|j| posed.rest_joints[j]),
            joints: std::array::from_fn(|j| posed.joints[j]),
            rotations: std::array::from_fn(|j| posed.rotations[j]),
            pose,
            bone_of_vertex: self.bone_of_vertex.clone(),
            weights: self.rig.weights.clone(),
        };
        let mut points = posed.joints;
        points.extend(self.fingertips.iter().map(|&i| posed.vertices[i]));
        Ok(HandMesh {
            vertices: posed.vertices,
            open_faces: self.open_faces.to_vec(),
            closed_faces: self.closed_faces.to_vec(),
            keypoints: Some(KEYPOINTS_21.iter().map(|&i| points[i]).collect()),
            contact_zones: Some(self.contact_zones.clone()),
            fingertips: Some(self.fingertips),
            seal_ring: self.seal_ring.clone(),
            skeleton: Some(Arc::new(skeleton)),
        })
    }

    /// The other side's hand: mirrored in x (MANO's left hand is its right one mirrored),
    /// faces reversed so that they stay outward, the mean pose mirrored as axis-angle
    /// values mirror (`(x, y, z) -> (x, -y, -z)`). Only for a hand without shape or pose
    /// blend shapes, whose mirror is exact.
    pub fn mirrored(&self) -> SkinnedHand {
        assert!(self.rig.n_betas == 0 && self.rig.posedirs.is_empty());
        let flip = |p: &Vec3| [-p[0], p[1], p[2]];
        let reverse =
            |f: &[[u32; 3]]| -> Arc<[[u32; 3]]> { f.iter().map(|&[a, b, c]| [a, c, b]).collect() };
        let mut mean_pose = self.mean_pose;
        for a in mean_pose.chunks_exact_mut(3) {
            a[1] = -a[1];
            a[2] = -a[2];
        }
        let joints = match &self.rig.joints {
            RestJoints::Fixed(j) => RestJoints::Fixed(Box::new(j.map(|p| flip(&p)))),
            RestJoints::Regressed(r) => RestJoints::Regressed(r.clone()),
        };
        SkinnedHand {
            side: match self.side {
                Side::Right => Side::Left,
                Side::Left => Side::Right,
            },
            rig: Rig {
                v_template: self.rig.v_template.iter().map(flip).collect(),
                joints,
                ..self.rig.clone()
            },
            open_faces: reverse(&self.open_faces),
            closed_faces: reverse(&self.closed_faces),
            seal_ring: self
                .seal_ring
                .as_ref()
                .map(|r| r.iter().rev().copied().collect()),
            mean_pose,
            ..self.clone()
        }
    }
}
