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
