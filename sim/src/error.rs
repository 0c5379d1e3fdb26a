//! The one error type of the crate.

use std::path::PathBuf;

/// Why a decomposition, a body or a drop test could not be produced.
#[derive(thiserror::Error, Debug)]
pub enum SimError {
    /// A mesh without vertices or faces: there is nothing to collide with.
    #[error("the {what} mesh is empty ({vertices} vertices, {faces} faces); a drop test needs a triangle mesh")]
    EmptyMesh {
        /// Which mesh ("object" or "hand").
        what: &'static str,
        /// Its vertex count.
        vertices: usize,
        /// Its face count.
        faces: usize,
    },
    /// A mesh whose data cannot be used (non-finite coordinates, out-of-range indices).
    #[error("the {what} mesh is invalid: {reason}")]
    InvalidMesh {
        /// Which mesh ("object" or "hand").
        what: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The convex decomposition returned no usable (non-flat) hull.
    #[error("convex decomposition produced no hull: the object mesh is flat or degenerate at resolution {resolution}; check its scale (metres) or raise the resolution")]
    NoHull {
        /// The voxel resolution the decomposition ran at.
        resolution: u32,
    },
    /// Parameters or a placement that a simulation cannot run with.
    #[error("invalid drop test input: {0}")]
    InvalidInput(String),
    /// The simulation produced NaN or infinite state (rapier quarantined the body).
    #[error("the simulation blew up: non-finite state of the object at step {step} of {steps}")]
    NonFinite {
        /// The 1-based step at which the state became non-finite.
        step: u32,
        /// The steps the drop test was asked to run.
        steps: u32,
    },
    /// The object was thrown: faster or farther than a hold can move it.
    #[error("the simulation diverged: the object moved {travel_m:.3} m at {speed_m_s:.2} m/s, more than a hold can move it")]
    Diverged {
        /// Distance from its start (m).
        travel_m: f64,
        /// Its speed (m/s).
        speed_m_s: f64,
    },
    /// The decomposition cache could not be read or written.
    #[error("decomposition cache {}: {source}; set GRASPBENCH_CACHE to a writable directory or disable the cache", path.display())]
    Io {
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}
