//! The sim crate's integration tests, one binary (one link) with a module per file.

mod bodies;
mod cache;
mod common;
mod determinism;
mod engines;
mod errors;
mod free_fall;
mod holding;
mod solver_iterations;
mod squeeze;
mod timing;
