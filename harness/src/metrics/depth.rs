//! Penetration depth: how far hand vertices that are inside the object lie from its
//! surface.

use super::VertexFacts;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Depth {
    /// Max over inside vertices of the surface distance (m); 0 when none is inside.
    pub max_m: f64,
    /// Mean over inside vertices (m); 0 when none is inside (G-HOP's avgD per grasp).
    pub mean_m: f64,
    pub n_inside: usize,
}

pub fn penetration(facts: &VertexFacts) -> Depth {
    let d: Vec<f64> = facts
        .inside
        .iter()
        .zip(&facts.distance)
        .filter(|(inside, _)| **inside)
        .map(|(_, d)| d.expect("inside vertices carry their exact distance"))
        .collect();
    if d.is_empty() {
        return Depth {
            max_m: 0.0,
            mean_m: 0.0,
            n_inside: 0,
        };
    }
    Depth {
        max_m: d.iter().copied().fold(0.0, f64::max),
        mean_m: d.iter().sum::<f64>() / d.len() as f64,
        n_inside: d.len(),
    }
}
