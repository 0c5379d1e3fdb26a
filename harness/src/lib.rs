//! graspbench's core: grasp records, object sets, hand models, geometry, metrics,
//! protocols and the evaluation pipeline. See `docs/architecture.md` for the map.

#![warn(missing_docs)]

pub mod articulation;
pub mod data;
pub mod demo;
pub mod error;
pub mod evaluate;
pub mod figures;
pub mod fsutil;
pub mod generate;
pub mod geometry;
pub mod grasp;
pub mod grip;
pub mod hand;
pub mod io;
pub mod lock;
pub mod mat3;
pub mod mesh;
pub mod metrics;
pub mod objects;
pub mod pipeline;
pub mod placement;
pub mod pose;
pub mod prepared;
pub mod primitives;
pub mod protocol;
pub mod results;
pub mod rng;
pub mod summary;
pub mod sweep;

pub use error::{Error, Result};
// The types a user of the library names most, at the crate root.
pub use grasp::{GraspRecord, HandSpec};
pub use hand::mano::Side;
pub use mesh::{Mesh, Vec3};
pub use objects::ObjectSet;
pub use pipeline::RunSummary;
pub use pose::Pose;
pub use protocol::Protocol;
pub use results::GraspResult;

/// The version every output file records.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
