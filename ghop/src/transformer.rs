//! Pieces the two text encoders share (`minilm`: BERT, `clip`: CLIP's text tower): a
//! dense layer stored for fast CPU matmuls and multi-head self-attention over one
//! unpadded sequence.

use candle_core::{Device, Result, Tensor};
use candle_nn::VarBuilder;

/// A linear layer with its weight stored transposed ([in, out], contiguous): candle's
/// `Linear` multiplies by a transposed view, twice as slow on CPU at these sizes.
pub(crate) struct Dense {
    wt: Tensor,
    b: Tensor,
}

impl Dense {
    /// `names` are concatenated along the output (one matmul for query, key, value).
    pub(crate) fn load(vb: &VarBuilder, names: &[&str], (i, o): (usize, usize)) -> Result<Dense> {
        let (mut w, mut b) = (vec![], vec![]);
        for n in names {
            w.push(vb.get((o, i), &format!("{n}.weight"))?);
            b.push(vb.get(o, &format!("{n}.bias"))?);
        }
        Ok(Dense {
            wt: Tensor::cat(&w, 0)?.t()?.contiguous()?,
            b: Tensor::cat(&b, 0)?,
        })
    }

    pub(crate) fn forward(&self, x: &Tensor) -> Result<Tensor> {
        x.matmul(&self.wt)?.broadcast_add(&self.b)
    }
}

/// Scaled dot-product attention of one sequence: `qkv` is [L, 3H] (query, key, value
/// side by side), the result [L, H]. `causal` lets position i see positions <= i only
/// (CLIP); without it every position sees all (BERT on an unpadded text).
pub(crate) fn self_attention(qkv: &Tensor, heads: usize, causal: bool) -> Result<Tensor> {
    let (n, three_h) = qkv.dims2()?;
    let h = three_h / 3;
    let dh = h / heads;
    // [L, H] -> [heads, L, dh]
    let split = |t: Tensor| t.reshape((n, heads, dh))?.transpose(0, 1)?.contiguous();
    let q = split(qkv.narrow(1, 0, h)?)?;
    let k = split(qkv.narrow(1, h, h)?)?;
    let v = split(qkv.narrow(1, 2 * h, h)?)?;
    let mut att = (q.matmul(&k.t()?)? * (1.0 / (dh as f64).sqrt()))?;
    if causal && n > 1 {
        let mask: Vec<f32> = (0..n * n)
            .map(|i| {
                if i % n > i / n {
                    f32::NEG_INFINITY
                } else {
                    0.0
                }
            })
            .collect();
        let mask = Tensor::from_vec(mask, (n, n), &Device::Cpu)?.to_device(qkv.device())?;
        att = att.broadcast_add(&mask)?;
    }
    let att = candle_nn::ops::softmax_last_dim(&att)?;
    att.matmul(&v)?
        .transpose(0, 1)?
        .contiguous()?
        .reshape((n, h))
}
