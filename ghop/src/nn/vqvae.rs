//! The first-stage VQ-VAE (taming-transformers' encoder/decoder in 3D, as forked by
//! SDFusion and G-HOP): 64^3 x 1 SDF <-> 16^3 x 3 latent. Parameter names match the
//! checkpoint's `ae.model.*` (build with a VarBuilder already at `ae.model`):
//! `encoder.*`, `decoder.*`, `quantize.embedding.weight`, `quant_conv`,
//! `post_quant_conv`, and the normalisation buffers `mean`, `std`.

use candle_core::{DType, Module, Result, Tensor, D};
use candle_nn::{Init, VarBuilder};

use super::attention::softmax_last;
use super::blocks::{conv_same, upsample_nearest};
use super::config::{OutActivation, VqVaeConfig};
use super::norm::{group_norm, GroupNorm};
use crate::ops::{conv3d_layer, Conv3d, Conv3dConfig};

/// Names (relative to `ae.model`) that are buffers, not trainable parameters.
pub const BUFFER_NAMES: [&str; 2] = ["mean", "std"];

/// Groups of the VQ-VAE GroupNorm for `c` channels (the official rule).
pub fn vq_groups(c: usize) -> usize {
    if c <= 32 {
        (c / 4).max(1)
    } else if !c.is_multiple_of(32) {
        30
    } else {
        32
    }
}

fn norm(c: usize, eps: f64, vb: VarBuilder) -> Result<GroupNorm> {
    group_norm(vq_groups(c), c, eps, vb)
}

/// `ResnetBlock` without timestep input: norm1, swish, conv1, norm2, swish, dropout,
/// conv2, plus `nin_shortcut` (1^3) when the channel count changes.
#[derive(Clone, Debug)]
struct ResnetBlock {
    norm1: GroupNorm,
    conv1: Conv3d,
    norm2: GroupNorm,
    conv2: Conv3d,
    dropout: candle_nn::Dropout,
    shortcut: Option<Conv3d>,
}

impl ResnetBlock {
    fn new(in_c: usize, out_c: usize, cfg: &VqVaeConfig, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            norm1: norm(in_c, cfg.norm_eps, vb.pp("norm1"))?,
            conv1: conv_same(in_c, out_c, 3, vb.pp("conv1"))?,
            norm2: norm(out_c, cfg.norm_eps, vb.pp("norm2"))?,
            conv2: conv_same(out_c, out_c, 3, vb.pp("conv2"))?,
            dropout: candle_nn::Dropout::new(cfg.dropout as f32),
            shortcut: if in_c != out_c {
                Some(conv_same(in_c, out_c, 1, vb.pp("nin_shortcut"))?)
            } else {
                None
            },
        })
    }

    fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let h = self.conv1.forward(&self.norm1.forward_silu(x)?)?;
        let h = self.dropout.forward(&self.norm2.forward_silu(&h)?, train)?;
        let h = self.conv2.forward(&h)?;
        match &self.shortcut {
            Some(s) => s.forward(x)? + h,
            None => x + h,
        }
    }
}

/// Single-head self-attention over all voxels with 1^3 conv q, k, v, proj_out.
#[derive(Clone, Debug)]
struct AttnBlock {
    norm: GroupNorm,
    q: Conv3d,
    k: Conv3d,
    v: Conv3d,
    proj_out: Conv3d,
}

impl AttnBlock {
    fn new(c: usize, cfg: &VqVaeConfig, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            norm: norm(c, cfg.norm_eps, vb.pp("norm"))?,
            q: conv_same(c, c, 1, vb.pp("q"))?,
            k: conv_same(c, c, 1, vb.pp("k"))?,
            v: conv_same(c, c, 1, vb.pp("v"))?,
            proj_out: conv_same(c, c, 1, vb.pp("proj_out"))?,
        })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let (b, c, d, h, w) = x.dims5()?;
        let hn = self.norm.forward(x)?;
        let tok =
            |t: Tensor| -> Result<Tensor> { t.flatten_from(2)?.transpose(1, 2)?.contiguous() };
        let q = tok(self.q.forward(&hn)?)?; // [B, N, C]
        let k = tok(self.k.forward(&hn)?)?;
        let v = tok(self.v.forward(&hn)?)?;
        let att = softmax_last(&(q.matmul(&k.t()?)? * (c as f64).powf(-0.5))?)?;
        let o = att
            .matmul(&v)?
            .transpose(1, 2)?
            .contiguous()?
            .reshape((b, c, d, h, w))?;
        x + self.proj_out.forward(&o)?
    }
}

/// x2 downsampling: zero-pad (0,1) on each axis then 3^3 stride-2 conv, or 2^3 average pool.
#[derive(Clone, Debug)]
struct Down(Option<Conv3d>);

impl Down {
    fn new(c: usize, with_conv: bool, vb: VarBuilder) -> Result<Self> {
        if !with_conv {
            return Ok(Self(None));
        }
        let cfg = Conv3dConfig {
            stride: [2, 2, 2],
            padding: [0, 0, 0],
        };
        Ok(Self(Some(conv3d_layer(c, c, 3, cfg, vb.pp("conv"))?)))
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        match &self.0 {
            Some(conv) => {
                let x = x
                    .pad_with_zeros(2, 0, 1)?
                    .pad_with_zeros(3, 0, 1)?
                    .pad_with_zeros(4, 0, 1)?;
                conv.forward(&x)
            }
            None => {
                let (b, c, d, h, w) = x.dims5()?;
                x.reshape(vec![b, c, d / 2, 2, h / 2, 2, w / 2, 2])?
                    .mean(7)?
                    .mean(5)?
                    .mean(3)
            }
        }
    }
}

/// x2 nearest upsampling, then a 3^3 conv when `with_conv`.
#[derive(Clone, Debug)]
struct Up(Option<Conv3d>);

impl Up {
    fn new(c: usize, with_conv: bool, vb: VarBuilder) -> Result<Self> {
        Ok(Self(if with_conv {
            Some(conv_same(c, c, 3, vb.pp("conv"))?)
        } else {
            None
        }))
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let x = upsample_nearest(x, [2, 2, 2])?;
        match &self.0 {
            Some(c) => c.forward(&x),
            None => Ok(x),
        }
    }
}

#[derive(Clone, Debug)]
struct Level {
    blocks: Vec<ResnetBlock>,
    attn: Vec<AttnBlock>,
}

impl Level {
    /// `num_res_blocks` ResnetBlocks (`block.j`) from `block_in` to `block_out` channels,
    /// each followed by an AttnBlock (`attn.j`) at the attention resolutions.
    fn new(
        block_in: usize,
        block_out: usize,
        res: usize,
        cfg: &VqVaeConfig,
        vb: &VarBuilder,
    ) -> Result<Level> {
        let (mut blocks, mut attn) = (Vec::new(), Vec::new());
        let mut c = block_in;
        for j in 0..cfg.num_res_blocks {
            blocks.push(ResnetBlock::new(
                c,
                block_out,
                cfg,
                vb.pp("block").pp(j.to_string()),
            )?);
            c = block_out;
            if cfg.attn_resolutions.contains(&res) {
                attn.push(AttnBlock::new(c, cfg, vb.pp("attn").pp(j.to_string()))?);
            }
        }
        Ok(Level { blocks, attn })
    }

    fn forward(&self, mut h: Tensor, train: bool) -> Result<Tensor> {
        for (i, b) in self.blocks.iter().enumerate() {
            h = b.forward(&h, train)?;
            if let Some(a) = self.attn.get(i) {
                h = a.forward(&h)?;
            }
        }
        Ok(h)
    }
}

#[derive(Clone, Debug)]
struct Mid {
    block_1: ResnetBlock,
    attn_1: Option<AttnBlock>,
    block_2: ResnetBlock,
}

impl Mid {
    fn new(c: usize, cfg: &VqVaeConfig, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            block_1: ResnetBlock::new(c, c, cfg, vb.pp("block_1"))?,
            attn_1: if cfg.mid_attention {
                Some(AttnBlock::new(c, cfg, vb.pp("attn_1"))?)
            } else {
                None
            },
            block_2: ResnetBlock::new(c, c, cfg, vb.pp("block_2"))?,
        })
    }

    fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let mut h = self.block_1.forward(x, train)?;
        if let Some(a) = &self.attn_1 {
            h = a.forward(&h)?;
        }
        self.block_2.forward(&h, train)
    }
}

fn out_act(x: &Tensor, a: OutActivation) -> Result<Tensor> {
    match a {
        OutActivation::Gelu => x.gelu_erf(),
        OutActivation::Swish => x.silu(),
    }
}

/// `Encoder3D`.
#[derive(Clone, Debug)]
struct Encoder {
    conv_in: Conv3d,
    down: Vec<(Level, Option<Down>)>,
    mid: Mid,
    norm_out: GroupNorm,
    conv_out: Conv3d,
    act: OutActivation,
}

impl Encoder {
    fn new(cfg: &VqVaeConfig, vb: VarBuilder) -> Result<Self> {
        let conv_in = conv_same(cfg.in_channels, cfg.ch, 3, vb.pp("conv_in"))?;
        let n = cfg.ch_mult.len();
        let mut res = cfg.resolution;
        let mut block_in = cfg.ch;
        let mut down = Vec::with_capacity(n);
        for (i, &mult) in cfg.ch_mult.iter().enumerate() {
            let vbl = vb.pp("down").pp(i.to_string());
            let block_out = cfg.ch * mult;
            let level = Level::new(block_in, block_out, res, cfg, &vbl)?;
            block_in = block_out;
            let ds = if i + 1 != n {
                res /= 2;
                Some(Down::new(
                    block_in,
                    cfg.resamp_with_conv,
                    vbl.pp("downsample"),
                )?)
            } else {
                None
            };
            down.push((level, ds));
        }
        let mid = Mid::new(block_in, cfg, vb.pp("mid"))?;
        let norm_out = norm(block_in, cfg.norm_eps, vb.pp("norm_out"))?;
        let zc = if cfg.double_z {
            2 * cfg.z_channels
        } else {
            cfg.z_channels
        };
        let conv_out = conv_same(block_in, zc, 3, vb.pp("conv_out"))?;
        Ok(Self {
            conv_in,
            down,
            mid,
            norm_out,
            conv_out,
            act: cfg.out_activation,
        })
    }

    fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let mut h = self.conv_in.forward(x)?;
        for (lvl, ds) in &self.down {
            h = lvl.forward(h, train)?;
            if let Some(d) = ds {
                h = d.forward(&h)?;
            }
        }
        let h = self.mid.forward(&h, train)?;
        self.conv_out
            .forward(&out_act(&self.norm_out.forward(&h)?, self.act)?)
    }
}

/// `Decoder3D` (as many residual blocks per level as the encoder).
#[derive(Clone, Debug)]
struct Decoder {
    conv_in: Conv3d,
    mid: Mid,
    /// Indexed by level (0 = finest), applied from the coarsest.
    up: Vec<(Level, Option<Up>)>,
    norm_out: GroupNorm,
    conv_out: Conv3d,
    act: OutActivation,
}

impl Decoder {
    fn new(cfg: &VqVaeConfig, vb: VarBuilder) -> Result<Self> {
        let n = cfg.ch_mult.len();
        let mut block_in = cfg.ch * cfg.ch_mult[n - 1];
        let mut res = cfg.resolution >> (n - 1);
        let conv_in = conv_same(cfg.z_channels, block_in, 3, vb.pp("conv_in"))?;
        let mid = Mid::new(block_in, cfg, vb.pp("mid"))?;
        let mut up: Vec<(Level, Option<Up>)> = Vec::with_capacity(n);
        for i in (0..n).rev() {
            let vbl = vb.pp("up").pp(i.to_string());
            let block_out = cfg.ch * cfg.ch_mult[i];
            let level = Level::new(block_in, block_out, res, cfg, &vbl)?;
            block_in = block_out;
            let us = if i != 0 {
                res *= 2;
                Some(Up::new(block_in, cfg.resamp_with_conv, vbl.pp("upsample"))?)
            } else {
                None
            };
            up.insert(0, (level, us));
        }
        let norm_out = norm(block_in, cfg.norm_eps, vb.pp("norm_out"))?;
        let conv_out = conv_same(block_in, cfg.out_ch, 3, vb.pp("conv_out"))?;
        Ok(Self {
            conv_in,
            mid,
            up,
            norm_out,
            conv_out,
            act: cfg.out_activation,
        })
    }

    fn forward(&self, z: &Tensor, train: bool) -> Result<Tensor> {
        let h = self.conv_in.forward(z)?;
        let mut h = self.mid.forward(&h, train)?;
        for (lvl, us) in self.up.iter().rev() {
            h = lvl.forward(h, train)?;
            if let Some(u) = us {
                h = u.forward(&h)?;
            }
        }
        self.conv_out
            .forward(&out_act(&self.norm_out.forward(&h)?, self.act)?)
    }
}

/// The VQ-VAE.
#[derive(Clone, Debug)]
pub struct VqVae {
    cfg: VqVaeConfig,
    encoder: Encoder,
    decoder: Decoder,
    codebook: Tensor,
    quant_conv: Conv3d,
    post_quant_conv: Conv3d,
    mean: Tensor,
    std: Tensor,
}

impl VqVae {
    /// Build (or load) the network; `vb` must already be at the `ae.model` prefix.
    pub fn new(cfg: &VqVaeConfig, vb: VarBuilder) -> Result<Self> {
        if cfg.ch_mult.is_empty() {
            candle_core::bail!("VqVaeConfig: ch_mult must not be empty");
        }
        let encoder = Encoder::new(cfg, vb.pp("encoder"))?;
        let decoder = Decoder::new(cfg, vb.pp("decoder"))?;
        let lim = 1.0 / cfg.n_embed as f64;
        let codebook = vb.pp("quantize").pp("embedding").get_with_hints(
            (cfg.n_embed, cfg.embed_dim),
            "weight",
            Init::Uniform { lo: -lim, up: lim },
        )?;
        let zc = if cfg.double_z {
            2 * cfg.z_channels
        } else {
            cfg.z_channels
        };
        let quant_conv = conv_same(zc, cfg.embed_dim, 1, vb.pp("quant_conv"))?;
        let post_quant_conv =
            conv_same(cfg.embed_dim, cfg.z_channels, 1, vb.pp("post_quant_conv"))?;
        let bshape = (1, cfg.in_channels, 1, 1, 1);
        let mean = vb.get_with_hints(bshape, "mean", Init::Const(0.0))?;
        let std = vb.get_with_hints(bshape, "std", Init::Const(1.0))?;
        Ok(Self {
            cfg: cfg.clone(),
            encoder,
            decoder,
            codebook,
            quant_conv,
            post_quant_conv,
            mean,
            std,
        })
    }

    /// The configuration this network was built with.
    pub fn config(&self) -> &VqVaeConfig {
        &self.cfg
    }

    /// The codebook `[n_embed, embed_dim]`.
    pub fn codebook(&self) -> &Tensor {
        &self.codebook
    }

    /// (x - mean) / std with the checkpoint's buffers (applied to inputs before `encode`).
    pub fn norm(&self, x: &Tensor) -> Result<Tensor> {
        x.broadcast_sub(&self.mean)?.broadcast_div(&self.std)
    }

    /// Inverse of [`VqVae::norm`].
    pub fn unnorm(&self, x: &Tensor) -> Result<Tensor> {
        x.broadcast_mul(&self.std)?.broadcast_add(&self.mean)
    }

    /// Encode without quantisation: `[B, 1, 64, 64, 64]` -> `[B, embed_dim, 16, 16, 16]`
    /// (encoder then `quant_conv`).
    pub fn encode(&self, x: &Tensor) -> Result<Tensor> {
        self.encode_t(x, false)
    }

    /// [`VqVae::encode`] with dropout active when `train`.
    pub fn encode_t(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        self.quant_conv.forward(&self.encoder.forward(x, train)?)
    }

    /// Replace every voxel's vector by its nearest codebook entry (squared Euclidean,
    /// computed in f32 as |z|^2 + |e|^2 - 2 z.e like the official code). Returns `(zq, indices)`, `zq` shaped like `h`
    /// `[B, E, D, H, W]` with a straight-through gradient to `h`, `indices` `[B, D, H, W]`
    /// (u32).
    pub fn quantize(&self, h: &Tensor) -> Result<(Tensor, Tensor)> {
        quantize_nearest(h, &self.codebook)
    }

    /// Decode already-quantised latents: `post_quant_conv` then the decoder.
    pub fn decode(&self, zq: &Tensor) -> Result<Tensor> {
        self.decode_t(zq, false)
    }

    /// [`VqVae::decode`] with dropout active when `train`.
    pub fn decode_t(&self, zq: &Tensor, train: bool) -> Result<Tensor> {
        self.decoder
            .forward(&self.post_quant_conv.forward(zq)?, train)
    }

    /// Quantise then decode (the official `VQModelWrapper.decode`).
    pub fn quantize_decode(&self, h: &Tensor) -> Result<Tensor> {
        let (zq, _) = self.quantize(h)?;
        self.decode(&zq)
    }
}

/// Nearest-codebook quantisation of `h` `[B, E, D, H, W]` against `codebook` `[K, E]`;
/// see [`VqVae::quantize`].
pub fn quantize_nearest(h: &Tensor, codebook: &Tensor) -> Result<(Tensor, Tensor)> {
    let (b, e, d, hh, w) = h.dims5()?;
    let (k, e2) = codebook.dims2()?;
    if e != e2 {
        candle_core::bail!("quantize: latent has {e} channels, codebook vectors {e2}");
    }
    let z = h.permute((0, 2, 3, 4, 1))?.contiguous()?; // [B, D, H, W, E]
    let zf = z
        .reshape((b * d * hh * w, e))?
        .detach()
        .to_dtype(DType::F32)?;
    let cb = codebook.detach().to_dtype(DType::F32)?;
    let cb_t = cb.t()?.contiguous()?;
    let cb_sq = cb.sqr()?.sum(1)?.reshape((1, k))?;
    let n = zf.dim(0)?;
    // Bound the [rows, K] distance matrix to ~16M entries.
    let rows = (16_777_216 / k.max(1)).clamp(1, n.max(1));
    let mut idx = Vec::with_capacity(n.div_ceil(rows));
    let mut start = 0;
    while start < n {
        let len = rows.min(n - start);
        let zc = zf.narrow(0, start, len)?;
        let dist = zc
            .sqr()?
            .sum_keepdim(1)?
            .broadcast_add(&cb_sq)?
            .sub(&(zc.matmul(&cb_t)? * 2.0)?)?;
        idx.push(dist.argmin(D::Minus1)?);
        start += len;
    }
    let idx = Tensor::cat(&idx, 0)?;
    let zq = codebook
        .index_select(&idx, 0)?
        .reshape((b, d, hh, w, e))?
        .to_dtype(h.dtype())?;
    let z = z.reshape((b, d, hh, w, e))?;
    // Straight-through: value of zq, gradient of z.
    let zq = (&z + (zq - &z)?.detach())?;
    let zq = zq.permute((0, 4, 1, 2, 3))?.contiguous()?;
    Ok((zq, idx.reshape((b, d, hh, w))?))
}
