//! G-HOP (Ye et al., CVPR 2024), a diffusion prior over hand-object interaction grids,
//! in candle: the ops candle lacks (`ops`), the networks (`nn`), the diffusion schedule
//! and samplers (`diffusion`), the interaction grid (`grid`, `interaction`), the hand in
//! tensors (`hand`) and its fit to a skeletal field (`fit`), text conditioning (`text`,
//! `embeddings`, `minilm` for the small configuration, `clip` for the official one),
//! training (`train`). See `shared/GHOP.md`.

pub mod clip;
pub mod dataset;
pub mod diffusion;
pub mod embeddings;
pub mod fit;
pub mod grid;
pub mod hand;
pub mod interaction;
pub mod lbfgs;
pub mod mcubes;
pub mod minilm;
pub mod nn;
pub mod ops;
pub mod prior;
pub mod rank;
pub mod synth;
pub mod text;
pub mod train;
mod transformer;
pub mod weights;

/// The device a `--device` name picks: `cpu`, or `cuda` / `cuda:N` in a build with the
/// `cuda` feature (candle's CUDA backend; needs the CUDA toolkit to build).
pub fn device(name: &str) -> anyhow::Result<candle_core::Device> {
    let ordinal = match name {
        "cpu" => return Ok(candle_core::Device::Cpu),
        "cuda" => 0,
        n => match n.strip_prefix("cuda:").and_then(|i| i.parse().ok()) {
            Some(i) => i,
            None => anyhow::bail!("device `{name}`: use cpu, cuda or cuda:N"),
        },
    };
    if !candle_core::utils::cuda_is_available() {
        anyhow::bail!(
            "device `{name}`: this graspbench was built without CUDA; build it with \
             `cargo build --release --features cuda` (needs the CUDA toolkit), or use cpu"
        );
    }
    Ok(candle_core::Device::new_cuda(ordinal)?)
}

#[cfg(test)]
mod tests {
    /// G-HOP is a method of its own: it shares infrastructure with the baselines
    /// through the harness, never by importing them (its tests may use them).
    #[test]
    fn the_library_does_not_depend_on_the_baselines() {
        let manifest = include_str!("../Cargo.toml");
        let start = manifest
            .find("\n[dependencies]")
            .expect("a [dependencies] table");
        let rest = &manifest[start + 1..];
        let table = &rest[..rest[1..].find("\n[").map_or(rest.len(), |i| i + 1)];
        assert!(table.lines().any(|l| l.starts_with("harness")), "{table}");
        assert!(
            !table.lines().any(|l| l.starts_with("baselines")),
            "{table}"
        );
    }
}
