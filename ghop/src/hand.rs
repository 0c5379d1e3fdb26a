//! The hand in tensors: MANO-layout forward kinematics and linear blend skinning in
//! candle, so that losses on the hand's keypoints and vertices differentiate back to
//! its articulation (field -> pose, score distillation, refinement). The same
//! computation as `harness::hand::kinematics` (which is plain f64 and gradient-free),
//! for one shape (G-HOP's template frame `h`: betas 0, no global rotation or
//! translation; rigid motion is applied by the caller).

use candle_core::{DType, Device, Result, Tensor, D};
use harness::hand::kinematics::{RestJoints, N_JOINTS};
use harness::hand::skinned::{SkinnedHand, KEYPOINTS_21};

/// A skinned hand's arrays as tensors (f32).
pub struct TensorHand {
    /// Rest vertices `[V, 4]`, homogeneous.
    rest: Tensor,
    /// Pose correctives `[135, V * 3]` (MANO), or none (the open hand).
    posedirs: Option<Tensor>,
    /// Skinning weights `[V, 16]`.
    weights: Tensor,
    /// Rest joints (metres).
    joints: [[f64; 3]; N_JOINTS],
    parents: [Option<usize>; N_JOINTS],
    /// Tip vertices, thumb to pinky.
    tips: Tensor,
    /// The model's mean articulation `[45]` (MANO's `hands_mean`, the open hand's
    /// relaxed pose): G-HOP's initial pose and its pose prior's centre.
    mean_pose: Tensor,
    n_vertices: usize,
    device: Device,
}

/// A posed batch: vertices `[B, V, 3]` and the 21 keypoints `[B, 21, 3]` (wrist,
/// thumb1-4, index1-4, ..., pinky1-4), metres, in the template frame.
pub struct PosedBatch {
    pub vertices: Tensor,
    pub keypoints: Tensor,
}

impl TensorHand {
    /// The arrays of `hand` at betas 0 (MANO's joints regressed from its template).
    pub fn new(hand: &SkinnedHand, device: &Device) -> Result<TensorHand> {
        let rig = &hand.rig;
        let v = rig.v_template.len();
        let joints: [[f64; 3]; N_JOINTS] = match &rig.joints {
            RestJoints::Fixed(j) => **j,
            RestJoints::Regressed(r) => {
                let js = harness::hand::kinematics::regress_joints(r, &rig.v_template);
                std::array::from_fn(|j| js[j])
            }
        };
        let rest: Vec<f32> = rig
            .v_template
            .iter()
            .flat_map(|p| [p[0] as f32, p[1] as f32, p[2] as f32, 1.0])
            .collect();
        let posedirs = if rig.posedirs.is_empty() {
            None
        } else {
            // (V, 3, 135) row-major -> [135, V * 3].
            let pd = Tensor::from_vec(
                rig.posedirs.iter().map(|&x| x as f32).collect::<Vec<_>>(),
                (v * 3, 135),
                device,
            )?;
            Some(pd.t()?.contiguous()?)
        };
        let f32s = |x: &[f64]| x.iter().map(|&a| a as f32).collect::<Vec<_>>();
        Ok(TensorHand {
            rest: Tensor::from_vec(rest, (v, 4), device)?,
            posedirs,
            weights: Tensor::from_vec(f32s(&rig.weights), (v, N_JOINTS), device)?,
            joints,
            parents: rig.parents,
            tips: Tensor::from_vec(
                hand.fingertips
                    .iter()
                    .map(|&i| i as u32)
                    .collect::<Vec<_>>(),
                5,
                device,
            )?,
            mean_pose: Tensor::from_vec(f32s(&hand.mean_pose), 45, device)?,
            n_vertices: v,
            device: device.clone(),
        })
    }

    pub fn n_vertices(&self) -> usize {
        self.n_vertices
    }

    /// The mean articulation `[45]` (absolute axis-angle, flat-hand-mean convention).
    pub fn mean_pose(&self) -> &Tensor {
        &self.mean_pose
    }

    /// Rest position of joint `j` (metres).
    pub fn rest_joint(&self, j: usize) -> [f64; 3] {
        self.joints[j]
    }

    /// Poses the hand: `articulation` `[B, 45]`, absolute axis-angle of the 15 finger
    /// joints (MANO order; the mean is *not* added), no global rotation.
    pub fn forward(&self, articulation: &Tensor) -> Result<PosedBatch> {
        let b = articulation.dim(0)?;
        let dt = DType::F32;
        let art = articulation.to_dtype(dt)?;
        let zeros = Tensor::zeros((b, 3), dt, &self.device)?;
        let pose = Tensor::cat(&[&zeros, &art], 1)?.reshape((b, N_JOINTS, 3))?;
        let rot = rodrigues(&pose)?; // [B, 16, 3, 3]

        // Chain along the tree: G_j = G_parent [R_j | J_j - J_parent].
        let mut g_rot: Vec<Tensor> = Vec::with_capacity(N_JOINTS);
        let mut g_t: Vec<Tensor> = Vec::with_capacity(N_JOINTS);
        for j in 0..N_JOINTS {
            let r = rot.narrow(1, j, 1)?.squeeze(1)?; // [B, 3, 3]
            let p = self.joints[j];
            match self.parents[j] {
                None => {
                    g_rot.push(r);
                    g_t.push(self.vec3(p, b)?);
                }
                Some(q) => {
                    let pq = self.joints[q];
                    let off = self.vec3([p[0] - pq[0], p[1] - pq[1], p[2] - pq[2]], b)?;
                    let t = (g_rot[q].matmul(&off)? + &g_t[q])?;
                    let r = g_rot[q].matmul(&r)?;
                    g_rot.push(r);
                    g_t.push(t);
                }
            }
        }
        // Rest-removed transforms A_j = [G_r, G_t - G_r J_j], [B, 16, 3, 4].
        let mut rel = Vec::with_capacity(N_JOINTS);
        for j in 0..N_JOINTS {
            let t = (&g_t[j] - g_rot[j].matmul(&self.vec3(self.joints[j], b)?)?)?;
            rel.push(Tensor::cat(&[&g_rot[j], &t], 2)?);
        }
        let rel = Tensor::stack(&rel, 1)?.reshape((b, N_JOINTS, 12))?;
        // Per-vertex blended transform [B, V, 3, 4].
        let w = self
            .weights
            .unsqueeze(0)?
            .broadcast_as((b, self.n_vertices, N_JOINTS))?;
        let t_v = w
            .contiguous()?
            .matmul(&rel)?
            .reshape((b, self.n_vertices, 3, 4))?;
        let rest = match &self.posedirs {
            None => self
                .rest
                .unsqueeze(0)?
                .broadcast_as((b, self.n_vertices, 4))?,
            Some(pd) => {
                let eye = Tensor::eye(3, dt, &self.device)?;
                let feat = rot
                    .narrow(1, 1, N_JOINTS - 1)?
                    .broadcast_sub(&eye)?
                    .reshape((b, 135))?;
                let offs = feat.matmul(pd)?.reshape((b, self.n_vertices, 3))?;
                let ones = Tensor::ones((b, self.n_vertices, 1), dt, &self.device)?;
                let base = self
                    .rest
                    .narrow(1, 0, 3)?
                    .unsqueeze(0)?
                    .broadcast_add(&offs)?;
                Tensor::cat(&[&base, &ones], 2)?
            }
        };
        let vertices = t_v.broadcast_mul(&rest.unsqueeze(2)?)?.sum(D::Minus1)?; // [B, V, 3]
        let joints = Tensor::stack(&g_t, 1)?.squeeze(3)?; // [B, 16, 3]
        let tips = vertices.index_select(&self.tips, 1)?;
        let points = Tensor::cat(&[&joints, &tips], 1)?;
        let order = Tensor::from_vec(
            KEYPOINTS_21.iter().map(|&i| i as u32).collect::<Vec<_>>(),
            21,
            &self.device,
        )?;
        Ok(PosedBatch {
            vertices,
            keypoints: points.index_select(&order, 1)?,
        })
    }

    fn vec3(&self, p: [f64; 3], b: usize) -> Result<Tensor> {
        Tensor::new(&[[p[0] as f32], [p[1] as f32], [p[2] as f32]], &self.device)?
            .unsqueeze(0)?
            .broadcast_as((b, 3, 1))?
            .contiguous()
    }
}

/// Rotation matrices `[..., 3, 3]` from axis-angle vectors `[..., 3]` (Rodrigues), with
/// the angle smoothed at 0 (`sqrt(|a|^2 + 1e-12)`) so that the gradient stays finite.
pub fn rodrigues(aa: &Tensor) -> Result<Tensor> {
    let dims = aa.dims().to_vec();
    let lead = &dims[..dims.len() - 1];
    let n: usize = lead.iter().product();
    let a = aa.reshape((n, 3))?;
    let theta = (a.sqr()?.sum_keepdim(1)? + 1e-12)?.sqrt()?; // [N, 1]
    let k = a.broadcast_div(&theta)?;
    let (kx, ky, kz) = (k.narrow(1, 0, 1)?, k.narrow(1, 1, 1)?, k.narrow(1, 2, 1)?);
    let zero = kx.zeros_like()?;
    let skew = Tensor::cat(
        &[
            &zero,
            &kz.neg()?,
            &ky,
            &kz,
            &zero,
            &kx.neg()?,
            &ky.neg()?,
            &kx,
            &zero,
        ],
        1,
    )?
    .reshape((n, 3, 3))?;
    let eye = Tensor::eye(3, aa.dtype(), aa.device())?.unsqueeze(0)?;
    let s = theta.sin()?.reshape((n, 1, 1))?;
    let c = (1.0 - theta.cos()?)?.reshape((n, 1, 1))?;
    let k2 = skew.matmul(&skew)?;
    let r = eye
        .broadcast_add(&skew.broadcast_mul(&s)?)?
        .add(&k2.broadcast_mul(&c)?)?;
    let mut out = lead.to_vec();
    out.extend([3, 3]);
    r.reshape(out)
}

/// Rotation matrices `[B, 3, 3]` from the 6D representation `[B, 6]` (Zhou et al.: the
/// first two columns, Gram-Schmidt), as pytorch3d's `rotation_6d_to_matrix` (rows).
pub fn rotation_6d(r6: &Tensor) -> Result<Tensor> {
    let a1 = r6.narrow(1, 0, 3)?;
    let a2 = r6.narrow(1, 3, 3)?;
    let unit = |v: &Tensor| -> Result<Tensor> {
        v.broadcast_div(&(v.sqr()?.sum_keepdim(1)? + 1e-12)?.sqrt()?)
    };
    let b1 = unit(&a1)?;
    let b2 = unit(&(&a2 - b1.broadcast_mul(&(&b1 * &a2)?.sum_keepdim(1)?)?)?)?;
    let b3 = cross(&b1, &b2)?;
    Tensor::stack(&[b1, b2, b3], 1) // rows, as pytorch3d
}

/// Row-wise cross product of `[B, 3]` tensors.
pub fn cross(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    let c = |t: &Tensor, i| t.narrow(1, i, 1);
    let x = (c(a, 1)?.mul(&c(b, 2)?)? - c(a, 2)?.mul(&c(b, 1)?)?)?;
    let y = (c(a, 2)?.mul(&c(b, 0)?)? - c(a, 0)?.mul(&c(b, 2)?)?)?;
    let z = (c(a, 0)?.mul(&c(b, 1)?)? - c(a, 1)?.mul(&c(b, 0)?)?)?;
    Tensor::cat(&[x, y, z], 1)
}

/// The 6D representation `[6]` of a rotation matrix (its first two rows, as
/// pytorch3d's `matrix_to_rotation_6d`).
pub fn matrix_to_6d(r: &[[f64; 3]; 3]) -> [f64; 6] {
    [r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2]]
}
