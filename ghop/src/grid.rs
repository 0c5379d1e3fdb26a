//! The interaction grid's geometry (`shared/GHOP.md`, "Interaction grid"): the
//! object's SDF in its unit frame `u`, its resampling into the normalised hand frame
//! `n`, and the 20-channel skeletal distance field of the hand.
//!
//! Frames:
//! - `u`: the object mesh centred on its vertex mean and scaled so that its largest
//!   absolute vertex coordinate is 0.9 ([`Normalisation`]); the SDF grid covers
//!   `[-1, 1]^3`.
//! - `h`: the hand frame (metres). The object enters it by a rigid object -> hand
//!   transform `x_h = R x_o + t`.
//! - `n`: `x_n = (x_h - c) / 0.2` with `c = J[5] + (0, -0.08, 0)` ([`hand_frame`]);
//!   the grid is `linspace(-1.5, 1.5, 64)` per axis.
//!
//! Every grid is laid out `[B, C, X, Y, Z]` (x-major): index `(i, j, k)` is the point
//! `(lin[i], lin[j], lin[k])`.

use candle_core::{DType, Device, Result, Tensor, D};
use harness::mesh::{Mesh, Vec3};
use harness::placement::SignedDistance;

use crate::ops::grid_sample_3d;

/// Scale of the normalised hand frame: `x_n = (x_h - c) / N_SCALE`.
pub const N_SCALE: f64 = 0.2;
/// Offset of the hand frame's centre from J[5] (index knuckle), metres.
pub const CENTRE_OFFSET: Vec3 = [0.0, -0.08, 0.0];
/// Half-width of the `n` grid (n-units).
pub const N_HALF: f64 = 1.5;
/// Resolution of the object SDF grid (in `u` and in `n`).
pub const SDF_RES: usize = 64;
/// Resolution of the skeletal distance field.
pub const FIELD_RES: usize = 16;
/// SDF clamp (n-units) before dividing by it.
pub const SDF_CLAMP: f64 = 0.2;
/// Upper clamp of the skeletal field (n-units^2).
pub const FIELD_CLAMP: f64 = 0.12;
/// Largest absolute vertex coordinate in the `u` frame.
pub const U_EXTENT: f64 = 0.9;

/// The object -> `u` map: `x_u = (x_o - centre) * scale`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Normalisation {
    pub centre: Vec3,
    pub scale: f64,
}

impl Normalisation {
    /// Centre on the vertex mean, scale to largest absolute coordinate [`U_EXTENT`].
    pub fn of_mesh(mesh: &Mesh) -> Normalisation {
        let centre = mesh.vertex_mean();
        let m = mesh
            .vertices
            .iter()
            .flat_map(|v| (0..3).map(move |k| (v[k] - centre[k]).abs()))
            .fold(0.0, f64::max);
        Normalisation {
            centre,
            scale: if m > 0.0 { U_EXTENT / m } else { 1.0 },
        }
    }

    pub fn apply(&self, p: &Vec3) -> Vec3 {
        [0, 1, 2].map(|k| (p[k] - self.centre[k]) * self.scale)
    }
}

/// `n` points of `linspace(lo, hi, n)` (the first when `n == 1`).
pub fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![lo];
    }
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect()
}

/// The object's SDF in `u` units (negative inside, by winding number) at
/// `linspace(-1, 1, res)^3`, x-major (`[x][y][z]`, i.e. `[1, X, Y, Z]`), and the
/// object -> `u` normalisation. Computed on all available cores.
pub fn object_sdf_grid(mesh: &Mesh, res: usize) -> harness::Result<(Vec<f32>, Normalisation)> {
    let norm = Normalisation::of_mesh(mesh);
    let mesh_u = mesh.map_vertices(|v| norm.apply(v));
    let sdf = SignedDistance::new(&mesh_u, "object")?.with_sign_grid(&mesh_u, 32);
    let lin = linspace(-1.0, 1.0, res);
    let mut out = vec![0f32; res * res * res];
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .min(res.max(1));
    // Split along x: each slab of `res * res` values is one x index.
    let slab = res * res;
    let per = res.div_ceil(threads.max(1)).max(1);
    std::thread::scope(|s| {
        for (chunk_idx, chunk) in out.chunks_mut((per * slab).max(1)).enumerate() {
            let (sdf, lin) = (&sdf, &lin);
            s.spawn(move || {
                for (local, v) in chunk.iter_mut().enumerate() {
                    let flat = chunk_idx * per * slab + local;
                    let (i, j, k) = (flat / slab, (flat / res) % res, flat % res);
                    *v = sdf.at([lin[i], lin[j], lin[k]]) as f32;
                }
            });
        }
    });
    Ok((out, norm))
}

/// [`object_sdf_grid`] as a `[1, 1, res, res, res]` f32 tensor.
pub fn object_sdf_tensor(
    mesh: &Mesh,
    res: usize,
    device: &Device,
) -> anyhow::Result<(Tensor, Normalisation)> {
    let (v, norm) = object_sdf_grid(mesh, res)?;
    Ok((Tensor::from_vec(v, (1, 1, res, res, res), device)?, norm))
}

/// The hand frame's centre `c = J[5] + (0, -0.08, 0)` (metres) from the 21 keypoints
/// (wrist, thumb1-4, index1-4, middle1-4, ring1-4, pinky1-4).
pub fn hand_frame(keypoints_m: &[[f64; 3]; 21]) -> Vec3 {
    [0, 1, 2].map(|k| keypoints_m[5][k] + CENTRE_OFFSET[k])
}

/// Points from the hand frame `h` (metres) to `n`: `(x - c) / 0.2`, for a tensor
/// `[..., 3]`.
pub fn h_to_n(points_h: &Tensor, c: Vec3) -> Result<Tensor> {
    let c = Tensor::new(&[c[0] as f32, c[1] as f32, c[2] as f32], points_h.device())?
        .to_dtype(points_h.dtype())?;
    points_h.broadcast_sub(&c)? / N_SCALE
}

/// The `n` -> `u` map as `[B, 4, 4]` (homogeneous, acting on column vectors) from the
/// rigid object -> hand transform `object_to_hand` (`[B, 4, 4]`, metres:
/// `x_h = R x_o + t`), the object's normalisation and the hand frame's centre `c`:
/// `x_u = s_u (R^T (0.2 x_n + c - t) - centre)`. Differentiable w.r.t.
/// `object_to_hand` (its rotation block must be orthonormal: the inverse is taken as
/// `[R^T, -R^T t]`).
pub fn n_to_u_from_object_to_hand(
    object_to_hand: &Tensor,
    norm: &Normalisation,
    c: Vec3,
) -> Result<Tensor> {
    let (b, r4, c4) = object_to_hand.dims3()?;
    if r4 != 4 || c4 != 4 {
        candle_core::bail!(
            "object_to_hand must be [B, 4, 4], got {:?}",
            object_to_hand.shape()
        );
    }
    let dev = object_to_hand.device();
    let dt = object_to_hand.dtype();
    let rot = object_to_hand.narrow(1, 0, 3)?.narrow(2, 0, 3)?;
    let trans = object_to_hand.narrow(1, 0, 3)?.narrow(2, 3, 1)?;
    let rt = rot.transpose(1, 2)?.contiguous()?;
    let tt = rt.matmul(&trans.contiguous()?)?.neg()?; // [B, 3, 1]
    let bottom = Tensor::new(&[[0f32, 0.0, 0.0, 1.0]], dev)?
        .to_dtype(dt)?
        .unsqueeze(0)?
        .broadcast_as((b, 1, 4))?
        .contiguous()?;
    let inv = Tensor::cat(&[&Tensor::cat(&[&rt, &tt], 2)?, &bottom], 1)?; // hand -> object
    let s = norm.scale;
    let ce = norm.centre;
    #[rustfmt::skip]
    let u = [
        s, 0.0, 0.0, -s * ce[0],
        0.0, s, 0.0, -s * ce[1],
        0.0, 0.0, s, -s * ce[2],
        0.0, 0.0, 0.0, 1.0,
    ];
    #[rustfmt::skip]
    let n_inv = [
        N_SCALE, 0.0, 0.0, c[0],
        0.0, N_SCALE, 0.0, c[1],
        0.0, 0.0, N_SCALE, c[2],
        0.0, 0.0, 0.0, 1.0,
    ];
    let mat = |m: [f64; 16]| -> Result<Tensor> {
        Tensor::from_vec(m.to_vec(), (1, 4, 4), dev)?
            .to_dtype(dt)?
            .broadcast_as((b, 4, 4))?
            .contiguous()
    };
    mat(u)?.matmul(&inv)?.matmul(&mat(n_inv)?)
}

/// The `n` grid's points `linspace(-1.5, 1.5, res)^3`, x-major, homogeneous, as a
/// `[res^3, 4]` tensor.
fn n_grid_points(res: usize, device: &Device, dtype: DType) -> Result<Tensor> {
    let lin = linspace(-N_HALF, N_HALF, res);
    let mut v = Vec::with_capacity(res * res * res * 4);
    for &x in &lin {
        for &y in &lin {
            for &z in &lin {
                v.extend_from_slice(&[x as f32, y as f32, z as f32, 1.0]);
            }
        }
    }
    Tensor::from_vec(v, (res * res * res, 4), device)?.to_dtype(dtype)
}

/// Resamples the object SDF from `u` (`sdf_u`: `[B, 1, D, D, D]` on `[-1, 1]^3`, u
/// units) into `n`: for each point of `linspace(-1.5, 1.5, 64)^3` (n), its `u` point
/// `n_to_u . x_n` is sampled trilinearly (align_corners, border padding), the
/// distance to the `[-1, 1]^3` box is added where the point is outside it, the sum is
/// converted to n-units (divided by the scale of `n_to_u`'s linear block, the norm of
/// its first column), clamped to +-0.2 and divided by 0.2. `n_to_u`: `[B, 4, 4]`
/// (see [`n_to_u_from_object_to_hand`]). Returns `[B, 1, 64, 64, 64]` in `[-1, 1]`,
/// differentiable w.r.t. `n_to_u` (and `sdf_u`).
pub fn sdf_to_n(sdf_u: &Tensor, n_to_u: &Tensor) -> Result<Tensor> {
    sdf_to_n_res(sdf_u, n_to_u, SDF_RES)
}

/// [`sdf_to_n`] with an output resolution of `res` per axis: one fused kernel on the
/// CPU ([`crate::ops::sdf_resample`]), candle ops elsewhere ([`sdf_to_n_composed`]).
pub fn sdf_to_n_res(sdf_u: &Tensor, n_to_u: &Tensor, res: usize) -> Result<Tensor> {
    if crate::ops::sdf_resample::fused_ok(sdf_u, n_to_u) {
        let op = crate::ops::sdf_resample::SdfToN { res };
        return sdf_u.contiguous()?.apply_op2(&n_to_u.contiguous()?, op);
    }
    sdf_to_n_composed(sdf_u, n_to_u, res)
}

/// [`sdf_to_n_res`] from candle ops (any device; autograd through every step).
pub fn sdf_to_n_composed(sdf_u: &Tensor, n_to_u: &Tensor, res: usize) -> Result<Tensor> {
    let (b, ch, _, _, _) = sdf_u.dims5()?;
    let (mb, _, _) = n_to_u.dims3()?;
    if ch != 1 || mb != b {
        candle_core::bail!(
            "sdf_to_n: sdf {:?} and transform {:?} do not match (want [B,1,D,D,D], [B,4,4])",
            sdf_u.shape(),
            n_to_u.shape()
        );
    }
    let dt = sdf_u.dtype();
    let dev = sdf_u.device();
    let m = n_to_u.to_dtype(dt)?;
    let n = res * res * res;
    let pts = n_grid_points(res, dev, dt)?
        .unsqueeze(0)?
        .broadcast_as((b, n, 4))?
        .contiguous()?;
    let u = pts
        .matmul(&m.transpose(1, 2)?.contiguous()?)?
        .narrow(2, 0, 3)?; // [B, N, 3] (x, y, z) in u
                           // grid_sample's coordinate order is (W, H, D) = (z, y, x) for [X, Y, Z] layout.
    let grid = Tensor::cat(
        &[u.narrow(2, 2, 1)?, u.narrow(2, 1, 1)?, u.narrow(2, 0, 1)?],
        2,
    )?
    .reshape((b, res, res, res, 3))?;
    let sampled = grid_sample_3d(sdf_u, &grid)?; // [B, 1, res, res, res]
                                                 // Distance from the u point to the box [-1, 1]^3 (0 inside); the epsilon keeps
                                                 // sqrt's gradient finite at 0.
    let eps = 1e-12;
    let box_d = ((u.abs()? - 1.0)?.relu()?.sqr()?.sum_keepdim(D::Minus1)? + eps)?
        .sqrt()?
        .affine(1.0, -eps.sqrt())?
        .reshape((b, 1, res, res, res))?;
    // u units -> n units: 1 / |first column of the linear block|.
    let scale = m
        .narrow(1, 0, 3)?
        .narrow(2, 0, 1)?
        .sqr()?
        .sum_keepdim(1)?
        .sqrt()?
        .recip()?
        .reshape((b, 1, 1, 1, 1))?;
    let d_n = (sampled + box_d)?.broadcast_mul(&scale)?;
    d_n.clamp(-SDF_CLAMP, SDF_CLAMP)? / SDF_CLAMP
}

/// The skeletal field's query points per axis: the 64-point `linspace(-1.5, 1.5, 64)`
/// averaged in blocks of 4 (trilinear x4 downsampling), i.e.
/// `linspace(-1.5 + 1.5/21, 1.5 - 1.5/21, 16)` = `linspace(-1.4286, 1.4286, 16)`.
pub fn field_query_axis() -> Vec<f64> {
    let lin = linspace(-N_HALF, N_HALF, SDF_RES);
    let f = SDF_RES / FIELD_RES;
    (0..FIELD_RES)
        .map(|i| lin[i * f..(i + 1) * f].iter().sum::<f64>() / f as f64)
        .collect()
}

/// The 20-channel skeletal distance field: for each joint but the wrist (keypoints
/// 1..21 of `keypoints_n`, `[B, 21, 3]` in n-units) and each query point of
/// [`field_query_axis`]^3 (x-major), the squared distance in n-units^2, clamped to
/// `[0, 0.12]`. Returns `[B, 20, 16, 16, 16]`, differentiable w.r.t. the keypoints.
pub fn skeletal_field(keypoints_n: &Tensor) -> Result<Tensor> {
    let (b, nk, three) = keypoints_n.dims3()?;
    if nk != 21 || three != 3 {
        candle_core::bail!(
            "skeletal_field: keypoints must be [B, 21, 3], got {:?}",
            keypoints_n.shape()
        );
    }
    let dev = keypoints_n.device();
    let dt = keypoints_n.dtype();
    let axis = field_query_axis();
    let r = FIELD_RES;
    let mut q = Vec::with_capacity(r * r * r * 3);
    for &x in &axis {
        for &y in &axis {
            for &z in &axis {
                q.extend_from_slice(&[x as f32, y as f32, z as f32]);
            }
        }
    }
    let q = Tensor::from_vec(q, (1, 1, r * r * r, 3), dev)?.to_dtype(dt)?;
    let joints = keypoints_n.narrow(1, 1, 20)?.unsqueeze(2)?; // [B, 20, 1, 3]
    let d2 = q.broadcast_sub(&joints)?.sqr()?.sum(D::Minus1)?; // [B, 20, N]
    d2.clamp(0.0, FIELD_CLAMP)?.reshape((b, 20, r, r, r))
}
