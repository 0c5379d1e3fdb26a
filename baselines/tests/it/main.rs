//! The baselines crate's integration tests, one binary (one link) with a module per file.

mod adapters_datasets;
mod adapters_dexycb;
mod adapters_grab;
mod adapters_methods;
mod adapters_oakink;
mod common;
mod planner;
