//! Geometric queries, one module per kind (as parry groups its queries): the two
//! inside tests, surface distance, and voxel sampling.

pub mod distance;
pub mod parity;
pub mod voxel;
pub mod winding;

pub use distance::SurfaceMesh;
pub use parity::ParityMesh;
pub use winding::WindingMesh;
