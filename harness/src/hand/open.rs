//! `hand.model = "open"`: the built-in hand, for running without the MANO licence. Its
//! skeleton is MANO's mean-shape rest joints, so a MANO pose vector bends it the same
//! way; its mesh is MakeHuman's right hand (CC0), warped onto those joints and closed at
//! the wrist by `scripts/open-hand.sh` (see `harness/assets/README.md`). It has no
//! shape or pose blend shapes: betas do not change it. Its mean pose is its own relaxed
//! pose, not MANO's `hands_mean`. The left hand is the right one mirrored in x, as
//! MANO's is.

use std::sync::OnceLock;

use serde::Deserialize;

use super::kinematics::{RestJoints, Rig, N_JOINTS, N_POSE};
use super::mano::{Side, PARENTS};
use super::skinned::SkinnedHand;
use super::{HandContext, HandMesh, HandModel};
use crate::error::Result;
use crate::grasp::HandSpec;
use crate::mesh::Vec3;

/// The converted asset (right hand), compiled in.
const ASSET: &str = include_str!("../../assets/open_hand.json");

#[derive(Deserialize)]
struct Asset {
    parents: Vec<i64>,
    joints: Vec<Vec3>,
    vertices: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
    n_open_faces: usize,
    /// Per vertex: (joint, weight) pairs.
    weights: Vec<Vec<(usize, f64)>>,
    fingertips: [usize; 5],
    contact_zones: Vec<u8>,
    relaxed_mean_pose: Vec<f64>,
}

/// The open hand of `side`, parsed on first use.
pub fn hand(side: Side) -> &'static SkinnedHand {
    static HANDS: OnceLock<[SkinnedHand; 2]> = OnceLock::new();
    let hands = HANDS.get_or_init(|| {
        let right = parse(ASSET);
        let left = right.mirrored();
        [right, left]
    });
    &hands[side as usize]
}

/// Builds the right hand from the asset's JSON. The asset is part of the program, so
/// a bad one is a bug in this build, not an input error.
fn parse(text: &str) -> SkinnedHand {
    let a: Asset = serde_json::from_str(text).expect("harness/assets/open_hand.json parses");
    let n = a.vertices.len();
    let parents: Vec<i64> = PARENTS.iter().map(|p| p.map_or(-1, |p| p as i64)).collect();
    assert_eq!(a.parents, parents, "the open hand has MANO's joint tree");
    assert!(a.weights.len() == n && a.contact_zones.len() == n);
    let mut weights = vec![0.0; n * N_JOINTS];
    // Renormalised: the asset's weights are rounded to 5 decimals.
    for (i, row) in a.weights.iter().enumerate() {
        let sum: f64 = row.iter().map(|(_, w)| w).sum();
        for &(j, w) in row {
            weights[i * N_JOINTS + j] = w / sum;
        }
    }
    let mut joints = [[0.0; 3]; N_JOINTS];
    joints.copy_from_slice(&a.joints);
    let mut mean_pose = [0.0; N_POSE - 3];
    mean_pose.copy_from_slice(&a.relaxed_mean_pose);
    SkinnedHand {
        side: Side::Right,
        bone_of_vertex: super::skinned::bones_of_vertices(&weights),
        rig: Rig {
            v_template: a.vertices,
            shapedirs: Vec::new(),
            n_betas: 0,
            posedirs: Vec::new(),
            joints: RestJoints::Fixed(Box::new(joints)),
            weights: weights.into(),
            parents: PARENTS,
        },
        open_faces: a.faces[..a.n_open_faces].into(),
        closed_faces: a.faces.into(),
        mean_pose,
        pca_components: None,
        fingertips: a.fingertips,
        contact_zones: a.contact_zones.into(),
        seal_ring: None,
    }
}

/// `hand.model = "open"`.
pub struct OpenHand;

impl HandModel for OpenHand {
    fn name(&self) -> &'static str {
        "open"
    }

    fn build(&self, spec: &HandSpec, _: &HandContext) -> Result<HandMesh> {
        hand(Side::parse(spec.side.as_deref())?).build(spec)
    }
}
