//! 3D convolution (PyTorch `Conv3d` semantics: cross-correlation, zero padding,
//! dilation 1, groups 1) composed from candle ops.
//!
//! Two implementations:
//! - [`conv3d_slices`]: the depth axis is folded into the batch and the `kd` depth taps
//!   are folded into the channels, so that the whole 3D convolution is one candle
//!   `conv2d` call (`[B*D', kd*C, H, W] * [O, kd*C, kh, kw]`). candle's conv2d is a tiled
//!   im2col + gemm on CPU and cuDNN/im2col on CUDA, and has a backward pass.
//! - [`conv3d_im2col`]: an explicit im2col (`narrow`/`index_select` + `stack`) followed by
//!   one matmul, chunked over output depth so that the column buffer stays bounded.
//! - [`conv3d_direct`]: the same column buffer written in one pass over the input by
//!   plain loops (CPU, f32, no autograd): for inference, where candle's strided copies
//!   behind `stack` cost as much as the matmul.
//!
//! [`conv3d`] picks between them (see its docs); the slice version needs equal H and W
//! strides (candle's conv2d has one stride for both).

use super::conv_tiles;
use candle_core::{DType, Module, Result, Tensor};
use candle_nn::{Init, VarBuilder};

/// Stride and zero padding per axis, in (depth, height, width) order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Conv3dConfig {
    pub stride: [usize; 3],
    pub padding: [usize; 3],
}

impl Default for Conv3dConfig {
    fn default() -> Self {
        Self {
            stride: [1, 1, 1],
            padding: [0, 0, 0],
        }
    }
}

impl Conv3dConfig {
    /// Same stride and padding on all three axes.
    pub fn uniform(stride: usize, padding: usize) -> Self {
        Self {
            stride: [stride; 3],
            padding: [padding; 3],
        }
    }
}

/// Upper bound (in elements) for the intermediate buffers built per chunk.
const CHUNK_ELEMS: usize = 64 * 1024 * 1024;

struct Dims {
    b: usize,
    c: usize,
    o: usize,
    k: [usize; 3],
    i: [usize; 3],
    out: [usize; 3],
}

fn check_dims(x: &Tensor, w: &Tensor, b: Option<&Tensor>, cfg: &Conv3dConfig) -> Result<Dims> {
    let (bs, c, d, h, wd) = x.dims5()?;
    let (o, ci, kd, kh, kw) = w.dims5()?;
    if c != ci {
        candle_core::bail!("conv3d: input has {c} channels but the kernel expects {ci}");
    }
    if let Some(b) = b {
        let bd = b.dims1()?;
        if bd != o {
            candle_core::bail!("conv3d: bias has {bd} elements, kernel has {o} outputs");
        }
    }
    let i = [d, h, wd];
    let k = [kd, kh, kw];
    let mut out = [0; 3];
    for a in 0..3 {
        if cfg.stride[a] == 0 {
            candle_core::bail!("conv3d: stride must be positive, got {:?}", cfg.stride);
        }
        let padded = i[a] + 2 * cfg.padding[a];
        if padded < k[a] {
            candle_core::bail!(
                "conv3d: padded input {:?} (+2*{:?}) smaller than kernel {:?}",
                i,
                cfg.padding,
                k
            );
        }
        out[a] = (padded - k[a]) / cfg.stride[a] + 1;
    }
    Ok(Dims {
        b: bs,
        c,
        o,
        k,
        i,
        out,
    })
}

/// Picks `n` entries along `dim` starting at `start` with step `step`.
fn strided_select(x: &Tensor, dim: usize, start: usize, n: usize, step: usize) -> Result<Tensor> {
    if step == 1 || n == 1 {
        x.narrow(dim, start, n)
    } else {
        let idx: Vec<u32> = (0..n).map(|j| (start + j * step) as u32).collect();
        let idx = Tensor::from_vec(idx, n, x.device())?;
        // candle's CPU index_select wants a contiguous source.
        if x.is_contiguous() {
            x.index_select(&idx, dim)
        } else {
            x.contiguous()?.index_select(&idx, dim)
        }
    }
}

fn add_bias(y: Tensor, b: Option<&Tensor>) -> Result<Tensor> {
    match b {
        None => Ok(y),
        Some(b) => {
            let o = b.dims1()?;
            y.broadcast_add(&b.reshape((1, o, 1, 1, 1))?)
        }
    }
}

/// 3D convolution. `x`: `[B, C, D, H, W]`, `w`: `[O, C, kd, kh, kw]`, `b`: `[O]`;
/// zero padding; returns `[B, O, D', H', W']` with `D' = (D + 2 pd - kd) / sd + 1` etc.
/// (PyTorch's `Conv3d`: cross-correlation, dilation 1, groups 1).
///
/// Without autograd (inputs and weights plain tensors, f32 on the CPU: sampling, SDS,
/// ranking) it is [`conv3d_direct`], faster than the explicit im2col
/// (`cargo run --release -p ghop --example timings -- conv`, one thread: 16 channels at
/// 16^3, batch 2, 2.6 ms vs 10.4 ms; 64 channels at 64^3 2.6 s vs 3.5 s, where the
/// tiled kernel's 64 input planes no longer fit the caches). With autograd (measured on 2 CPU
/// threads, 64 channels, 3^3 kernel): the explicit im2col is faster for small grids
/// (16^3: forward ≈ equal, backward 0.13 s vs 0.23 s) and for large inputs that track
/// a graph (64^3 forward 5.0 s vs 7.4 s, buffer chunked), but keeps all 27 shifted copies alive for backward (64^3 with grad: 4.9 GB peak vs
/// 1.1 GB), so training-mode calls with a large column buffer use the conv2d-over-slices
/// version.
pub fn conv3d(x: &Tensor, w: &Tensor, b: Option<&Tensor>, cfg: Conv3dConfig) -> Result<Tensor> {
    let dm = check_dims(x, w, b, &cfg)?;
    let col_elems = dm.b * dm.c * dm.k.iter().product::<usize>() * dm.out.iter().product::<usize>();
    let tracking = x.track_op() || w.track_op() || b.is_some_and(|b| b.track_op());
    let direct_ok = x.device().is_cpu() && x.dtype() == DType::F32 && w.dtype() == DType::F32;
    if !tracking && direct_ok {
        return conv3d_direct(x, w, b, cfg);
    }
    if cfg.stride[1] != cfg.stride[2] || col_elems <= SMALL_COL_ELEMS || !tracking {
        conv3d_im2col(x, w, b, cfg)
    } else {
        conv3d_slices(x, w, b, cfg)
    }
}

/// Runs `chunk(start, n)` over output depths `start..start + n`, as many slices at a time
/// as keep `per_slice` elements each within `CHUNK_ELEMS`, and concatenates the results
/// along `dim`.
fn by_depth_chunks(
    od: usize,
    per_slice: usize,
    dim: usize,
    mut chunk: impl FnMut(usize, usize) -> Result<Tensor>,
) -> Result<Tensor> {
    let step = (CHUNK_ELEMS / per_slice.max(1)).clamp(1, od);
    let mut outs = Vec::with_capacity(od.div_ceil(step));
    let mut start = 0;
    while start < od {
        let n = step.min(od - start);
        outs.push(chunk(start, n)?);
        start += n;
    }
    if outs.len() == 1 {
        Ok(outs.pop().unwrap())
    } else {
        Tensor::cat(&outs, dim)
    }
}

/// Column buffers up to this many elements (128 MB in f32) go through im2col even when
/// gradients are tracked.
const SMALL_COL_ELEMS: usize = 32 * 1024 * 1024;

/// 3D convolution as one candle `conv2d` per depth chunk: depth folded into the batch,
/// the `kd` depth taps folded into the input channels. Requires equal H and W strides.
pub fn conv3d_slices(
    x: &Tensor,
    w: &Tensor,
    b: Option<&Tensor>,
    cfg: Conv3dConfig,
) -> Result<Tensor> {
    let dm = check_dims(x, w, b, &cfg)?;
    let [sd, sh, sw] = cfg.stride;
    if sh != sw {
        candle_core::bail!("conv3d_slices: H and W strides differ ({sh} vs {sw})");
    }
    let [pd, ph, pw] = cfg.padding;
    let [kd, kh, kw] = dm.k;
    let [_, h, wd] = dm.i;
    let [od, oh, ow] = dm.out;
    let (bs, c, o) = (dm.b, dm.c, dm.o);

    // [B, D, C, H, W], zero padded in depth (and in H/W when the paddings differ,
    // since candle's conv2d takes one padding for both).
    let mut xp = x.permute((0, 2, 1, 3, 4))?;
    if pd > 0 {
        xp = xp.pad_with_zeros(1, pd, pd)?;
    }
    let conv_pad = if ph == pw {
        ph
    } else {
        xp = xp.pad_with_zeros(3, ph, ph)?.pad_with_zeros(4, pw, pw)?;
        0
    };
    // candle 0.9.2's CPU conv2d (conv2d_tiled) misreads an NCHW input whose C == H == W
    // as NHWC (huggingface/candle#3404, fixed upstream after 0.9.2). Dodge it with one extra
    // zero column on the right whose output column is dropped again below.
    let dodge = xp.device().is_cpu() && kd * c == xp.dim(3)? && xp.dim(3)? == xp.dim(4)?;
    if dodge {
        xp = xp.pad_with_zeros(4, 0, 1)?;
    }
    let xp = xp.contiguous()?;
    let (hp, wp) = (h + 2 * conv_pad, wd + 2 * conv_pad);
    let (hp_in, wp_in) = (xp.dim(3)?, xp.dim(4)?);

    // Kernel [O, C, kd, kh, kw] -> [O, kd*C, kh, kw] (depth-tap major, matching the input).
    let w2 = w.permute((0, 2, 1, 3, 4))?.reshape((o, kd * c, kh, kw))?;

    // Chunk the output depth so that the stacked input and the conv2d im2col buffer stay
    // bounded.
    let per_slice = (bs * kd * c * hp * wp).max(bs * oh * ow * kd * c * kh * kw);
    let y = by_depth_chunks(od, per_slice, 1, |start, n| {
        // For each depth tap a: input depth indices (start + j) * sd + a, j < n.
        let taps = (0..kd)
            .map(|a| strided_select(&xp, 1, start * sd + a, n, sd))
            .collect::<Result<Vec<_>>>()?;
        // [B, n, kd, C, H, W] -> [B*n, kd*C, H, W]
        let xs = if kd == 1 {
            taps[0].clone()
        } else {
            Tensor::stack(&taps, 2)?
        };
        let xs = xs.reshape((bs * n, kd * c, hp_in, wp_in))?;
        let mut y = xs.conv2d(&w2, conv_pad, sh, 1, 1)?; // [B*n, O, oh, ow (+1)]
        if dodge {
            y = y.narrow(3, 0, ow)?;
        }
        y.reshape((bs, n, o, oh, ow))
    })?;
    let y = y.permute((0, 2, 1, 3, 4))?.contiguous()?;
    add_bias(y, b)
}

/// 3D convolution as explicit im2col + matmul, chunked over output depth.
pub fn conv3d_im2col(
    x: &Tensor,
    w: &Tensor,
    b: Option<&Tensor>,
    cfg: Conv3dConfig,
) -> Result<Tensor> {
    let dm = check_dims(x, w, b, &cfg)?;
    let [sd, sh, sw] = cfg.stride;
    let [pd, ph, pw] = cfg.padding;
    let [kd, kh, kw] = dm.k;
    let [od, oh, ow] = dm.out;
    let (bs, c, o) = (dm.b, dm.c, dm.o);
    let kvol = kd * kh * kw;

    let mut xp = x.clone();
    for (dim, p) in [(2, pd), (3, ph), (4, pw)] {
        if p > 0 {
            xp = xp.pad_with_zeros(dim, p, p)?;
        }
    }
    // [O, C*kvol] with (c, a, b, e) ordering, c major.
    let w2 = w.reshape((1, o, c * kvol))?;

    let per_slice = bs * c * kvol * oh * ow;
    let y = by_depth_chunks(od, per_slice, 2, |start, n| {
        let mut cols = Vec::with_capacity(kvol);
        for a in 0..kd {
            let xa = strided_select(&xp, 2, start * sd + a, n, sd)?;
            for bb in 0..kh {
                let xb = strided_select(&xa, 3, bb, oh, sh)?;
                for e in 0..kw {
                    cols.push(strided_select(&xb, 4, e, ow, sw)?);
                }
            }
        }
        // [B, C, kvol, n, oh, ow] -> [B, C*kvol, n*oh*ow]
        let col = Tensor::stack(&cols, 2)?.reshape((bs, c * kvol, n * oh * ow))?;
        let y = w2.broadcast_matmul(&col)?; // [B, O, n*oh*ow]
        y.reshape((bs, o, n, oh, ow))
    })?;
    add_bias(y, b)
}

/// The kernel's taps `(depth, height, width)` in weight order.
pub(super) fn taps([kd, kh, kw]: [usize; 3]) -> impl Iterator<Item = (usize, usize, usize)> {
    (0..kd).flat_map(move |a| (0..kh).flat_map(move |b| (0..kw).map(move |e| (a, b, e))))
}

/// Inference convolution on the CPU (f32, no autograd). With stride 1 and whole vectors
/// of 8 per output line (the UNets' convolutions) the zero-padded input goes straight to
/// a register-tiled kernel ([`conv_tiles`]). Otherwise the column buffer
/// `[B, C*k^3, D'*H'*W']` is appended row after row from the zero-padded input (a row
/// per channel and tap, each a run of `W'` values per output line, so nothing is
/// zeroed or transposed), and one batched matmul `[O, C*k^3 (+1)] x cols` writes
/// `[B, O, D'H'W']`, already in NCDHW order; the bias is the kernel's last column
/// against a row of ones. A 1^3 kernel without padding or stride is the matmul alone.
pub fn conv3d_direct(
    x: &Tensor,
    w: &Tensor,
    b: Option<&Tensor>,
    cfg: Conv3dConfig,
) -> Result<Tensor> {
    let dm = check_dims(x, w, b, &cfg)?;
    if !x.device().is_cpu() || x.dtype() != DType::F32 {
        candle_core::bail!("conv3d_direct: f32 on the CPU only, got {:?}", x.dtype());
    }
    let [sd, sh, sw] = cfg.stride;
    let [pd, ph, pw] = cfg.padding;
    let [kd, kh, kw] = dm.k;
    let [id, ih, iw] = dm.i;
    let [od, oh, ow] = dm.out;
    let (bs, c, o) = (dm.b, dm.c, dm.o);
    let kvol = kd * kh * kw;
    let kk = c * kvol;
    let x = x.detach();
    if kvol == 1 && cfg == Conv3dConfig::default() {
        let w2 = w.detach().reshape((1, o, kk))?;
        let y = w2.broadcast_matmul(&x.reshape((bs, c, id * ih * iw))?)?;
        return add_bias(
            y.reshape((bs, o, od, oh, ow))?,
            b.map(Tensor::detach).as_ref(),
        );
    }
    let (zd, zh, zw) = (id + 2 * pd, ih + 2 * ph, iw + 2 * pw);
    let xp = super::with_f32(&x, |xs| {
        if pd + ph + pw == 0 {
            return xs.to_vec();
        }
        let mut xp = vec![0f32; bs * c * zd * zh * zw];
        for (bc, src) in xs.chunks_exact(id * ih * iw).enumerate() {
            for z in 0..id {
                for y in 0..ih {
                    let d = ((bc * zd + z + pd) * zh + y + ph) * zw + pw;
                    xp[d..d + iw].copy_from_slice(&src[(z * ih + y) * iw..][..iw]);
                }
            }
        }
        xp
    })?;
    if cfg.stride == [1, 1, 1] && conv_tiles::fits(ow) {
        let shape = conv_tiles::Shape {
            b: bs,
            c,
            o,
            z: [zd, zh, zw],
            k: dm.k,
            out: dm.out,
        };
        let ws = w.detach().flatten_all()?.to_vec1::<f32>()?;
        let bv = b.map(|b| b.detach().to_vec1::<f32>()).transpose()?;
        let y = conv_tiles::conv(&xp, &ws, bv.as_deref(), &shape);
        return Tensor::from_vec(y, (bs, o, od, oh, ow), x.device());
    }
    // The bias rides in the matmul: one more column of the kernel, one more row of ones.
    let (w2, rows_k) = match b {
        Some(b) => {
            let wb = Tensor::cat(
                &[w.detach().reshape((o, kk))?, b.detach().reshape((o, 1))?],
                1,
            )?;
            (wb.reshape((1, o, kk + 1))?, kk + 1)
        }
        None => (w.detach().reshape((1, o, kk))?, kk),
    };
    let per_slice = bs * kk * oh * ow;
    let y = by_depth_chunks(od, per_slice, 2, |start, n| {
        let rows = n * oh * ow;
        let mut col = Vec::with_capacity(bs * rows_k * rows);
        let zvol = zd * zh * zw;
        for item in xp.chunks_exact(c * zvol) {
            for vol in item.chunks_exact(zvol) {
                for (a, bb, e) in taps(dm.k) {
                    for z in start..start + n {
                        for y in 0..oh {
                            let line = ((z * sd + a) * zh + y * sh + bb) * zw + e;
                            if sw == 1 {
                                col.extend_from_slice(&vol[line..line + ow]);
                            } else {
                                col.extend((0..ow).map(|xx| vol[line + xx * sw]));
                            }
                        }
                    }
                }
            }
            col.resize(col.len() + (rows_k - kk) * rows, 1.0); // the bias row
        }
        let col = Tensor::from_vec(col, (bs, rows_k, rows), x.device())?;
        w2.broadcast_matmul(&col)?.reshape((bs, o, n, oh, ow))
    })?;
    Ok(y)
}

#[derive(Clone, Debug)]
pub struct Conv3d {
    pub weight: Tensor,
    pub bias: Option<Tensor>,
    pub cfg: Conv3dConfig,
}

impl Conv3d {
    pub fn new(weight: Tensor, bias: Option<Tensor>, cfg: Conv3dConfig) -> Self {
        Self { weight, bias, cfg }
    }
}

impl Module for Conv3d {
    fn forward(&self, xs: &Tensor) -> Result<Tensor> {
        conv3d(xs, &self.weight, self.bias.as_ref(), self.cfg)
    }
}

/// Parameters `weight` `[out_c, in_c, k, k, k]` and `bias` `[out_c]` under `vb`, named as
/// `torch.nn.Conv3d` names them, with PyTorch's default init (kaiming-uniform with
/// `a = sqrt(5)`, i.e. uniform ±1/sqrt(fan_in), and bias uniform ±1/sqrt(fan_in)).
pub fn conv3d_layer(
    in_c: usize,
    out_c: usize,
    k: usize,
    cfg: Conv3dConfig,
    vb: VarBuilder,
) -> Result<Conv3d> {
    let fan_in = in_c * k * k * k;
    let bound = 1.0 / (fan_in as f64).sqrt();
    let init = Init::Uniform {
        lo: -bound,
        up: bound,
    };
    let weight = vb.get_with_hints((out_c, in_c, k, k, k), "weight", init)?;
    let bias = vb.get_with_hints(out_c, "bias", init)?;
    Ok(Conv3d {
        weight,
        bias: Some(bias),
        cfg,
    })
}
