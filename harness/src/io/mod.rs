//! Files in and out: meshes, grasp records, results, Python pickles, numpy archives.

pub mod mesh_io;
pub mod npz;
pub mod pickle;
pub mod pickle_bounds;
pub mod zipped;

pub use mesh_io::{load_mesh, write_obj};
