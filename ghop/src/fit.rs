//! Field -> pose: the articulation whose skeletal distance field matches a decoded one,
//! as G-HOP fits it (`shared/GHOP.md`): L-BFGS lr 0.1, 20 iterations, loss
//! `1e4 MSE(field(theta), target) + 0.1 MSE(theta, mean pose)`, from the mean pose.

use candle_core::{Result, Tensor, Var};

use crate::grid::{h_to_n, skeletal_field, CENTRE_OFFSET};
use crate::hand::TensorHand;
use crate::lbfgs::{Lbfgs, LbfgsReport};

/// Weight of the field term.
pub const FIELD_WEIGHT: f64 = 1e4;
/// Weight of the pose prior.
pub const PRIOR_WEIGHT: f64 = 0.1;

/// The hand frame's centre `c = J[5] + (0, -0.08, 0)` of `hand` in its template frame.
/// J[5] (index knuckle) sits below the root of the index chain, so it does not move
/// with the articulation: `c` is a constant of the hand.
pub fn frame_centre(hand: &TensorHand) -> [f64; 3] {
    // Keypoint 5 (index1) is MANO joint 1.
    let j = hand.rest_joint(1);
    [0, 1, 2].map(|k| j[k] + CENTRE_OFFSET[k])
}

/// The 20-channel skeletal field `[B, 20, 16, 16, 16]` of articulations `[B, 45]`.
pub fn field_of(hand: &TensorHand, articulation: &Tensor) -> Result<Tensor> {
    keypoints_field(hand, &hand.forward(articulation)?.keypoints)
}

/// The skeletal field of 21 keypoints `[B, 21, 3]` in `hand`'s template frame (m).
pub fn keypoints_field(hand: &TensorHand, keypoints_h: &Tensor) -> Result<Tensor> {
    skeletal_field(&h_to_n(keypoints_h, frame_centre(hand))?)
}

/// G-HOP's fit loss of articulations `[B, 45]` to target fields `[B, 20, 16, 16, 16]`.
pub fn fit_loss(hand: &TensorHand, articulation: &Tensor, target: &Tensor) -> Result<Tensor> {
    let field = field_of(hand, articulation)?;
    let data = (field - target)?.sqr()?.mean_all()?;
    let prior = articulation
        .broadcast_sub(hand.mean_pose())?
        .sqr()?
        .mean_all()?;
    (data * FIELD_WEIGHT)? + (prior * PRIOR_WEIGHT)?
}

/// Fits articulations `[B, 45]` to `target` (`[B, 20, 16, 16, 16]`, n-units^2 as
/// [`skeletal_field`] makes them) from the mean pose; one L-BFGS run over the batch as
/// the official code does. Returns the articulations and what L-BFGS did.
pub fn field_to_pose(hand: &TensorHand, target: &Tensor) -> Result<(Tensor, LbfgsReport)> {
    let b = target.dim(0)?;
    let dev = target.device();
    let mean: Vec<f64> = hand
        .mean_pose()
        .to_vec1::<f32>()?
        .into_iter()
        .map(f64::from)
        .collect();
    let mut x: Vec<f64> = (0..b).flat_map(|_| mean.iter().copied()).collect();
    let target = target.to_dtype(candle_core::DType::F32)?.detach();
    let opt = Lbfgs {
        lr: 0.1,
        max_iter: 20,
        ..Default::default()
    };
    let report = opt.minimise(&mut x, |x| -> Result<(f64, Vec<f64>)> {
        let v = Var::from_tensor(&Tensor::from_vec(
            x.iter().map(|&a| a as f32).collect::<Vec<_>>(),
            (b, 45),
            dev,
        )?)?;
        let loss = fit_loss(hand, v.as_tensor(), &target)?;
        let grads = loss.backward()?;
        let g = grads
            .get(v.as_tensor())
            .map(|g| g.flatten_all()?.to_vec1::<f32>())
            .transpose()?
            .unwrap_or_else(|| vec![0.0; b * 45]);
        Ok((
            f64::from(loss.to_scalar::<f32>()?),
            g.into_iter().map(f64::from).collect(),
        ))
    })?;
    let theta = Tensor::from_vec(
        x.iter().map(|&a| a as f32).collect::<Vec<_>>(),
        (b, 45),
        dev,
    )?;
    Ok((theta, report))
}
