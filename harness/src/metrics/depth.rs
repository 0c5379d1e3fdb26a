//! Penetration depth: how far hand vertices that are inside the object lie from its
//! surface.

use super::VertexFacts;

/// How deep a hand is in the object; the distances are whatever the protocol's depth rule
/// measured for the inside vertices (surface or nearest object vertex).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Depth {
    /// Max over inside vertices of that distance (m); 0 when none is inside.
    pub max_m: f64,
    /// Mean over inside vertices (m); 0 when none is inside (G-HOP's avgD per grasp).
    pub mean_m: f64,
    /// Hand vertices inside the object.
    pub n_inside: usize,
}

/// The depth over the vertices that `facts` marks inside; each of them must carry its
/// distance (panics otherwise).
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
