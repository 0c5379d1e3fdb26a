//! Files in and out: meshes, grasp records, results.

pub mod mesh_io;

pub use mesh_io::{load_mesh, write_obj};
