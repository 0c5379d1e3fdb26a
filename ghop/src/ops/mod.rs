//! Ops candle lacks, composed from candle ops so that autograd and every backend
//! (CPU, CUDA) work unchanged: 3D convolution ([`conv3d`]) and trilinear grid
//! sampling ([`grid_sample_3d`]).

pub mod conv3d;
pub mod grid_sample;

pub use conv3d::{conv3d, conv3d_layer, Conv3d, Conv3dConfig};
pub use grid_sample::grid_sample_3d;
