//! [`crate::grid::sdf_to_n`] fused into one CPU kernel with a hand-written backward.
//!
//! The composed version (grid points -> matmul -> `grid_sample_3d` -> box distance ->
//! scale -> clamp) runs a dozen candle ops over 64^3 points and, in backward, as many
//! again plus the corner scatters; SDS runs it every iteration. Here one loop per
//! point does the forward, and the backward reduces straight to the 12 numbers of the
//! affine map (and, only when it is tracked, scatters into the volume). Same maths as
//! the composed version, which stays the reference and the path for other devices.

use candle_core::{CpuStorage, CustomOp2, DType, Layout, Result, Shape, Tensor};

use crate::grid::{linspace, N_HALF, SDF_CLAMP};

/// `sdf_to_n` at `res` points per axis: `apply_op2(sdf_u [B,1,D,D,D], n_to_u [B,4,4])`.
pub struct SdfToN {
    pub res: usize,
}

/// One output point's forward values, kept for the backward.
struct Point {
    /// Sampled SDF plus box distance (u units).
    d: f64,
    /// d(d)/du (zero on clamped sampling axes).
    grad_u: [f64; 3],
    /// The 8 trilinear corners: index into the volume and weight.
    corners: [(usize, f64); 8],
}

/// One sampling position's cell: per axis the lower and upper corner index, the
/// fraction between them, and d(position)/du (zero where border padding clamps it).
struct Cell {
    i0: [usize; 3],
    i1: [usize; 3],
    t: [f64; 3],
    dpos: [f64; 3],
}

impl Cell {
    /// The cell of `u` in `[-1, 1]^3` (align_corners) in an `n`^3 volume.
    fn of(n: usize, u: [f64; 3]) -> Cell {
        let s = (n - 1) as f64;
        let lo_max = n.saturating_sub(2) as f64;
        let mut i0 = [0usize; 3];
        let mut t = [0f64; 3];
        let mut dpos = [0f64; 3];
        for a in 0..3 {
            let raw = 0.5 * s * (u[a] + 1.0);
            let pos = raw.clamp(0.0, s);
            // PyTorch's border padding: no gradient where the coordinate is clamped.
            dpos[a] = if (0.0..=s).contains(&raw) {
                0.5 * s
            } else {
                0.0
            };
            let f0 = pos.floor().clamp(0.0, lo_max);
            i0[a] = f0 as usize;
            t[a] = pos - f0;
        }
        Cell {
            i0,
            i1: i0.map(|i| (i + 1).min(n - 1)),
            t,
            dpos,
        }
    }

    /// Weight of corner side `k` (0: lower, 1: upper) along axis `a`.
    fn w(&self, a: usize, k: usize) -> f64 {
        if k == 0 {
            1.0 - self.t[a]
        } else {
            self.t[a]
        }
    }

    /// Corner `j` (bits: x, y, z sides): its sides, flat index and trilinear weight.
    fn corner(&self, n: usize, j: usize) -> ([usize; 3], usize, f64) {
        let k = [j >> 2, (j >> 1) & 1, j & 1];
        let idx = [0, 1, 2].map(|a| if k[a] == 0 { self.i0[a] } else { self.i1[a] });
        let flat = (idx[0] * n + idx[1]) * n + idx[2];
        (k, flat, self.w(0, k[0]) * self.w(1, k[1]) * self.w(2, k[2]))
    }
}

/// Box distance with the composed version's epsilon (keeps sqrt's gradient finite):
/// the offsets outside `[-1, 1]` per axis and `sqrt(|out|^2 + eps)`.
const BOX_EPS: f64 = 1e-12;

fn box_distance(u: [f64; 3]) -> ([f64; 3], f64) {
    let out = u.map(|x| (x.abs() - 1.0).max(0.0));
    (
        out,
        (out.iter().map(|o| o * o).sum::<f64>() + BOX_EPS).sqrt(),
    )
}

/// The forward value alone of [`point`] (the same operations in the same order, so the
/// same bits): the trilinear sample plus the box distance.
fn value(vol: &[f32], n: usize, u: [f64; 3]) -> f64 {
    let cell = Cell::of(n, u);
    let mut v = 0.0;
    for j in 0..8 {
        let (_, flat, weight) = cell.corner(n, j);
        v += weight * f64::from(vol[flat]);
    }
    v + box_distance(u).1 - BOX_EPS.sqrt()
}

/// Trilinear sample (align_corners, border padding) of `vol` (`n`^3, x-major) at `u`
/// in `[-1, 1]^3`, plus the distance to that box where `u` lies outside it, with its
/// gradient and corners.
fn point(vol: &[f32], n: usize, u: [f64; 3]) -> Point {
    let cell = Cell::of(n, u);
    let mut corners = [(0usize, 0f64); 8];
    let mut value = 0.0;
    let mut dt = [0f64; 3];
    for (j, corner) in corners.iter_mut().enumerate() {
        let (k, flat, weight) = cell.corner(n, j);
        let v = f64::from(vol[flat]);
        *corner = (flat, weight);
        value += weight * v;
        for a in 0..3 {
            let sign = if k[a] == 0 { -1.0 } else { 1.0 };
            let others: f64 = (0..3)
                .filter(|&b| b != a)
                .map(|b| cell.w(b, k[b]))
                .product();
            dt[a] += sign * others * v;
        }
    }
    let (out, r) = box_distance(u);
    let grad_u = std::array::from_fn(|a| dt[a] * cell.dpos[a] + out[a] * u[a].signum() / r);
    Point {
        d: value + r - BOX_EPS.sqrt(),
        grad_u,
        corners,
    }
}

fn f32_slice<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> Result<&'a [f32]> {
    let CpuStorage::F32(v) = s else {
        candle_core::bail!("sdf_to_n: {what} must be f32");
    };
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&v[a..b]),
        None => candle_core::bail!("sdf_to_n: {what} must be contiguous"),
    }
}

/// The rows `[3][4]` of each batch element's `[4, 4]` map.
fn maps(m: &[f32], b: usize) -> Vec<[[f64; 4]; 3]> {
    (0..b)
        .map(|i| std::array::from_fn(|r| std::array::from_fn(|c| f64::from(m[i * 16 + r * 4 + c]))))
        .collect()
}

/// `1 / |first column of the linear block|`: u units -> n units.
fn unit_scale(m: &[[f64; 4]; 3]) -> f64 {
    1.0 / (0..3).map(|r| m[r][0] * m[r][0]).sum::<f64>().sqrt()
}

impl SdfToN {
    /// Visits every output point of batch element `m` in output order with its `n`
    /// coordinates and its `u` image.
    fn for_points(&self, m: &[[f64; 4]; 3], mut f: impl FnMut(usize, [f64; 3], [f64; 3])) {
        let lin = linspace(-N_HALF, N_HALF, self.res);
        let mut k = 0;
        for &x in &lin {
            for &y in &lin {
                for &z in &lin {
                    let p = [x, y, z];
                    let u =
                        std::array::from_fn(|r| m[r][0] * x + m[r][1] * y + m[r][2] * z + m[r][3]);
                    f(k, p, u);
                    k += 1;
                }
            }
        }
    }
}

fn dims(l1: &Layout, l2: &Layout) -> Result<(usize, usize)> {
    let (b, c, d, h, w) = l1.shape().dims5()?;
    let (mb, r, k) = l2.shape().dims3()?;
    if c != 1 || d != h || h != w || mb != b || r != 4 || k != 4 || d < 1 {
        candle_core::bail!(
            "sdf_to_n: sdf {:?} and transform {:?} do not match (want [B,1,D,D,D], [B,4,4])",
            l1.shape(),
            l2.shape()
        );
    }
    Ok((b, d))
}

impl CustomOp2 for SdfToN {
    fn name(&self) -> &'static str {
        "sdf-to-n"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (b, n) = dims(l1, l2)?;
        let sdf = f32_slice(s1, l1, "the SDF")?;
        let ms = maps(f32_slice(s2, l2, "the transform")?, b);
        let r3 = self.res.pow(3);
        let mut out = Vec::with_capacity(b * r3);
        for (bi, m) in ms.iter().enumerate() {
            let vol = &sdf[bi * n * n * n..(bi + 1) * n * n * n];
            let sc = unit_scale(m);
            self.for_points(m, |_, _, u| {
                let v = value(vol, n, u) * sc;
                out.push((v.clamp(-SDF_CLAMP, SDF_CLAMP) / SDF_CLAMP) as f32);
            });
        }
        let r = self.res;
        Ok((CpuStorage::F32(out), Shape::from((b, 1, r, r, r))))
    }

    fn bwd(
        &self,
        sdf_u: &Tensor,
        n_to_u: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let (b, _, n, _, _) = sdf_u.dims5()?;
        let sdf = sdf_u.flatten_all()?.to_vec1::<f32>()?;
        let g = grad.flatten_all()?.to_vec1::<f32>()?;
        let ms = maps(&n_to_u.flatten_all()?.to_vec1::<f32>()?, b);
        let want_sdf = sdf_u.track_op();
        let mut g_sdf = if want_sdf {
            vec![0f64; sdf.len()]
        } else {
            Vec::new()
        };
        let mut g_m = vec![0f32; b * 16];
        let r3 = self.res.pow(3);
        let n3 = n * n * n;
        for (bi, m) in ms.iter().enumerate() {
            let vol = &sdf[bi * n3..(bi + 1) * n3];
            let sc = unit_scale(m);
            let mut gm = [[0f64; 4]; 3];
            let mut g_sc = 0.0;
            self.for_points(m, |k, p, u| {
                // Most points lie beyond the clamp: their value alone says so.
                if (value(vol, n, u) * sc).abs() >= SDF_CLAMP {
                    return; // clamped: no gradient
                }
                let pt = point(vol, n, u);
                let gv = f64::from(g[bi * r3 + k]) / SDF_CLAMP;
                g_sc += gv * pt.d;
                for (row, gu) in gm.iter_mut().zip(pt.grad_u) {
                    let gu = gv * sc * gu;
                    for (c, &pc) in row.iter_mut().zip(&p) {
                        *c += gu * pc;
                    }
                    row[3] += gu;
                }
                if want_sdf {
                    for (flat, w) in pt.corners {
                        g_sdf[bi * n3 + flat] += gv * sc * w;
                    }
                }
            });
            // sc = 1 / |column 0|: d sc / d m[r][0] = -m[r][0] sc^3.
            for (r, row) in gm.iter_mut().enumerate() {
                row[0] -= g_sc * m[r][0] * sc * sc * sc;
            }
            for (dst, v) in g_m[bi * 16..].iter_mut().zip(gm.iter().flatten()) {
                *dst = *v as f32;
            }
        }
        let dev = sdf_u.device();
        let g_m = Tensor::from_vec(g_m, (b, 4, 4), dev)?.to_dtype(n_to_u.dtype())?;
        let g_sdf = if want_sdf {
            let v: Vec<f32> = g_sdf.into_iter().map(|x| x as f32).collect();
            Some(Tensor::from_vec(v, sdf_u.shape(), dev)?.to_dtype(sdf_u.dtype())?)
        } else {
            None
        };
        Ok((g_sdf, Some(g_m)))
    }
}

/// The fused kernel applies: f32 on the CPU.
pub fn fused_ok(sdf_u: &Tensor, n_to_u: &Tensor) -> bool {
    sdf_u.device().is_cpu() && sdf_u.dtype() == DType::F32 && n_to_u.dtype() == DType::F32
}
