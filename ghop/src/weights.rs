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

/// Sets every parameter of `varmap` (built for `cfg`) to its namesake in `from` (built
/// for `from_cfg`, named `what` in errors), so that training starts from trained
/// weights (fine-tuning) instead of random ones. The configurations must be equal.
pub fn copy_into(
    varmap: &VarMap,
    cfg: &GhopConfig,
    from: &VarMap,
    from_cfg: &GhopConfig,
    what: &str,
) -> Result<()> {
    if cfg.to_json()? != from_cfg.to_json()? {
        bail!("{what}: its configuration is not the one being trained (--config): start from weights of the same configuration");
    }
    let source = from.data().lock().expect("VarMap lock");
    for (name, var) in varmap.data().lock().expect("VarMap lock").iter() {
        let t = source
            .get(name)
            .with_context(|| format!("{what}: no parameter `{name}`"))?;
        var.set(t.as_tensor())
            .with_context(|| format!("{what}: parameter `{name}`"))?;
    }
    Ok(())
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

/// The largest checkpoint member read (4 GiB): G-HOP's largest tensor is a few
/// hundred MiB.
pub const MAX_CKPT_MEMBER_BYTES: u64 = 4 << 30;

/// The tensors of a torch zip checkpoint's `state_dict`, each checked to fit in its
/// storage member before it is read, and every member within
/// [`MAX_CKPT_MEMBER_BYTES`] and what its compressed bytes can hold.
pub fn read_ckpt(path: &Path) -> Result<Vec<(String, candle_core::Tensor)>> {
    let unreadable = || {
        format!(
            "{}: not a readable PyTorch checkpoint with a state_dict",
            path.display()
        )
    };
    let members = harness::io::zipped::members(path, MAX_CKPT_MEMBER_BYTES)?;
    for m in members.iter().filter(|m| m.name.ends_with("data.pkl")) {
        let pickle = harness::io::zipped::read_named(path, &m.name, MAX_CKPT_MEMBER_BYTES)?;
        check_pickle(&pickle).with_context(|| {
            format!(
                "{}: `{}` is damaged: save the checkpoint again",
                path.display(),
                m.name
            )
        })?;
    }
    let infos = candle_core::pickle::read_pth_tensor_info(path, false, Some("state_dict"))
        .with_context(unreadable)?;
    for info in &infos {
        let need = info
            .layout
            .dims()
            .iter()
            .try_fold(1usize, |n, &d| n.checked_mul(d))
            .and_then(|n| n.checked_mul(info.dtype.size_in_bytes()))
            .and_then(|n| n.checked_add(info.layout.start_offset()));
        let have = members.iter().find(|m| m.name == info.path).map(|m| m.size);
        if let (Some(have), Some(need)) = (have, need) {
            if need as u64 <= have {
                continue;
            }
        }
        bail!(
            "{}: tensor `{}` of shape {:?} needs {} bytes of storage `{}`, which has {}: \
             the checkpoint is damaged; save it again",
            path.display(),
            info.name,
            info.layout.dims(),
            need.map_or("more than 2^64".into(), |n| n.to_string()),
            info.path,
            have.map_or("none".into(), |n| n.to_string()),
        );
    }
    candle_core::pickle::read_all_with_key(path, Some("state_dict")).with_context(unreadable)
}

/// Refuses a checkpoint pickle that candle's reader (0.9) would overflow on: an integer
/// wider than 8 bytes, or a tensor at a negative or huge storage offset. It must also be
/// a pickle our bounded reader reads ([`harness::io::pickle::parse`]).
fn check_pickle(bytes: &[u8]) -> Result<()> {
    use harness::io::pickle::PyValue;
    let (_, ops) = repugnant_pickle::parse_ops::<()>(bytes)
        .map_err(|_| anyhow::anyhow!("not a readable pickle"))?;
    if ops
        .iter()
        .any(|op| matches!(op, repugnant_pickle::ops::PickleOp::LONG1(b) if b.len() > 8))
    {
        bail!("an integer wider than 8 bytes");
    }
    let top = harness::io::pickle::parse(bytes).map_err(anyhow::Error::msg)?;
    let mut pending = vec![&top];
    while let Some(v) = pending.pop() {
        match v {
            PyValue::Object { class, state } if class == "torch._utils._rebuild_tensor_v2" => {
                match &**state {
                    PyValue::Tuple(args) => match args.get(1) {
                        Some(PyValue::Int(offset)) if (0..1 << 48).contains(offset) => {}
                        _ => bail!("a tensor whose storage offset is not a small integer"),
                    },
                    _ => bail!("a tensor without its arguments"),
                }
            }
            PyValue::Object { state, .. } => pending.push(state),
            PyValue::List(items) | PyValue::Tuple(items) => pending.extend(items),
            PyValue::Dict(entries) => pending.extend(entries.iter().flat_map(|(k, v)| [k, v])),
            _ => {}
        }
    }
    Ok(())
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
    let tensors = read_ckpt(path)?;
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
