//! Checks that a hand is what its record says before it is scored: in metres, within
//! reach of its object, and (where the mesh's topology tells) the side it names. Each
//! refuses input that would otherwise score as if it were fine: a hand in millimetres
//! touches nothing and scores as a clean miss, and a mislabelled side is reported as
//! the other hand.

use std::sync::OnceLock;

use super::mano::Side;
use super::HandMesh;
use crate::error::{Error, Result};
use crate::mesh::{cross, dot, sub, Aabb, Mesh, Vec3};
use crate::pose::Pose;

/// The longest side of a human hand's bounding box (m): from a fist (0.08) to a large
/// adult hand spread flat (0.3; adult hands are 0.16-0.21 m from wrist to middle tip).
pub const HAND_EXTENT_M: [f64; 2] = [0.08, 0.3];
/// How far past that range a hand is refused: a wrong unit is 100x (centimetres) or
/// 1000x (millimetres), and no real hand is 10x.
pub const UNIT_FACTOR: f64 = 10.0;

/// Refuses a hand too large to be a hand in metres (over 3 m: [`HAND_EXTENT_M`] times
/// [`UNIT_FACTOR`]).
pub fn check_size(hand: &HandMesh) -> Result<()> {
    let b = Aabb::of_points(&hand.vertices);
    let extent = (0..3).map(|k| b.max[k] - b.min[k]).fold(0.0, f64::max);
    if extent <= HAND_EXTENT_M[1] * UNIT_FACTOR {
        return Ok(());
    }
    // Between the largest hand in centimetres (30 m) and the smallest in millimetres (80 m).
    let (unit, by) = if extent > 50.0 {
        ("millimetres", "0.001")
    } else {
        ("centimetres", "0.01")
    };
    Err(Error::input(format!(
        "the hand is {extent:.1} m long (its bounding box's longest side; a human hand is {}-{} m): \
         it looks like {unit}; graspbench expects metres: scale the hand mesh (or hand.v_template) by {by}",
        HAND_EXTENT_M[0], HAND_EXTENT_M[1]
    )))
}

/// Refuses a hand farther than 3 m (the same bound) from its object's bounding box: a
/// grasp's hand touches its object or misses it by centimetres, and a translation in
/// millimetres puts it metres to kilometres away.
pub fn check_reach(hand: &HandMesh, object: &str, object_box: &Aabb, pose: &Pose) -> Result<()> {
    let gap = hand
        .vertices
        .iter()
        .map(|v| box_distance(object_box, pose.apply_inverse(*v)))
        .fold(f64::INFINITY, f64::min);
    if gap <= HAND_EXTENT_M[1] * UNIT_FACTOR {
        return Ok(());
    }
    Err(Error::input(format!(
        "the hand is {gap:.1} m from object `{object}`: hand.transl or object_pose.translation \
         looks like millimetres or centimetres; graspbench expects metres: convert the translation"
    )))
}

fn box_distance(b: &Aabb, p: Vec3) -> f64 {
    let d: Vec3 = std::array::from_fn(|k| (b.min[k] - p[k]).max(p[k] - b.max[k]).max(0.0));
    dot(d, d).sqrt()
}

/// The side a mesh hand is, when it is the open hand's mesh (as `graspbench hand
/// export` writes it); `None` for any other mesh. Four palm vertices that move with
/// the wrist (skinning weight at least [`PALM_WEIGHT`] on joint 0) span a tetrahedron
/// whose signed volume keeps its sign under any translation, rotation or uniform scale
/// of the hand, and under finger poses (a fist changes it by 6%), and flips in its
/// mirror image, the other side. The vertices are found through the faces, since
/// mesh readers renumber vertices (tobj: in order of first use).
fn mesh_side(mesh: &Mesh) -> Option<Side> {
    let &(landmarks, right_sign) = palm_landmarks();
    let right = super::open::hand(Side::Right);
    let faces = [&right.closed_faces[..], &right.open_faces[..]]
        .into_iter()
        .find(|f| f.len() == mesh.faces.len())?;
    let index = correspondence(faces, &mesh.faces, right.rig.v_template.len())?;
    let corners = landmarks.map(|i| index[i]);
    if corners.contains(&u32::MAX) {
        return None;
    }
    let v = tetrahedron_volume(corners.map(|i| mesh.vertices[i as usize]));
    if !v.is_finite() || v == 0.0 {
        return None;
    }
    Some(if v.signum() == right_sign {
        Side::Right
    } else {
        Side::Left
    })
}

/// Which vertex of `faces` each template vertex is (`u32::MAX`: none), when `faces`
/// are the template's in its order with the vertices renumbered, each face's corners
/// as the template's or reversed (a mirrored hand's outward faces); `None` otherwise.
pub(super) fn correspondence(
    template: &[[u32; 3]],
    faces: &[[u32; 3]],
    n: usize,
) -> Option<Vec<u32>> {
    'winding: for reversed in [false, true] {
        let mut map = vec![u32::MAX; n];
        for (t, f) in template.iter().zip(faces) {
            let f = if reversed { [f[0], f[2], f[1]] } else { *f };
            for k in 0..3 {
                let slot = &mut map[t[k] as usize];
                if *slot == u32::MAX {
                    *slot = f[k];
                } else if *slot != f[k] {
                    continue 'winding;
                }
            }
        }
        return Some(map);
    }
    None
}

/// The wrist's least skinning weight on a landmark: the open hand has a single vertex
/// weighted to the wrist alone, and 82 at 0.9 or more.
const PALM_WEIGHT: f64 = 0.9;

/// Refuses a mesh hand whose landmarks say it is the other side than `hand.side`.
pub fn check_side(mesh: &Mesh, said: Side, path: &std::path::Path) -> Result<()> {
    match mesh_side(mesh) {
        Some(found) if found != said => {
            let name = |s: Side| if s == Side::Left { "left" } else { "right" };
            Err(Error::file(
                path,
                format!(
                    "the mesh is a {} hand (its palm is the open hand's, mirrored) but hand.side is `{}` \
                     (absent means right): set hand.side to `{}`, or give the {} hand's mesh",
                    name(found),
                    name(said),
                    name(found),
                    name(said)
                ),
            ))
        }
        _ => Ok(()),
    }
}

fn tetrahedron_volume([a, b, c, d]: [Vec3; 4]) -> f64 {
    dot(cross(sub(b, a), sub(c, a)), sub(d, a))
}

/// The right open hand's four landmarks, spread as far as the palm allows (the extreme
/// vertex in x, the farthest from it, the farthest from their line, the farthest from
/// their plane), and the sign of their volume.
fn palm_landmarks() -> &'static ([usize; 4], f64) {
    static LANDMARKS: OnceLock<([usize; 4], f64)> = OnceLock::new();
    LANDMARKS.get_or_init(|| {
        let right = super::open::hand(Side::Right);
        let t = &right.rig.v_template;
        let n = super::kinematics::N_JOINTS;
        let palm: Vec<usize> = (0..t.len())
            .filter(|&i| right.rig.weights[i * n] >= PALM_WEIGHT)
            .collect();
        let farthest = |score: &dyn Fn(Vec3) -> f64| {
            *palm
                .iter()
                .max_by(|&&i, &&j| score(t[i]).total_cmp(&score(t[j])))
                .expect("the open hand has palm vertices")
        };
        let a = farthest(&|p| -p[0]);
        let b = farthest(&|p| dot(sub(p, t[a]), sub(p, t[a])));
        let ab = sub(t[b], t[a]);
        let c = farthest(&|p| {
            let x = cross(ab, sub(p, t[a]));
            dot(x, x)
        });
        let normal = cross(ab, sub(t[c], t[a]));
        let d = farthest(&|p| dot(normal, sub(p, t[a])).abs());
        let ids = [a, b, c, d];
        (ids, tetrahedron_volume(ids.map(|i| t[i])).signum())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::HandSpec;

    #[test]
    fn posed_open_hands_are_told_apart_by_side() {
        for side in [Side::Right, Side::Left] {
            let fist = HandSpec {
                model: "open".into(),
                hand_pose: Some(crate::hand::poses::fist(side).to_vec()),
                global_orient: Some(vec![0.3, -1.2, 2.0]),
                transl: Some(vec![0.1, 0.0, -0.2]),
                ..HandSpec::default()
            };
            let hand = super::super::open::hand(side)
                .build(&fist)
                .unwrap()
                .closed();
            assert_eq!(mesh_side(&hand), Some(side));
            // Renumbered, as a mesh reader may: the faces still tell which vertex is which.
            let n = hand.vertices.len() as u32;
            let renumbered = Mesh::new(
                hand.vertices.iter().rev().copied().collect(),
                hand.faces.iter().map(|f| f.map(|i| n - 1 - i)).collect(),
            );
            assert_eq!(mesh_side(&renumbered), Some(side));
        }
        let other = crate::primitives::cuboid([0.1, 0.05, 0.02]);
        assert_eq!(mesh_side(&other), None);
    }
}
