//! The reports crate's integration tests, one binary (one link) with a module per file.

mod plot;
mod raster;
mod regress;
