//! The interaction grid `x = (object channels, hand channels)` at 16^3 that the UNet
//! denoises, built differentiably from an object (its `u`-frame SDF), an object -> hand
//! transform and a hand articulation, and taken apart again (object SDF, hand pose).

use candle_core::{Result, Tensor};

use crate::fit::{field_of, field_to_pose, frame_centre};
use crate::grid::{n_to_u_from_object_to_hand, sdf_to_n, Normalisation, FIELD_RES, SDF_RES};
use crate::hand::TensorHand;
use crate::nn::{GhopConfig, VqVae};

/// Average pooling by `f` along the three spatial axes of `[B, C, D, D, D]`.
pub fn pool3d(x: &Tensor, f: usize) -> Result<Tensor> {
    if f == 1 {
        return Ok(x.clone());
    }
    let (b, c, d, h, w) = x.dims5()?;
    x.reshape(vec![b * c, d / f, f, h / f, f, w / f, f])?
        .mean(6)?
        .mean(4)?
        .mean(2)?
        .reshape((b, c, d / f, h / f, w / f))
}

/// What turns the 64^3 object SDF into the grid's object channels and back.
pub enum FirstStage<'a> {
    /// The VQ-VAE (official): encode without quantising; decode after quantising.
    Vq(&'a VqVae),
    /// The SDF itself averaged down to 16^3 (the small preset).
    Direct,
}

impl FirstStage<'_> {
    /// `[B, 1, 64^3]` SDF in `[-1, 1]` -> `[B, object channels, 16^3]`.
    pub fn encode(&self, sdf_n: &Tensor) -> Result<Tensor> {
        match self {
            FirstStage::Vq(vq) => vq.encode(&vq.norm(sdf_n)?),
            FirstStage::Direct => pool3d(sdf_n, SDF_RES / FIELD_RES),
        }
    }

    /// Object channels -> an SDF grid in `[-1, 1]` over the `n` box (64^3 from the VQ-VAE,
    /// 16^3 when direct) and its resolution.
    pub fn decode(&self, z: &Tensor) -> Result<Tensor> {
        match self {
            FirstStage::Vq(vq) => vq.unnorm(&vq.quantize_decode(z)?),
            FirstStage::Direct => Ok(z.clone()),
        }
    }
}

/// The hand channels: the skeletal field normalised as `cfg.field_norm` says.
pub fn hand_channels(cfg: &GhopConfig, hand: &TensorHand, articulation: &Tensor) -> Result<Tensor> {
    field_channels(cfg, &field_of(hand, articulation)?)
}

/// A skeletal field `[B, 20, 16^3]` normalised as `cfg.field_norm` says.
fn field_channels(cfg: &GhopConfig, field: &Tensor) -> Result<Tensor> {
    let [m, s] = cfg.field_norm;
    field.affine(1.0 / s, -m / s)
}

/// The grid `[B, C, 16^3]` of an object under object -> hand transforms `[B, 4, 4]`
/// (metres) held by articulations `[B, 45]`. `sdf_u`: the object's `u`-frame SDF
/// `[1 or B, 1, 64^3]` (broadcast over the batch). Differentiable w.r.t. the transform
/// and the articulation.
pub fn build(
    cfg: &GhopConfig,
    first: &FirstStage,
    hand: &TensorHand,
    sdf_u: &Tensor,
    norm: &Normalisation,
    object_to_hand: &Tensor,
    articulation: &Tensor,
) -> Result<Tensor> {
    let field = field_of(hand, articulation)?;
    build_with_field(cfg, first, hand, sdf_u, norm, object_to_hand, &field)
}

/// [`build`] with the hand given as its skeletal field `[B, 20, 16^3]` (e.g. of a mesh
/// hand's keypoints, [`crate::fit::keypoints_field`]) instead of an articulation.
pub fn build_with_field(
    cfg: &GhopConfig,
    first: &FirstStage,
    hand: &TensorHand,
    sdf_u: &Tensor,
    norm: &Normalisation,
    object_to_hand: &Tensor,
    field: &Tensor,
) -> Result<Tensor> {
    let b = object_to_hand.dim(0)?;
    let sdf_u = if sdf_u.dim(0)? == b {
        sdf_u.clone()
    } else {
        sdf_u
            .broadcast_as((b, 1, SDF_RES, SDF_RES, SDF_RES))?
            .contiguous()?
    };
    let n_to_u = n_to_u_from_object_to_hand(object_to_hand, norm, frame_centre(hand))?;
    let obj = first.encode(&sdf_to_n(&sdf_u, &n_to_u)?)?;
    Tensor::cat(&[&obj, &field_channels(cfg, field)?], 1)
}

/// A decoded grid taken apart: the object's SDF in `n` (`[B, 1, R^3]`, `[-1, 1]` as
/// 0.2-clamped n-units / 0.2) and the articulation fitted to the hand channels.
pub struct Decoded {
    pub object_sdf: Tensor,
    pub articulation: Tensor,
}

/// Splits `x` `[B, C, 16^3]` into object and hand channels, decodes the object and fits
/// the hand (field -> pose, [`field_to_pose`]).
pub fn decode(
    cfg: &GhopConfig,
    first: &FirstStage,
    hand: &TensorHand,
    x: &Tensor,
) -> Result<Decoded> {
    let oc = cfg.object_channels();
    let c = x.dim(1)?;
    let [m, s] = cfg.field_norm;
    let field = x.narrow(1, oc, c - oc)?.affine(s, m)?;
    let (articulation, _) = field_to_pose(hand, &field)?;
    Ok(Decoded {
        object_sdf: first.decode(&x.narrow(1, 0, oc)?)?,
        articulation,
    })
}
