//! graspbench's own G-HOP weights: every parameter in one safetensors file under the
//! official checkpoint's names (`glide_model.*`, `ae.model.*`), and the configuration
//! that sizes them beside it (`NAME.config.json`), so a file never loads into networks
//! of another shape.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use candle_core::Device;
use candle_nn::VarMap;

use crate::nn::config::GhopConfig;
use crate::nn::{build_on_varmap, unet::UNet3d, vqvae::VqVae};

/// The configuration file that goes with a weights file.
pub fn config_path(weights: &Path) -> PathBuf {
    weights.with_extension("config.json")
}

/// Writes the parameters and the configuration.
pub fn save(varmap: &VarMap, cfg: &GhopConfig, path: &Path) -> Result<()> {
    varmap
        .save(path)
        .with_context(|| format!("{}: cannot write the weights", path.display()))?;
    let c = config_path(path);
    std::fs::write(&c, cfg.to_json()?).with_context(|| format!("{}: cannot write", c.display()))
}

/// Networks built from the configuration beside `path`, with its parameters; every
/// parameter must be in the file with its shape.
pub fn load(path: &Path, device: &Device) -> Result<(GhopConfig, VarMap, UNet3d, Option<VqVae>)> {
    let c = config_path(path);
    let text = std::fs::read_to_string(&c).with_context(|| {
        format!(
            "{}: cannot read the configuration of {} (graspbench writes NAME.config.json beside NAME.safetensors)",
            c.display(),
            path.display()
        )
    })?;
    let cfg = GhopConfig::from_json(&text)
        .with_context(|| format!("{}: not a G-HOP configuration", c.display()))?;
    let (mut varmap, unet, vq) = build_on_varmap(&cfg, device)?;
    if !path.exists() {
        bail!("{}: no such weights file", path.display());
    }
    varmap.load(path).with_context(|| {
        format!(
            "{}: does not hold the parameters of its configuration {} (missing name or wrong shape)",
            path.display(),
            c.display()
        )
    })?;
    Ok((cfg, varmap, unet, vq))
}

/// What [`load_ckpt`] read.
#[derive(Debug, Default)]
pub struct CkptReport {
    /// Parameters set from the checkpoint.
    pub loaded: usize,
    /// The text tower's tensors (`glide_model.text_cond_model.*`, CLIP), by their
    /// checkpoint names, for `ghop::clip::ClipText::from_tensors`.
    pub text_tower: std::collections::HashMap<String, candle_core::Tensor>,
    /// Checkpoint tensors nothing has a place for (buffers of the diffusion wrapper).
    pub ignored: Vec<String>,
}

/// Where the official checkpoint keeps its text encoder.
pub const TEXT_TOWER_PREFIX: &str = "glide_model.text_cond_model.";

/// The `config.yaml` of an official checkpoint: where `load_from_checkpoint` looks
/// (`.../checkpoints/last.ckpt` -> `.../config.yaml`), else beside the file.
pub fn official_config_path(ckpt: &Path) -> Option<PathBuf> {
    let above = ckpt
        .ancestors()
        .find(|a| a.file_name().is_some_and(|n| n == "checkpoints"))
        .and_then(Path::parent)
        .map(|d| d.join("config.yaml"));
    let beside = ckpt.with_file_name("config.yaml");
    above.into_iter().chain([beside]).find(|p| p.is_file())
}

/// Networks of `cfg` with the parameters of an official PyTorch Lightning checkpoint
/// (`.ckpt`: a torch zip pickle whose `state_dict` holds `glide_model.*` and
/// `ae.model.*`, the names our networks use). Every parameter must be there with its
/// shape; the text tower's entries are handed back, others reported as ignored.
pub fn load_ckpt(
    path: &Path,
    cfg: &GhopConfig,
    device: &Device,
) -> Result<(VarMap, UNet3d, Option<VqVae>, CkptReport)> {
    let tensors =
        candle_core::pickle::read_all_with_key(path, Some("state_dict")).with_context(|| {
            format!(
                "{}: not a readable PyTorch checkpoint with a state_dict",
                path.display()
            )
        })?;
    let (varmap, unet, vq) = build_on_varmap(cfg, device)?;
    let mut by_name: std::collections::HashMap<String, candle_core::Tensor> =
        tensors.into_iter().collect();
    let mut report = CkptReport::default();
    let mut missing = Vec::new();
    {
        let data = varmap.data().lock().expect("varmap lock");
        for (name, var) in data.iter() {
            match by_name.remove(name) {
                Some(t) if t.dims() == var.dims() => {
                    var.set(&t.to_dtype(var.dtype())?.to_device(device)?)?;
                    report.loaded += 1;
                }
                Some(t) => bail!(
                    "{}: `{name}` has shape {:?}, the configuration wants {:?}",
                    path.display(),
                    t.dims(),
                    var.dims()
                ),
                None => missing.push(name.clone()),
            }
        }
    }
    if !missing.is_empty() {
        missing.sort();
        bail!(
            "{}: {} parameters of the configuration are not in the checkpoint, e.g. {}",
            path.display(),
            missing.len(),
            missing
                .iter()
                .take(5)
                .cloned()
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let (text, rest): (Vec<_>, Vec<_>) = by_name
        .into_iter()
        .partition(|(k, _)| k.starts_with(TEXT_TOWER_PREFIX));
    report.text_tower = text.into_iter().collect();
    report.ignored = rest.into_iter().map(|(k, _)| k).collect();
    report.ignored.sort();
    Ok((varmap, unet, vq, report))
}
