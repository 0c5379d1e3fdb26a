//! The G-HOP networks: the 3D denoising UNet (`glide_model.*`) and the first-stage
//! VQ-VAE (`ae.model.*`), with their configuration and parameter accounting.
//! See `shared/GHOP.md`, section "Networks".

pub mod attention;
pub mod blocks;
pub mod config;
pub mod norm;
pub mod unet;
pub mod vqvae;

pub use config::{GhopConfig, OutActivation, Resample, UNetConfig, VqVaeConfig};
pub use unet::UNet3d;
pub use vqvae::VqVae;

use candle_core::{DType, Device, Result};
use candle_nn::{VarBuilder, VarMap};

/// Checkpoint prefix of the UNet.
pub const UNET_PREFIX: &str = "glide_model";
/// Checkpoint prefix of the VQ-VAE.
pub const VQVAE_PREFIX: &str = "ae.model";

/// Number of elements of every variable in `varmap`, summed per top-level module: the
/// first name component after a known network prefix (`glide_model.input_blocks`,
/// `ae.model.encoder`, ...), else the first component. Sorted by name.
pub fn count_parameters(varmap: &VarMap) -> Vec<(String, usize)> {
    let data = varmap.data().lock().expect("VarMap lock");
    let mut counts = std::collections::BTreeMap::<String, usize>::new();
    for (name, var) in data.iter() {
        *counts.entry(module_of(name)).or_default() += var.elem_count();
    }
    counts.into_iter().collect()
}

/// Total number of elements of all variables in `varmap`.
pub fn total_parameters(varmap: &VarMap) -> usize {
    let data = varmap.data().lock().expect("VarMap lock");
    data.values().map(|v| v.elem_count()).sum()
}

/// Names and shapes of every variable in `varmap`, sorted by name.
pub fn parameter_shapes(varmap: &VarMap) -> Vec<(String, Vec<usize>)> {
    let data = varmap.data().lock().expect("VarMap lock");
    let mut v: Vec<_> = data
        .iter()
        .map(|(k, t)| (k.clone(), t.dims().to_vec()))
        .collect();
    v.sort();
    v
}

fn module_of(name: &str) -> String {
    for p in [UNET_PREFIX, VQVAE_PREFIX] {
        if let Some(rest) = name.strip_prefix(p).and_then(|r| r.strip_prefix('.')) {
            let first = rest.split('.').next().unwrap_or(rest);
            return format!("{p}.{first}");
        }
    }
    name.split('.').next().unwrap_or(name).to_string()
}

/// Build the networks of `cfg` on a fresh VarMap (CPU, f32, random initialisation) under
/// the checkpoint prefixes. Returns the VarMap and the networks.
pub fn build_on_varmap(
    cfg: &GhopConfig,
    device: &Device,
) -> Result<(VarMap, UNet3d, Option<VqVae>)> {
    let varmap = VarMap::new();
    let (unet, vq) = build_on(cfg, VarBuilder::from_varmap(&varmap, DType::F32, device))?;
    Ok((varmap, unet, vq))
}

/// The networks of `cfg` over the parameters `vb` gives (a varmap's, to train; plain
/// tensors, for inference without autograd on the weights).
pub fn build_on(cfg: &GhopConfig, vb: VarBuilder) -> Result<(UNet3d, Option<VqVae>)> {
    let unet = UNet3d::new(&cfg.unet, vb.pp(UNET_PREFIX))?;
    let vq = match &cfg.vqvae {
        Some(v) => Some(VqVae::new(v, vb.pp("ae").pp("model"))?),
        None => None,
    };
    Ok((unet, vq))
}

/// Parameter counts for `graspbench ghop info`: per top-level module of both networks
/// (`glide_model.time_embed`, ..., `ae.model.encoder`, ...), then `glide_model (total)`,
/// `ae.model (total)` (buffers `mean`/`std` included, 2 elements) and `total`. Builds
/// both networks on the CPU in f32 without loading weights (the official configuration
/// takes ~300 MB and a few seconds). Panics if `cfg` is inconsistent; see [`try_info`].
pub fn info(cfg: &GhopConfig) -> Vec<(String, usize)> {
    try_info(cfg).unwrap_or_else(|e| panic!("ghop::nn::info: cannot build the networks: {e}"))
}

/// [`info`] returning the build error of an inconsistent configuration.
pub fn try_info(cfg: &GhopConfig) -> Result<Vec<(String, usize)>> {
    let (varmap, _unet, _vq) = build_on_varmap(cfg, &Device::Cpu)?;
    let per = count_parameters(&varmap);
    let sum_prefix = |p: &str| -> usize {
        per.iter()
            .filter(|(k, _)| k.starts_with(&format!("{p}.")))
            .map(|(_, n)| n)
            .sum()
    };
    let unet_total = sum_prefix(UNET_PREFIX);
    let vq_total = sum_prefix(VQVAE_PREFIX);
    let total = total_parameters(&varmap);
    let mut out = per;
    out.push((format!("{UNET_PREFIX} (total)"), unet_total));
    out.push((format!("{VQVAE_PREFIX} (total)"), vq_total));
    out.push(("total".to_string(), total));
    Ok(out)
}
