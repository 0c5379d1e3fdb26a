//! Files in and out: meshes, grasp records, results, Python pickles.

pub mod mesh_io;
pub mod pickle;

pub use mesh_io::{load_mesh, write_obj};
