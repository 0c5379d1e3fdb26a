//! G-HOP (Ye et al., CVPR 2024), a diffusion prior over hand-object interaction grids,
//! in candle: the ops candle lacks (`ops`), the networks (`nn`), the diffusion schedule
//! and samplers (`diffusion`). See `shared/GHOP.md`.

pub mod diffusion;
pub mod grid;
pub mod mcubes;
pub mod nn;
pub mod ops;
pub mod text;
pub mod weights;
