//! Building blocks shared by the UNet and the VQ-VAE: 3D convolutions with optional zero
//! initialisation, nearest upsampling, the UNet residual block and resamplers.

use candle_core::{Module, Result, Tensor, D};
use candle_nn::{Dropout, Init, Linear, VarBuilder};

use super::config::Resample;
use super::norm::{group_norm, GroupNorm};
use crate::ops::{conv3d_layer, Conv3d, Conv3dConfig};

/// A k^3 convolution, stride 1, padding k/2 ("same"), parameters `weight`, `bias`.
pub fn conv_same(in_c: usize, out_c: usize, k: usize, vb: VarBuilder) -> Result<Conv3d> {
    let p = k / 2;
    let cfg = Conv3dConfig {
        padding: [p, p, p],
        ..Default::default()
    };
    conv3d_layer(in_c, out_c, k, cfg, vb)
}

/// Like [`conv_same`] but with weight and bias initialised to zero when created (the
/// official `zero_module`); loading weights over it is unaffected.
pub fn conv_same_zero(in_c: usize, out_c: usize, k: usize, vb: VarBuilder) -> Result<Conv3d> {
    // A VarMap-backed builder returns an existing variable when asked again for the same
    // name and shape, so creating them first fixes their initial value.
    vb.get_with_hints((out_c, in_c, k, k, k), "weight", Init::Const(0.0))?;
    vb.get_with_hints(out_c, "bias", Init::Const(0.0))?;
    conv_same(in_c, out_c, k, vb)
}

/// A [`Linear`] whose weight and bias start at zero.
pub fn linear_zero(in_d: usize, out_d: usize, vb: VarBuilder) -> Result<Linear> {
    vb.get_with_hints((out_d, in_d), "weight", Init::Const(0.0))?;
    vb.get_with_hints(out_d, "bias", Init::Const(0.0))?;
    candle_nn::linear(in_d, out_d, vb)
}

/// Nearest-neighbour upsampling of `[B, C, D, H, W]` by integer factors per axis.
pub fn upsample_nearest(x: &Tensor, f: [usize; 3]) -> Result<Tensor> {
    let (b, c, d, h, w) = x.dims5()?;
    x.reshape(vec![b, c, d, 1, h, 1, w, 1])?
        .broadcast_as(vec![b, c, d, f[0], h, f[1], w, f[2]])?
        .reshape((b, c, d * f[0], h * f[1], w * f[2]))
}

/// Scale factors of a resampling step.
pub fn resample_factors(r: Resample) -> [usize; 3] {
    match r {
        Resample::Isotropic => [2, 2, 2],
        Resample::Anisotropic => [1, 2, 2],
    }
}

/// Sinusoidal timestep embedding `[cos(t f_i), sin(t f_i)]` with
/// f_i = exp(-ln(10000) i / half), i < half = dim / 2 (zero-padded when dim is odd).
pub fn timestep_embedding(t: &Tensor, dim: usize) -> Result<Tensor> {
    let half = dim / 2;
    let dev = t.device();
    let freqs: Vec<f32> = (0..half)
        .map(|i| (-(10000f64.ln()) * i as f64 / half as f64).exp() as f32)
        .collect();
    let freqs = Tensor::from_vec(freqs, (1, half), dev)?;
    let t = t.to_dtype(candle_core::DType::F32)?.flatten_all()?;
    let n = t.dim(0)?;
    let args = t.reshape((n, 1))?.broadcast_mul(&freqs)?;
    let mut emb = Tensor::cat(&[args.cos()?, args.sin()?], 1)?;
    if dim % 2 == 1 {
        emb = Tensor::cat(
            &[emb, Tensor::zeros((n, 1), candle_core::DType::F32, dev)?],
            1,
        )?;
    }
    Ok(emb)
}

/// The UNet residual block (`ResBlock`): `in_layers` (GroupNorm, SiLU, 3^3 conv),
/// `emb_layers` (SiLU, Linear to 2C with scale-shift norm else C), `out_layers`
/// (GroupNorm, SiLU, Dropout, zero-initialised 3^3 conv), `skip_connection` (1^3 conv
/// when the channel count changes).
#[derive(Clone, Debug)]
pub struct ResBlock {
    in_norm: GroupNorm,
    in_conv: Conv3d,
    emb: Linear,
    out_norm: GroupNorm,
    dropout: Dropout,
    out_conv: Conv3d,
    skip: Option<Conv3d>,
    scale_shift: bool,
}

/// What a [`ResBlock`] needs besides its channel counts.
#[derive(Clone, Copy, Debug)]
pub struct ResBlockOpts {
    /// Width of the timestep embedding.
    pub emb_channels: usize,
    /// Dropout probability (training only).
    pub dropout: f64,
    /// Scale-shift (FiLM) conditioning.
    pub scale_shift: bool,
    /// GroupNorm groups.
    pub groups: usize,
    /// GroupNorm epsilon.
    pub eps: f64,
}

impl ResBlock {
    /// Build at `vb` (e.g. `input_blocks.1.0`).
    pub fn new(in_c: usize, out_c: usize, o: ResBlockOpts, vb: VarBuilder) -> Result<Self> {
        let il = vb.pp("in_layers");
        let in_norm = group_norm(o.groups, in_c, o.eps, il.pp("0"))?;
        let in_conv = conv_same(in_c, out_c, 3, il.pp("2"))?;
        let emb_out = if o.scale_shift { 2 * out_c } else { out_c };
        let emb = candle_nn::linear(o.emb_channels, emb_out, vb.pp("emb_layers").pp("1"))?;
        let ol = vb.pp("out_layers");
        let out_norm = group_norm(o.groups, out_c, o.eps, ol.pp("0"))?;
        let out_conv = conv_same_zero(out_c, out_c, 3, ol.pp("3"))?;
        let skip = if in_c == out_c {
            None
        } else {
            Some(conv_same(in_c, out_c, 1, vb.pp("skip_connection"))?)
        };
        Ok(Self {
            in_norm,
            in_conv,
            emb,
            out_norm,
            dropout: Dropout::new(o.dropout as f32),
            out_conv,
            skip,
            scale_shift: o.scale_shift,
        })
    }

    /// `x`: `[B, C, D, H, W]`, `emb`: `[B, emb_channels]`.
    pub fn forward(&self, x: &Tensor, emb: &Tensor, train: bool) -> Result<Tensor> {
        let h = self.in_conv.forward(&self.in_norm.forward_silu(x)?)?;
        let e = self.emb.forward(&emb.silu()?)?;
        let (b, c2) = e.dims2()?;
        let e = e.reshape((b, c2, 1, 1, 1))?;
        let h = if self.scale_shift {
            let scale = e.narrow(1, 0, c2 / 2)?;
            let shift = e.narrow(1, c2 / 2, c2 / 2)?;
            self.out_norm.forward_film_silu(&h, &scale, &shift)?
        } else {
            self.out_norm.forward_silu(&h.broadcast_add(&e)?)?
        };
        let h = self.dropout.forward(&h, train)?;
        let h = self.out_conv.forward(&h)?;
        match &self.skip {
            Some(s) => s.forward(x)? + h,
            None => x + h,
        }
    }
}

/// Strided 3^3 convolution (`op`), stride 2 or (1, 2, 2), padding 1.
#[derive(Clone, Debug)]
pub struct Downsample {
    op: Conv3d,
}

impl Downsample {
    /// Build at `vb` (e.g. `input_blocks.4.0`).
    pub fn new(c: usize, r: Resample, vb: VarBuilder) -> Result<Self> {
        let cfg = Conv3dConfig {
            stride: resample_factors(r),
            padding: [1, 1, 1],
        };
        Ok(Self {
            op: conv3d_layer(c, c, 3, cfg, vb.pp("op"))?,
        })
    }

    /// Halve the spatial sides (all three, or the last two).
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.op.forward(x)
    }
}

/// Nearest x2 (or x(1, 2, 2)) upsampling followed by a 3^3 convolution (`conv`).
#[derive(Clone, Debug)]
pub struct Upsample {
    conv: Conv3d,
    factors: [usize; 3],
}

impl Upsample {
    /// Build at `vb` (e.g. `output_blocks.3.2`).
    pub fn new(c: usize, r: Resample, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            conv: conv_same(c, c, 3, vb.pp("conv"))?,
            factors: resample_factors(r),
        })
    }

    /// Double the spatial sides (all three, or the last two).
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.conv.forward(&upsample_nearest(x, self.factors)?)
    }
}

/// Split the last dimension in two halves.
pub fn chunk2_last(x: &Tensor) -> Result<(Tensor, Tensor)> {
    let n = x.dim(D::Minus1)?;
    Ok((
        x.narrow(D::Minus1, 0, n / 2)?,
        x.narrow(D::Minus1, n / 2, n / 2)?,
    ))
}

/// LayerNorm over the last dimension from plain tensor ops, so that it is
/// differentiable (candle-nn's fused layer norm, used on contiguous inputs, has no
/// backward pass). Parameters `weight`, `bias`.
#[derive(Clone, Debug)]
pub struct LayerNorm {
    weight: Tensor,
    bias: Tensor,
    eps: f64,
}

/// Build a [`LayerNorm`] of width `dim` at `vb` (weight 1, bias 0 when created).
pub fn layer_norm(dim: usize, eps: f64, vb: VarBuilder) -> Result<LayerNorm> {
    Ok(LayerNorm {
        weight: vb.get_with_hints(dim, "weight", Init::Const(1.0))?,
        bias: vb.get_with_hints(dim, "bias", Init::Const(0.0))?,
        eps,
    })
}

impl Module for LayerNorm {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let dtype = x.dtype();
        let internal = match dtype {
            candle_core::DType::F16 | candle_core::DType::BF16 => candle_core::DType::F32,
            d => d,
        };
        let x = x.to_dtype(internal)?;
        let mean = x.mean_keepdim(D::Minus1)?;
        let xc = x.broadcast_sub(&mean)?;
        let var = xc.sqr()?.mean_keepdim(D::Minus1)?;
        let xn = xc.broadcast_div(&(var + self.eps)?.sqrt()?)?;
        xn.to_dtype(dtype)?
            .broadcast_mul(&self.weight)?
            .broadcast_add(&self.bias)
    }
}
