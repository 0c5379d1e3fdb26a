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
        let xs = x.flatten_all()?.to_vec1::<f32>()?;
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
        let mut out = Vec::with_capacity(xs.len());
        for bi in 0..b {
            for g in 0..self.groups {
                let seg = &xs[(bi * c + g * cg) * s..(bi * c + (g + 1) * cg) * s];
                let n = seg.len() as f64;
                let mean = seg.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
                let var = seg
                    .iter()
                    .map(|&v| (f64::from(v) - mean).powi(2))
                    .sum::<f64>()
                    / n;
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
                    let line = &seg[ci * s..(ci + 1) * s];
                    if silu {
                        out.extend(line.iter().map(|&v| silu_f32(v * a + k)));
                    } else {
                        out.extend(line.iter().map(|&v| v * a + k));
                    }
                }
            }
        }
        Tensor::from_vec(out, dims, x.device())
    }
}
