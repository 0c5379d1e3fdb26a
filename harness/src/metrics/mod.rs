//! Grasp metrics, one module per family. Each works on per-vertex facts (inside or
//! not, distance to the object's surface) or on prepared meshes, so the same code
//! serves every protocol; the protocol picks the inside test, faces and pitch.

pub mod contact;
pub mod depth;
pub mod diversity;
pub mod validity;
pub mod volume;

/// What the metrics need to know about each hand vertex.
#[derive(Clone, Debug, Default)]
pub struct VertexFacts {
    /// Inside the object by the protocol's inside test.
    pub inside: Vec<bool>,
    /// Distance to the object's surface (m): exact for inside vertices; for the others
    /// only when within the contact threshold, `None` beyond it.
    pub distance: Vec<Option<f64>>,
}
