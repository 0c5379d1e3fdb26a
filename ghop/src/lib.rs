//! G-HOP (Ye et al., CVPR 2024), a diffusion prior over hand-object interaction grids,
//! in candle: the ops candle lacks (`ops`), the networks (`nn`), the diffusion schedule
//! and samplers (`diffusion`), the interaction grid (`grid`, `interaction`), the hand in
//! tensors (`hand`) and its fit to a skeletal field (`fit`), text conditioning (`text`,
//! `embeddings`, `minilm` for the small configuration, `clip` for the official one),
//! training (`train`). See `shared/GHOP.md`.

pub mod clip;
pub mod dataset;
pub mod diffusion;
pub mod embeddings;
pub mod fit;
pub mod grid;
pub mod hand;
pub mod interaction;
pub mod lbfgs;
pub mod mcubes;
pub mod minilm;
pub mod nn;
pub mod ops;
pub mod prior;
pub mod synth;
pub mod text;
pub mod train;
mod transformer;
pub mod weights;
