//! The harness crate's integration tests, one binary (one link) with a module per file.

mod common;
mod limits;
mod mano;
mod mano_pkl;
mod metrics;
mod open_hand;
mod simulation;
