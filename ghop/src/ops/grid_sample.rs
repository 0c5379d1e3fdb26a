//! Trilinear grid sampling, `torch.nn.functional.grid_sample(input, grid,
//! mode="bilinear", padding_mode="border", align_corners=True)` for 5-D input, composed
//! from candle ops (floor on detached coordinates, `index_select` of the 8 corners,
//! differentiable corner weights) so that autograd reaches both `input` and `grid`.

use candle_core::{DType, Result, Tensor};

/// Trilinear sampling with border padding and `align_corners=True`.
///
/// `input`: `[B, C, D, H, W]`; `grid`: `[B, Do, Ho, Wo, 3]` whose last axis is
/// `(x, y, z)` in `[-1, 1]`, `x` indexing W, `y` H and `z` D (`-1` is the first voxel
/// centre, `+1` the last; coordinates outside are clamped to the border).
/// Returns `[B, C, Do, Ho, Wo]`. Differentiable w.r.t. `input` and `grid` (the grid
/// gradient is zero where a coordinate is clamped, as in PyTorch).
pub fn grid_sample_3d(input: &Tensor, grid: &Tensor) -> Result<Tensor> {
    let (b, c, d, h, w) = input.dims5()?;
    let (gb, o_d, o_h, o_w, three) = grid.dims5()?;
    if gb != b || three != 3 {
        candle_core::bail!(
            "grid_sample_3d: grid {:?} does not match input {:?} (want [B, Do, Ho, Wo, 3])",
            grid.shape(),
            input.shape()
        );
    }
    if d == 0 || h == 0 || w == 0 {
        candle_core::bail!("grid_sample_3d: empty input {:?}", input.shape());
    }
    let grid = grid.to_dtype(input.dtype())?;
    let n = o_d * o_h * o_w;
    let g = grid.reshape((b * n, 3))?;

    // Per axis (x -> W, y -> H, z -> D): clamped continuous index, lower corner index
    // (detached, as u32) and the weight of the upper corner.
    struct Axis {
        i0: Tensor,
        i1: Tensor,
        t: Tensor,
    }
    let axis = |col: usize, size: usize| -> Result<Axis> {
        let gc = g.narrow(1, col, 1)?; // [B*N, 1]
        let s = (size - 1) as f64;
        // align_corners=True: -1 -> 0, +1 -> size-1; border padding clamps.
        let pos = gc.affine(0.5 * s, 0.5 * s)?.clamp(0.0, s)?;
        let lo_max = if size >= 2 { (size - 2) as f64 } else { 0.0 };
        let f0 = pos.detach().floor()?.clamp(0.0, lo_max)?;
        let t = (&pos - &f0)?; // in [0, 1]; gradient flows through pos only
        let f1 = (&f0 + 1.0)?.minimum(s)?;
        Ok(Axis {
            i0: f0.to_dtype(DType::U32)?,
            i1: f1.to_dtype(DType::U32)?,
            t,
        })
    };
    let ax = axis(0, w)?;
    let ay = axis(1, h)?;
    let az = axis(2, d)?;

    // Batch offset of each sample in the flattened [B*D*H*W, C] input.
    let vol = d * h * w;
    let boff: Vec<u32> = (0..b * n).map(|i| ((i / n) * vol) as u32).collect();
    let boff = Tensor::from_vec(boff, (b * n, 1), input.device())?;
    let zi = [
        az.i0.affine((h * w) as f64, 0.0)?.add(&boff)?,
        az.i1.affine((h * w) as f64, 0.0)?.add(&boff)?,
    ];
    let yi = [ay.i0.affine(w as f64, 0.0)?, ay.i1.affine(w as f64, 0.0)?];
    let xi = [ax.i0.clone(), ax.i1.clone()];
    let one_minus = |t: &Tensor| t.affine(-1.0, 1.0);
    let zw = [one_minus(&az.t)?, az.t.clone()];
    let yw = [one_minus(&ay.t)?, ay.t.clone()];
    let xw = [one_minus(&ax.t)?, ax.t.clone()];

    // [B*D*H*W, C]
    let flat = input.permute((0, 2, 3, 4, 1))?.reshape((b * vol, c))?;
    let mut acc: Option<Tensor> = None;
    for cz in 0..2 {
        for cy in 0..2 {
            let zy = zi[cz].add(&yi[cy])?;
            let wzy = (&zw[cz] * &yw[cy])?;
            for cx in 0..2 {
                let idx = zy.add(&xi[cx])?.flatten_all()?;
                let wgt = (&wzy * &xw[cx])?; // [B*N, 1]
                let v = flat.index_select(&idx, 0)?.broadcast_mul(&wgt)?; // [B*N, C]
                acc = Some(match acc {
                    None => v,
                    Some(a) => (a + v)?,
                });
            }
        }
    }
    let out = acc.expect("8 corners");
    out.reshape((b, n, c))?
        .transpose(1, 2)?
        .reshape((b, c, o_d, o_h, o_w))
}
