//! Files in and out: meshes, grasp records, results, Python pickles, numpy archives.

pub mod mesh_io;
pub mod npz;
pub mod pickle;

pub use mesh_io::{load_mesh, write_obj};
