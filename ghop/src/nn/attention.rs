//! The UNet's spatial transformer (latent-diffusion `SpatialTransformer3D`): GroupNorm,
//! 1^3 `proj_in`, basic transformer blocks (self-attention, cross-attention to the
//! context, GEGLU feed-forward, pre-LayerNorms), zero-initialised 1^3 `proj_out`, residual.

use candle_core::{Module, Result, Tensor, D};
use candle_nn::{Linear, VarBuilder};

use super::blocks::{chunk2_last, conv_same, conv_same_zero, layer_norm, LayerNorm};
use super::norm::{group_norm, GroupNorm};
use crate::ops::Conv3d;

/// Multi-head scaled dot-product attention of `q` `[B, N, H*d]` over `k`, `v`
/// `[B, M, H*d]`; returns `[B, N, H*d]`.
pub fn multi_head_attention(q: &Tensor, k: &Tensor, v: &Tensor, heads: usize) -> Result<Tensor> {
    let (b, n, inner) = q.dims3()?;
    let m = k.dim(1)?;
    let d = inner / heads;
    let split = |t: &Tensor, len: usize| -> Result<Tensor> {
        t.reshape((b, len, heads, d))?
            .transpose(1, 2)?
            .contiguous()?
            .reshape((b * heads, len, d))
    };
    // The 1/sqrt(d) scale on q, not on the n x m similarities (fewer elements).
    let q = (split(q, n)? * (d as f64).powf(-0.5))?;
    let k = split(k, m)?;
    let v = split(v, m)?;
    let sim = q.matmul(&k.t()?)?;
    let attn = softmax_last(&sim)?;
    attn.matmul(&v)?
        .reshape((b, heads, n, d))?
        .transpose(1, 2)?
        .contiguous()?
        .reshape((b, n, inner))
}

/// `CrossAttention`: `to_q`, `to_k`, `to_v` (no bias), `to_out.0` (with bias).
#[derive(Clone, Debug)]
pub struct CrossAttention {
    to_q: Linear,
    to_k: Linear,
    to_v: Linear,
    to_out: Linear,
    heads: usize,
}

impl CrossAttention {
    /// `context_dim` = `query_dim` for self-attention.
    pub fn new(
        query_dim: usize,
        context_dim: usize,
        heads: usize,
        dim_head: usize,
        vb: VarBuilder,
    ) -> Result<Self> {
        let inner = heads * dim_head;
        Ok(Self {
            to_q: candle_nn::linear_no_bias(query_dim, inner, vb.pp("to_q"))?,
            to_k: candle_nn::linear_no_bias(context_dim, inner, vb.pp("to_k"))?,
            to_v: candle_nn::linear_no_bias(context_dim, inner, vb.pp("to_v"))?,
            to_out: candle_nn::linear(inner, query_dim, vb.pp("to_out").pp("0"))?,
            heads,
        })
    }

    /// `x` `[B, N, query_dim]`, `context` `[B, M, context_dim]` (None: self-attention).
    pub fn forward(&self, x: &Tensor, context: Option<&Tensor>) -> Result<Tensor> {
        if let Some(c) = context.filter(|c| c.dim(1).is_ok_and(|m| m == 1)) {
            let tracking = [x, c, self.to_v.weight(), self.to_out.weight()]
                .iter()
                .any(|t| t.track_op());
            if !tracking {
                // One key (the prompt's pooled embedding): its softmax weight is exactly
                // 1, so every query gets that key's value.
                let (b, n, _) = x.dims3()?;
                let y = self.to_out.forward(&self.to_v.forward(c)?)?;
                return y.broadcast_as((b, n, y.dim(2)?))?.contiguous();
            }
        }
        let ctx = context.unwrap_or(x);
        let q = self.to_q.forward(x)?;
        let k = self.to_k.forward(ctx)?;
        let v = self.to_v.forward(ctx)?;
        self.to_out
            .forward(&multi_head_attention(&q, &k, &v, self.heads)?)
    }
}

/// GEGLU feed-forward: `net.0.proj` (dim -> 2 * mult * dim), x * gelu(gate),
/// `net.2` (mult * dim -> dim). (`net.1` is a parameterless dropout, p = 0.)
#[derive(Clone, Debug)]
pub struct FeedForward {
    proj: Linear,
    out: Linear,
}

impl FeedForward {
    /// Build at `vb` (`...ff`).
    pub fn new(dim: usize, mult: usize, vb: VarBuilder) -> Result<Self> {
        let inner = dim * mult;
        let net = vb.pp("net");
        Ok(Self {
            proj: candle_nn::linear(dim, 2 * inner, net.pp("0").pp("proj"))?,
            out: candle_nn::linear(inner, dim, net.pp("2"))?,
        })
    }

    /// `[B, N, dim]` -> `[B, N, dim]`. Without autograd on the CPU the gating is one
    /// pass ([`crate::ops::exp::geglu_rows`]), else candle ops.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let h = self.proj.forward(x)?;
        if !h.track_op() && h.device().is_cpu() && h.dtype() == candle_core::DType::F32 {
            let mut dims = h.dims().to_vec();
            let inner = dims[dims.len() - 1] / 2;
            *dims.last_mut().unwrap() = inner;
            let g = crate::ops::with_f32(&h, |v| crate::ops::exp::geglu_rows(v, inner))?;
            return self.out.forward(&Tensor::from_vec(g, dims, h.device())?);
        }
        let (a, gate) = chunk2_last(&h)?;
        self.out.forward(&(a * gate.gelu_erf()?)?)
    }
}

/// `BasicTransformerBlock`: x += attn1(norm1 x); x += attn2(norm2 x, ctx); x += ff(norm3 x).
#[derive(Clone, Debug)]
pub struct BasicTransformerBlock {
    attn1: CrossAttention,
    attn2: CrossAttention,
    ff: FeedForward,
    norm1: LayerNorm,
    norm2: LayerNorm,
    norm3: LayerNorm,
}

/// Sizes of a [`SpatialTransformer`].
#[derive(Clone, Copy, Debug)]
pub struct TransformerOpts {
    /// Attention heads.
    pub heads: usize,
    /// Channels per head.
    pub dim_head: usize,
    /// Basic transformer blocks.
    pub depth: usize,
    /// Context width.
    pub context_dim: usize,
    /// Feed-forward multiplier.
    pub ff_mult: usize,
    /// GroupNorm groups.
    pub groups: usize,
    /// GroupNorm epsilon.
    pub norm_eps: f64,
    /// LayerNorm epsilon.
    pub ln_eps: f64,
}

impl BasicTransformerBlock {
    /// Build at `vb` (`...transformer_blocks.i`).
    pub fn new(dim: usize, o: &TransformerOpts, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            attn1: CrossAttention::new(dim, dim, o.heads, o.dim_head, vb.pp("attn1"))?,
            attn2: CrossAttention::new(dim, o.context_dim, o.heads, o.dim_head, vb.pp("attn2"))?,
            ff: FeedForward::new(dim, o.ff_mult, vb.pp("ff"))?,
            norm1: layer_norm(dim, o.ln_eps, vb.pp("norm1"))?,
            norm2: layer_norm(dim, o.ln_eps, vb.pp("norm2"))?,
            norm3: layer_norm(dim, o.ln_eps, vb.pp("norm3"))?,
        })
    }

    /// `x` `[B, N, dim]`, `context` `[B, M, context_dim]`.
    pub fn forward(&self, x: &Tensor, context: &Tensor) -> Result<Tensor> {
        let x = (self.attn1.forward(&self.norm1.forward(x)?, None)? + x)?;
        let x = (self
            .attn2
            .forward(&self.norm2.forward(&x)?, Some(context))?
            + &x)?;
        self.ff.forward(&self.norm3.forward(&x)?)? + &x
    }
}

/// `SpatialTransformer3D` on `[B, C, D, H, W]`.
#[derive(Clone, Debug)]
pub struct SpatialTransformer {
    norm: GroupNorm,
    proj_in: Conv3d,
    blocks: Vec<BasicTransformerBlock>,
    proj_out: Conv3d,
}

impl SpatialTransformer {
    /// Build at `vb` (e.g. `input_blocks.5.1`).
    pub fn new(channels: usize, o: &TransformerOpts, vb: VarBuilder) -> Result<Self> {
        let inner = o.heads * o.dim_head;
        let norm = group_norm(o.groups, channels, o.norm_eps, vb.pp("norm"))?;
        let proj_in = conv_same(channels, inner, 1, vb.pp("proj_in"))?;
        let tb = vb.pp("transformer_blocks");
        let blocks = (0..o.depth)
            .map(|i| BasicTransformerBlock::new(inner, o, tb.pp(i.to_string())))
            .collect::<Result<Vec<_>>>()?;
        let proj_out = conv_same_zero(inner, channels, 1, vb.pp("proj_out"))?;
        Ok(Self {
            norm,
            proj_in,
            blocks,
            proj_out,
        })
    }

    /// `x` `[B, C, D, H, W]`, `context` `[B, M, context_dim]`.
    pub fn forward(&self, x: &Tensor, context: &Tensor) -> Result<Tensor> {
        let (b, _c, d, h, w) = x.dims5()?;
        let y = self.proj_in.forward(&self.norm.forward(x)?)?;
        let inner = y.dim(1)?;
        let mut t = y.flatten_from(2)?.transpose(1, 2)?.contiguous()?; // [B, DHW, inner]
        for blk in &self.blocks {
            t = blk.forward(&t, context)?;
        }
        let y = t
            .transpose(1, 2)?
            .contiguous()?
            .reshape((b, inner, d, h, w))?;
        self.proj_out.forward(&y)? + x
    }
}

/// Last-dimension softmax: differentiable ops when a gradient is needed, else one pass
/// per row ([`crate::ops::exp::softmax_rows`] on the CPU, candle-nn's fused kernel
/// elsewhere; neither has a backward pass).
pub fn softmax_last(x: &Tensor) -> Result<Tensor> {
    if x.track_op() {
        return candle_nn::ops::softmax(x, D::Minus1);
    }
    if x.device().is_cpu() && x.dtype() == candle_core::DType::F32 {
        let dims = x.dims().to_vec();
        let mut v = x.flatten_all()?.to_vec1::<f32>()?;
        crate::ops::exp::softmax_rows(&mut v, dims[dims.len() - 1]);
        return Tensor::from_vec(v, dims, x.device());
    }
    candle_nn::ops::softmax_last_dim(&x.contiguous()?)
}
