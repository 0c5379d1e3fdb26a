//! The G-HOP denoiser: SDFusion's 3D UNet (after latent-diffusion's `UNetModel`) with
//! spatial transformers cross-attending to a text context. Parameter names match the
//! checkpoint's `glide_model.*` (build with a VarBuilder already at `glide_model`).
//!
//! Layout (official sizes in brackets):
//! - `time_embed.{0,2}`: sinusoid(model_channels) -> Linear -> SiLU -> Linear [64->256->256];
//! - `input_blocks.0.0`: 3^3 conv in -> model_channels; then per level, `num_res_blocks`
//!   blocks `[ResBlock, SpatialTransformer?]` and, except at the last level, a
//!   `Downsample` block (`.0.op`);
//! - `middle_block.{0,1,2}`: ResBlock, SpatialTransformer, ResBlock;
//! - `output_blocks`: per level in reverse, `num_res_blocks + 1` blocks
//!   `[ResBlock(on concat with the skip), SpatialTransformer?, Upsample?]`;
//! - `out.{0,2}`: GroupNorm, SiLU, zero-initialised 3^3 conv -> out_channels.

use candle_core::{DType, Module, Result, Tensor};
use candle_nn::{Linear, VarBuilder};

use super::attention::{SpatialTransformer, TransformerOpts};
use super::blocks::{
    conv_same, conv_same_zero, timestep_embedding, Downsample, ResBlock, ResBlockOpts, Upsample,
};
use super::config::UNetConfig;
use super::norm::{group_norm, GroupNorm};
use crate::ops::Conv3d;

#[derive(Clone, Debug)]
enum Layer {
    Conv(Conv3d),
    Res(ResBlock),
    Attn(SpatialTransformer),
    Down(Downsample),
    Up(Upsample),
}

/// `TimestepEmbedSequential`: layers that get the timestep embedding and/or context.
#[derive(Clone, Debug)]
struct Seq(Vec<Layer>);

impl Seq {
    fn forward(&self, x: &Tensor, p: &mut Pass) -> Result<Tensor> {
        let mut h = x.clone();
        for l in &self.0 {
            h = match l {
                Layer::Conv(c) => c.forward(&h)?,
                Layer::Res(r) => r.forward(&h, &p.emb, p.train)?,
                Layer::Attn(a) => a.forward(&p.split(&h)?, &p.ctx)?,
                Layer::Down(d) => d.forward(&h)?,
                Layer::Up(u) => u.forward(&h)?,
            };
        }
        Ok(h)
    }
}

/// One pass's inputs besides the activation: the timestep embedding, the context and
/// the skip activations; for a guided pair ([`UNet3d::forward_pair`]) not yet split,
/// the embedding of the doubled batch.
struct Pass {
    emb: Tensor,
    ctx: Tensor,
    train: bool,
    hs: Vec<Tensor>,
    unsplit: Option<Tensor>,
}

impl Pass {
    /// `h` for a layer that reads the context: a guided pair is split here, the first
    /// time (the activation and every skip activation so far doubled, the embedding
    /// with them); otherwise `h` as it is.
    fn split(&mut self, h: &Tensor) -> Result<Tensor> {
        match self.unsplit.take() {
            None => Ok(h.clone()),
            Some(emb) => {
                self.emb = emb;
                for s in &mut self.hs {
                    *s = Tensor::cat(&[&*s, &*s], 0)?;
                }
                Tensor::cat(&[h, h], 0)
            }
        }
    }
}

/// The 3D denoising UNet.
#[derive(Clone, Debug)]
pub struct UNet3d {
    cfg: UNetConfig,
    time_in: Linear,
    time_out: Linear,
    input_blocks: Vec<Seq>,
    middle_block: Seq,
    output_blocks: Vec<Seq>,
    out_norm: GroupNorm,
    out_conv: Conv3d,
    dtype: DType,
}

impl UNet3d {
    /// Build (or load) the network; `vb` must already be at the `glide_model` prefix.
    pub fn new(cfg: &UNetConfig, vb: VarBuilder) -> Result<Self> {
        if cfg.channel_mult.is_empty() {
            candle_core::bail!("UNetConfig: channel_mult must not be empty");
        }
        let mc = cfg.model_channels;
        let ted = cfg.time_embed_dim;
        let te = vb.pp("time_embed");
        let time_in = candle_nn::linear(cfg.time_sinusoid_dim, ted, te.pp("0"))?;
        let time_out = candle_nn::linear(ted, ted, te.pp("2"))?;
        let ro = ResBlockOpts {
            emb_channels: ted,
            dropout: cfg.dropout,
            scale_shift: cfg.use_scale_shift_norm,
            groups: cfg.norm_groups,
            eps: cfg.norm_eps,
        };
        let topts = |ch: usize| -> Result<TransformerOpts> {
            let hc = cfg.num_head_channels;
            if hc == 0 || !ch.is_multiple_of(hc) {
                candle_core::bail!("UNetConfig: {ch} channels not divisible by head channels {hc}")
            }
            Ok(TransformerOpts {
                heads: ch / hc,
                dim_head: hc,
                depth: cfg.transformer_depth,
                context_dim: cfg.context_dim,
                ff_mult: cfg.ff_mult,
                groups: cfg.norm_groups,
                norm_eps: cfg.transformer_norm_eps,
                ln_eps: cfg.layer_norm_eps,
            })
        };

        let ib = vb.pp("input_blocks");
        let mut input_blocks = vec![Seq(vec![Layer::Conv(conv_same(
            cfg.in_channels,
            mc,
            3,
            ib.pp("0").pp("0"),
        )?)])];
        let mut chans = vec![mc];
        let mut ch = mc;
        let mut ds = 1;
        let nlev = cfg.channel_mult.len();
        for (level, &mult) in cfg.channel_mult.iter().enumerate() {
            for _ in 0..cfg.num_res_blocks {
                let vbi = ib.pp(input_blocks.len().to_string());
                let out = mult * mc;
                let mut layers = vec![Layer::Res(ResBlock::new(ch, out, ro, vbi.pp("0"))?)];
                ch = out;
                if cfg.attention_resolutions.contains(&ds) {
                    layers.push(Layer::Attn(SpatialTransformer::new(
                        ch,
                        &topts(ch)?,
                        vbi.pp("1"),
                    )?));
                }
                input_blocks.push(Seq(layers));
                chans.push(ch);
            }
            if level + 1 != nlev {
                let vbi = ib.pp(input_blocks.len().to_string());
                input_blocks.push(Seq(vec![Layer::Down(Downsample::new(
                    ch,
                    cfg.resample,
                    vbi.pp("0"),
                )?)]));
                chans.push(ch);
                ds *= 2;
            }
        }

        let mb = vb.pp("middle_block");
        let middle_block = Seq(vec![
            Layer::Res(ResBlock::new(ch, ch, ro, mb.pp("0"))?),
            Layer::Attn(SpatialTransformer::new(ch, &topts(ch)?, mb.pp("1"))?),
            Layer::Res(ResBlock::new(ch, ch, ro, mb.pp("2"))?),
        ]);

        let ob = vb.pp("output_blocks");
        let mut output_blocks = Vec::new();
        for (level, &mult) in cfg.channel_mult.iter().enumerate().rev() {
            for i in 0..=cfg.num_res_blocks {
                let vbo = ob.pp(output_blocks.len().to_string());
                let ich = chans.pop().expect("skip channels");
                let out = mc * mult;
                let mut layers = vec![Layer::Res(ResBlock::new(ch + ich, out, ro, vbo.pp("0"))?)];
                ch = out;
                if cfg.attention_resolutions.contains(&ds) {
                    layers.push(Layer::Attn(SpatialTransformer::new(
                        ch,
                        &topts(ch)?,
                        vbo.pp("1"),
                    )?));
                }
                if level > 0 && i == cfg.num_res_blocks {
                    let idx = layers.len().to_string();
                    layers.push(Layer::Up(Upsample::new(ch, cfg.resample, vbo.pp(idx))?));
                    ds /= 2;
                }
                output_blocks.push(Seq(layers));
            }
        }

        let o = vb.pp("out");
        let out_norm = group_norm(cfg.norm_groups, ch, cfg.norm_eps, o.pp("0"))?;
        let out_conv = conv_same_zero(ch, cfg.out_channels, 3, o.pp("2"))?;
        Ok(Self {
            cfg: cfg.clone(),
            time_in,
            time_out,
            input_blocks,
            middle_block,
            output_blocks,
            out_norm,
            out_conv,
            dtype: vb.dtype(),
        })
    }

    /// The configuration this network was built with.
    pub fn config(&self) -> &UNetConfig {
        &self.cfg
    }

    /// Evaluation forward (no dropout): `x` `[B, in_channels, S, S, S]`, `t` `[B]`
    /// timesteps (any numeric dtype, may be fractional), `context` `[B, M, context_dim]`
    /// (M = 1 for G-HOP's pooled text token). Returns `[B, out_channels, S, S, S]`.
    pub fn forward(&self, x: &Tensor, t: &Tensor, context: &Tensor) -> Result<Tensor> {
        self.forward_t(x, t, context, false)
    }

    /// Forward with dropout active when `train`.
    pub fn forward_t(
        &self,
        x: &Tensor,
        t: &Tensor,
        context: &Tensor,
        train: bool,
    ) -> Result<Tensor> {
        let context = if context.rank() == 2 {
            context.unsqueeze(1)?
        } else {
            context.clone()
        };
        let pass = Pass {
            emb: self.time_embedding(t, x.dim(0)?)?,
            ctx: context,
            train,
            hs: Vec::new(),
            unsplit: None,
        };
        self.run(x, pass)
    }

    /// Classifier-free guidance's pair: `forward([x; x], [t; t], [cond; uncond])`, with
    /// the layers before the first cross-attention run once. The context enters only
    /// there, so until then both halves are one tensor (the shipped prior: a sixth of
    /// the network, its first 16^3 blocks). `[2B, out_channels, S, S, S]`, conditional
    /// first.
    pub fn forward_pair(
        &self,
        x: &Tensor,
        t: &Tensor,
        cond: &Tensor,
        uncond: &Tensor,
    ) -> Result<Tensor> {
        let emb = self.time_embedding(t, x.dim(0)?)?;
        let pass = Pass {
            unsplit: Some(Tensor::cat(&[&emb, &emb], 0)?),
            emb,
            ctx: Tensor::cat(&[cond, uncond], 0)?,
            train: false,
            hs: Vec::new(),
        };
        self.run(x, pass)
    }

    /// The timestep embedding `[B, time_embed_dim]` of `t` (`[B]`, or one for all).
    fn time_embedding(&self, t: &Tensor, b: usize) -> Result<Tensor> {
        let t = if t.elem_count() == 1 && b > 1 {
            t.flatten_all()?.broadcast_as(b)?.contiguous()?
        } else {
            t.flatten_all()?
        };
        let emb = timestep_embedding(&t, self.cfg.time_sinusoid_dim)?.to_dtype(self.dtype)?;
        self.time_out.forward(&self.time_in.forward(&emb)?.silu()?)
    }

    fn run(&self, x: &Tensor, mut p: Pass) -> Result<Tensor> {
        let mut h = x.to_dtype(self.dtype)?;
        for m in &self.input_blocks {
            h = m.forward(&h, &mut p)?;
            p.hs.push(h.clone());
        }
        h = self.middle_block.forward(&h, &mut p)?;
        for m in &self.output_blocks {
            let skip = p.hs.pop().expect("skip activation");
            h = m.forward(&Tensor::cat(&[&h, &skip], 1)?, &mut p)?;
        }
        let out = self.out_conv.forward(&self.out_norm.forward_silu(&h)?)?;
        // A pair still unsplit here (no cross-attention): its halves are equal.
        p.split(&out)
    }
}
