//! Ops candle lacks, composed from candle ops so that autograd and every backend
//! (CPU, CUDA) work unchanged: 3D convolution ([`conv3d`]) and trilinear grid
//! sampling ([`grid_sample_3d`]). Two CPU kernels replace compositions where they
//! dominate a loop: inference convolution ([`conv3d::conv3d_direct`]) and the SDF
//! resampling of every SDS step ([`sdf_resample`]); [`exp`] serves their SiLU and
//! softmax loops.

pub mod conv3d;
pub mod exp;
pub mod grid_sample;
pub mod sdf_resample;

pub use conv3d::{conv3d, conv3d_layer, Conv3d, Conv3dConfig};
pub use grid_sample::grid_sample_3d;
