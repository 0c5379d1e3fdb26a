//! GroupNorm, alone or followed by the FiLM modulation and SiLU that the residual
//! blocks apply after it.
//!
//! With autograd (training) it is candle-nn's GroupNorm and candle ops. Without (frozen
//! weights on the CPU: sampling, SDS, ranking) one kernel computes each group's
//! statistics and writes `silu((x - mean) / std * gamma (1 + scale) + ...)` in a single
//! pass, where the composed version makes about ten passes over the tensor.

use candle_core::{DType, Module, Result, Tensor};
use candle_nn::{Init, VarBuilder};

use crate::ops::exp::silu_f32;

/// GroupNorm over `[B, C, ...]` with per-channel `weight` and `bias`.
#[derive(Clone, Debug)]
pub struct GroupNorm {
    weight: Tensor,
    bias: Tensor,
    groups: usize,
    eps: f64,
}

/// A [`GroupNorm`] at `vb` (weight 1, bias 0 when created), as `candle_nn::group_norm`.
pub fn group_norm(groups: usize, channels: usize, eps: f64, vb: VarBuilder) -> Result<GroupNorm> {
    if groups == 0 || !channels.is_multiple_of(groups) {
        candle_core::bail!("GroupNorm: {channels} channels do not split into {groups} groups");
    }
    Ok(GroupNorm {
        weight: vb.get_with_hints(channels, "weight", Init::Const(1.0))?,
        bias: vb.get_with_hints(channels, "bias", Init::Const(0.0))?,
        groups,
        eps,
    })
}

impl Module for GroupNorm {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.apply(x, None, false)
    }
}

impl GroupNorm {
    /// `silu(norm(x))`.
    pub fn forward_silu(&self, x: &Tensor) -> Result<Tensor> {
        self.apply(x, None, true)
    }

    /// `silu(norm(x) * (1 + scale) + shift)`, `scale` and `shift` `[B, C, 1, 1, 1]`.
    pub fn forward_film_silu(&self, x: &Tensor, scale: &Tensor, shift: &Tensor) -> Result<Tensor> {
        self.apply(x, Some((scale, shift)), true)
    }

    fn apply(&self, x: &Tensor, film: Option<(&Tensor, &Tensor)>, silu: bool) -> Result<Tensor> {
        let tracking = x.track_op()
            || self.weight.track_op()
            || self.bias.track_op()
            || film.is_some_and(|(a, b)| a.track_op() || b.track_op());
        if !tracking && x.device().is_cpu() && x.dtype() == DType::F32 {
            return self.fused(x, film, silu);
        }
        let c = self.weight.dim(0)?;
        let gn = candle_nn::GroupNorm::new(
            self.weight.clone(),
            self.bias.clone(),
            c,
            self.groups,
            self.eps,
        )?;
        let mut h = gn.forward(x)?;
        if let Some((scale, shift)) = film {
            h = h.broadcast_mul(&(scale + 1.0)?)?.broadcast_add(shift)?;
        }
        if silu {
            h = h.silu()?;
        }
        Ok(h)
    }

    fn fused(&self, x: &Tensor, film: Option<(&Tensor, &Tensor)>, silu: bool) -> Result<Tensor> {
        let dims = x.dims().to_vec();
        let (b, c) = (dims[0], dims[1]);
        if self.weight.dim(0)? != c {
            candle_core::bail!("GroupNorm of {} channels on {dims:?}", self.weight.dim(0)?);
        }
        let s = x.elem_count() / (b * c).max(1);
        let w = self.weight.to_vec1::<f32>()?;
        let bias = self.bias.to_vec1::<f32>()?;
        let film = film
            .map(|(a, f)| -> Result<(Vec<f32>, Vec<f32>)> {
                Ok((a.flatten_all()?.to_vec1()?, f.flatten_all()?.to_vec1()?))
            })
            .transpose()?;
        if film
            .as_ref()
            .is_some_and(|(a, f)| a.len() != b * c || f.len() != b * c)
        {
            candle_core::bail!("GroupNorm: FiLM scale/shift do not match {dims:?}");
        }
        let cg = c / self.groups;
        let out = crate::ops::with_f32(x, |xs| {
            let mut out = Vec::with_capacity(xs.len());
            for bi in 0..b {
                for g in 0..self.groups {
                    let seg = &xs[(bi * c + g * cg) * s..(bi * c + (g + 1) * cg) * s];
                    let (mean, var) = mean_var(seg);
                    let rstd = 1.0 / (var + self.eps).sqrt();
                    for ci in 0..cg {
                        let ch = g * cg + ci;
                        // y = a x + k, with the FiLM folded in.
                        let mut a = f64::from(w[ch]) * rstd;
                        let mut k = f64::from(bias[ch]) - mean * a;
                        if let Some((scale, shift)) = &film {
                            let f = 1.0 + f64::from(scale[bi * c + ch]);
                            a *= f;
                            k = k * f + f64::from(shift[bi * c + ch]);
                        }
                        let (a, k) = (a as f32, k as f32);
                        affine_into(&seg[ci * s..(ci + 1) * s], a, k, silu, &mut out);
                    }
                }
            }
            out
        })?;
        Tensor::from_vec(out, dims, x.device())
    }
}

crate::ops::multiversion! {
    /// Mean and (biased) variance of `x`, summed in f64 in eight interleaved partial sums
    /// (a fixed order: the same bits whatever runs it).
    fn mean_var(x: &[f32]) -> (f64, f64) {
        let n = x.len() as f64;
        let mean = lane_sum(x, f64::from) / n;
        (mean, lane_sum(x, |v| (f64::from(v) - mean).powi(2)) / n)
    }
}

/// `sum f(v)` over `x` in eight interleaved f64 partial sums, then the tail.
#[inline(always)]
fn lane_sum(x: &[f32], f: impl Fn(f32) -> f64) -> f64 {
    let mut acc = [0f64; 8];
    let mut chunks = x.chunks_exact(8);
    for c in &mut chunks {
        for (a, &v) in acc.iter_mut().zip(c) {
            *a += f(v);
        }
    }
    acc.iter().sum::<f64>() + chunks.remainder().iter().map(|&v| f(v)).sum::<f64>()
}

crate::ops::multiversion! {
    /// Appends `a x + k` (then SiLU when `silu`) for each `x` of `line`.
    fn affine_into(line: &[f32], a: f32, k: f32, silu: bool, out: &mut Vec<f32>) {
        // A loop over a slice, not `extend` (its loop would be compiled apart, without
        // the wide build's features).
        let start = out.len();
        out.resize(start + line.len(), 0.0);
        let dst = &mut out[start..];
        if silu {
            for (o, &v) in dst.iter_mut().zip(line) {
                *o = silu_f32(v * a + k);
            }
        } else {
            for (o, &v) in dst.iter_mut().zip(line) {
                *o = v * a + k;
            }
        }
    }
}
