//! Contact: a hand vertex touches the object when it is inside it or within a
//! threshold of its surface; a grasp has contact when one vertex does.

use super::VertexFacts;
use crate::mesh::Mesh;

/// Per-vertex contact at `threshold_m`.
pub fn contact_map(facts: &VertexFacts, threshold_m: f64) -> Vec<bool> {
    facts
        .inside
        .iter()
        .zip(&facts.distance)
        .map(|(inside, d)| *inside || d.is_some_and(|d| d <= threshold_m))
        .collect()
}

/// Fraction of the hand's surface area whose faces have all three vertices in
/// contact (G-HOP's contact area, our reading).
pub fn area_fraction(hand: &Mesh, in_contact: &[bool]) -> f64 {
    let areas = hand.face_areas();
    let total: f64 = areas.iter().sum();
    if total <= 0.0 {
        return 0.0;
    }
    let touching: f64 = hand
        .faces
        .iter()
        .zip(&areas)
        .filter(|(f, _)| f.iter().all(|&i| in_contact[i as usize]))
        .map(|(_, a)| a)
        .fold(0.0, |acc, a| acc + a); // not `sum`, which gives -0 for no faces
    touching / total
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::cuboid;

    #[test]
    fn area_fraction_of_one_box_side() {
        // A 1 x 1 x 1 box: vertices with x > 0 in contact cover exactly the +x face
        // (both its triangles), 1/6 of the area; no other face has all three corners.
        let b = cuboid([1.0, 1.0, 1.0]);
        let in_contact: Vec<bool> = b.vertices.iter().map(|v| v[0] > 0.0).collect();
        assert!((area_fraction(&b, &in_contact) - 1.0 / 6.0).abs() < 1e-12);
    }
}
