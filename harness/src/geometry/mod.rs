//! Geometric queries, one module per kind (as parry groups its queries): the inside
//! tests behind one [`Inside`] trait (ray parity, winding number, pseudo-normal sign),
//! surface distance, and voxel sampling.

pub mod distance;
pub mod parity;
pub mod pseudo_normal;
pub mod voxel;
pub mod winding;

pub use distance::SurfaceMesh;
pub use parity::{ParityMesh, TrimeshContains};
pub use pseudo_normal::PseudoNormalMesh;
pub use winding::WindingMesh;

use crate::mesh::Vec3;

/// A point-in-solid test. Each protocol names its own (`InsideTest`): they disagree on
/// open, self-intersecting or badly oriented meshes, and reproducing a published number
/// means using the published test.
pub trait Inside {
    /// Whether `p` (in the mesh's frame) lies inside the solid.
    fn contains(&self, p: Vec3) -> bool;
}
