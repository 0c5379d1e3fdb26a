//! Keypoints of a mesh hand that has MANO's topology (what GraspTTA, GraspXL and most
//! dataset tools export: MANO's 778 vertices and its faces), from the user's MANO
//! model: the 16 joints regressed from the posed vertices by MANO's `J_regressor`, as
//! the evaluation codes that work on meshes do (MANO itself poses its joints by forward
//! kinematics from the rest joints; on a MANO hand the two differ by millimetres), and
//! the five fingertip vertices. A prior that reads a hand as keypoints (G-HOP's
//! skeletal field) can then score a method that publishes only meshes.

use super::kinematics::{regress_joints, RestJoints, N_JOINTS};
use super::skinned::{SkinnedHand, KEYPOINTS_21};
use crate::error::{Error, Result};
use crate::mesh::{Mesh, Vec3};

/// The 21 keypoints ([`KEYPOINTS_21`] order: wrist, then thumb to pinky, base to tip)
/// of `mesh`, a posed hand with the topology of `mano` (its published faces, in order,
/// the vertices perhaps renumbered as mesh readers do). An error says why not.
pub fn keypoints(mesh: &Mesh, mano: &SkinnedHand) -> Result<Vec<Vec3>> {
    let n = mano.rig.v_template.len();
    let RestJoints::Regressed(j_regressor) = &mano.rig.joints else {
        return Err(Error::input(
            "the MANO model has no J_regressor to place the joints with",
        ));
    };
    let topology = || {
        Error::input(format!(
            "the mesh hand has {} vertices and {} faces; keypoints need MANO's topology ({n} vertices and its {} faces, in MANO's order)",
            mesh.vertices.len(),
            mesh.faces.len(),
            mano.open_faces.len()
        ))
    };
    if mesh.faces.len() != mano.open_faces.len() || mesh.vertices.len() != n {
        return Err(topology());
    }
    let index =
        super::sanity::correspondence(&mano.open_faces, &mesh.faces, n).ok_or_else(topology)?;
    // A vertex no face uses cannot be told; the joints and tips must not need one.
    let needed = |v: usize| {
        mano.fingertips.contains(&v) || (0..N_JOINTS).any(|j| j_regressor[j * n + v] != 0.0)
    };
    if (0..n).any(|v| index[v] == u32::MAX && needed(v)) {
        return Err(topology());
    }
    let vertices: Vec<Vec3> = index
        .iter()
        .map(|&i| mesh.vertices.get(i as usize).copied().unwrap_or([0.0; 3]))
        .collect();
    let mut points = regress_joints(j_regressor, &vertices);
    points.extend(mano.fingertips.iter().map(|&i| vertices[i]));
    Ok(KEYPOINTS_21.iter().map(|&i| points[i]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::HandSpec;
    use crate::hand::mano::Side;

    /// The open hand dressed as a MANO model: its own mesh as the topology, its rest
    /// joints as a regressor that averages the vertices it weights most.
    fn as_mano(hand: &SkinnedHand) -> SkinnedHand {
        let n = hand.rig.v_template.len();
        let mut regressor = vec![0.0; 16 * n];
        for j in 0..16 {
            let near: Vec<usize> = (0..n)
                .filter(|&i| hand.bone_of_vertex[i] as usize == j)
                .take(4)
                .collect();
            for &i in &near {
                regressor[j * n + i] = 1.0 / near.len() as f64;
            }
        }
        let mut mano = hand.clone();
        mano.rig.joints = RestJoints::Regressed(regressor);
        mano
    }

    #[test]
    fn keypoints_follow_the_regressor_through_renumbered_vertices() {
        let hand = super::super::open::hand(Side::Right);
        let mano = as_mano(hand);
        let spec = HandSpec {
            model: "open".into(),
            hand_pose: Some(crate::hand::poses::fist(Side::Right).to_vec()),
            global_orient: Some(vec![0.4, -1.0, 2.1]),
            transl: Some(vec![0.1, -0.05, 0.2]),
            ..HandSpec::default()
        };
        let posed = hand.build(&spec).unwrap();
        let mesh = Mesh::new(posed.vertices.clone(), posed.open_faces.clone());
        let want = keypoints(&mesh, &mano).unwrap();
        // Wrist: the average of the regressor's vertices; tips: the tip vertices.
        let RestJoints::Regressed(r) = &mano.rig.joints else {
            unreachable!()
        };
        let n = posed.vertices.len();
        let wrist: Vec3 =
            std::array::from_fn(|c| (0..n).map(|i| r[i] * posed.vertices[i][c]).sum::<f64>());
        assert_eq!(want[0], wrist);
        assert_eq!(want[4], posed.vertices[hand.fingertips[0]]);
        assert_eq!(want[20], posed.vertices[hand.fingertips[4]]);
        // Renumbered as a reader may (reversed): the same keypoints.
        let renumbered = Mesh::new(
            posed.vertices.iter().rev().copied().collect(),
            posed
                .open_faces
                .iter()
                .map(|f| f.map(|i| n as u32 - 1 - i))
                .collect(),
        );
        assert_eq!(keypoints(&renumbered, &mano).unwrap(), want);
        // Another topology is named.
        let other = Mesh::new(posed.vertices.clone(), posed.open_faces[1..].to_vec());
        let err = keypoints(&other, &mano).unwrap_err().to_string();
        assert!(err.contains("MANO's topology"), "{err}");
    }
}
