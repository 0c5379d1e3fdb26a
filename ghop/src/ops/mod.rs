//! Ops candle lacks, composed from candle ops so that autograd and every backend
//! (CPU, CUDA) work unchanged: 3D convolution ([`conv3d`]) and trilinear grid
//! sampling ([`grid_sample_3d`]). Two CPU kernels replace compositions where they
//! dominate a loop: inference convolution ([`conv3d::conv3d_direct`]) and the SDF
//! resampling of every SDS step ([`sdf_resample`]); [`exp`] serves their SiLU,
//! softmax and GELU loops.

/// Defines `fn $name` with its body compiled twice: for AVX2 and FMA, taken at run time
/// when the CPU has them, and for the baseline target (SSE2 on x86-64), so that the
/// element loops of the inference kernels run 8 lanes wide where they can. Rust never
/// fuses a plain `a * b + c`, so both builds give the same bits. Only what is inlined
/// into the body gets the wide build: write loops over slices, not `Vec::extend` with a
/// closure, whose loop is compiled apart.
macro_rules! multiversion {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {
        $(#[$m])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn body($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma")]
                unsafe fn wide($($arg: $ty),*) $(-> $ret)? {
                    body($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    // SAFETY: the CPU has AVX2 and FMA (checked just above).
                    return unsafe { wide($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}
pub(crate) use multiversion;

pub mod conv3d;
mod conv_tiles;
pub mod exp;
pub mod grid_sample;
pub mod sdf_resample;

pub use conv3d::{conv3d, conv3d_layer, Conv3d, Conv3dConfig};
pub use grid_sample::grid_sample_3d;

/// `f` on the f32 values of a CPU tensor in row-major order: borrowed from its storage
/// when it is contiguous (the usual case between layers), else from a contiguous copy.
pub(crate) fn with_f32<R>(
    t: &candle_core::Tensor,
    f: impl FnOnce(&[f32]) -> R,
) -> candle_core::Result<R> {
    {
        let (storage, layout) = t.storage_and_layout();
        if let (candle_core::Storage::Cpu(cpu), Some((a, b))) =
            (&*storage, layout.contiguous_offsets())
        {
            return Ok(f(&cpu.as_slice::<f32>()?[a..b]));
        }
    }
    Ok(f(&t.flatten_all()?.to_vec1::<f32>()?))
}
