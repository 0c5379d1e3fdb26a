//! The ghop crate's integration tests, one binary (one link) with a module per file.

mod clip;
mod common;
mod diffusion;
mod grid;
mod hand;
mod nn;
mod ops;
mod rank;
mod synth;
mod text_encoder;
mod toy_sampler;
mod train;
mod weights;
