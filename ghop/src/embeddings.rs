//! Text encoders for G-HOP's context token: the live one (`MiniLm`, which needs the
//! fetched model) and `Precomputed`, a table shipped in the crate so that the default
//! prompts of all 155 categories and the unconditional "" need no download.
//!
//! The table (`assets/prompts-minilm.safetensors`, rewritten by
//! `cargo run -p ghop --example embed_prompts`) is a safetensors file with one tensor,
//! `embeddings` (F32, [N, dim]), whose row i belongs to the i-th prompt of the JSON
//! array in the metadata entry `prompts`; the metadata also names the `encoder`. It is
//! written by hand (sorted JSON, no timestamps) so that rerunning gives the same bytes.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::OnceLock;

use anyhow::{bail, ensure, Context, Result};
use candle_core::{Device, Tensor};

use crate::minilm::MiniLm;

/// Prompts to context vectors.
pub trait TextEncoder {
    /// Length of one vector.
    fn dim(&self) -> usize;
    /// The embedding space (the same for a model and its precomputed table).
    fn name(&self) -> &str;
    /// [N, dim] f32 on the CPU, one row per prompt.
    fn embed(&self, prompts: &[String]) -> Result<Tensor>;
}

/// The name of all-MiniLM-L6-v2's embedding space.
pub const MINILM_NAME: &str = "all-MiniLM-L6-v2";

impl TextEncoder for MiniLm {
    fn dim(&self) -> usize {
        self.config.hidden_size
    }
    fn name(&self) -> &str {
        MINILM_NAME
    }
    fn embed(&self, prompts: &[String]) -> Result<Tensor> {
        let texts: Vec<&str> = prompts.iter().map(String::as_str).collect();
        MiniLm::embed(self, &texts)
    }
}

/// The prompts the shipped table holds: "" (unconditional) then the default prompt
/// (attributes off, as the released G-HOP was trained) of every category.
pub fn builtin_prompts() -> Vec<String> {
    std::iter::once(String::new())
        .chain(
            crate::text::categories()
                .keys()
                .map(|c| crate::text::prompt(c, false).expect("attributes off never fails")),
        )
        .collect()
}

/// A fixed prompt -> vector table; a prompt not in it is an error, never a guess.
pub struct Precomputed {
    name: String,
    dim: usize,
    prompts: Vec<String>,
    index: HashMap<String, usize>,
    data: Vec<f32>,
}

impl Precomputed {
    /// The table shipped in the crate (all-MiniLM-L6-v2, `builtin_prompts()`).
    pub fn builtin() -> &'static Precomputed {
        static TABLE: OnceLock<Precomputed> = OnceLock::new();
        TABLE.get_or_init(|| {
            Precomputed::from_bytes(include_bytes!("../assets/prompts-minilm.safetensors"))
                .expect("ghop/assets/prompts-minilm.safetensors is damaged: regenerate it with `cargo run -p ghop --example embed_prompts`")
        })
    }

    /// Reads a table written by `write_table`.
    pub fn load(path: &Path) -> Result<Precomputed> {
        let bytes =
            std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
        Self::from_bytes(&bytes).with_context(|| format!("{}: not a prompt table", path.display()))
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Precomputed> {
        ensure!(bytes.len() >= 8, "shorter than a safetensors header");
        let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        ensure!(bytes.len() >= 8 + n, "header cut short");
        let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n])?;
        let meta = &header["__metadata__"];
        let prompts: Vec<String> = serde_json::from_str(
            meta["prompts"]
                .as_str()
                .context("no `prompts` in the metadata")?,
        )?;
        let name = meta["encoder"]
            .as_str()
            .context("no `encoder` in the metadata")?
            .to_string();
        let t = &header["embeddings"];
        ensure!(t["dtype"] == "F32", "`embeddings` is not F32");
        let shape: Vec<usize> = serde_json::from_value(t["shape"].clone())?;
        let offs: Vec<usize> = serde_json::from_value(t["data_offsets"].clone())?;
        let [rows, dim] = shape[..] else {
            bail!("`embeddings` is not 2-d")
        };
        ensure!(
            rows == prompts.len(),
            "{rows} rows for {} prompts",
            prompts.len()
        );
        let raw = bytes
            .get(8 + n + offs[0]..8 + n + offs[1])
            .filter(|r| r.len() == rows * dim * 4)
            .context("`embeddings` data out of range")?;
        let data = raw
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        let index = prompts
            .iter()
            .enumerate()
            .map(|(i, p)| (p.clone(), i))
            .collect();
        Ok(Precomputed {
            name,
            dim,
            prompts,
            index,
            data,
        })
    }

    pub fn contains(&self, prompt: &str) -> bool {
        self.index.contains_key(prompt)
    }

    /// The vector of one prompt.
    pub fn get(&self, prompt: &str) -> Option<&[f32]> {
        let i = *self.index.get(prompt)?;
        Some(&self.data[i * self.dim..(i + 1) * self.dim])
    }

    /// The prompts, in the table's order.
    pub fn prompts(&self) -> &[String] {
        &self.prompts
    }
}

impl TextEncoder for Precomputed {
    fn dim(&self) -> usize {
        self.dim
    }
    fn name(&self) -> &str {
        &self.name
    }
    fn embed(&self, prompts: &[String]) -> Result<Tensor> {
        let mut out = Vec::with_capacity(prompts.len() * self.dim);
        for p in prompts {
            let v = self.get(p).with_context(|| {
                format!(
                    "prompt {p:?} is not in the precomputed {} table ({} prompts: \"\" and each \
                     category's default prompt); fetch the encoder with `graspbench data fetch \
                     minilm` to embed any prompt",
                    self.name,
                    self.prompts.len()
                )
            })?;
            out.extend_from_slice(v);
        }
        Ok(Tensor::from_vec(
            out,
            (prompts.len(), self.dim),
            &Device::Cpu,
        )?)
    }
}

/// Embeds `prompts` with `encoder` and writes them as a table (format: module docs).
pub fn write_table(encoder: &dyn TextEncoder, prompts: &[String], path: &Path) -> Result<()> {
    let mut seen = std::collections::HashSet::new();
    ensure!(prompts.iter().all(|p| seen.insert(p)), "duplicate prompts");
    let e = encoder.embed(prompts)?;
    let (rows, dim) = e.dims2()?;
    ensure!(
        rows == prompts.len() && dim == encoder.dim(),
        "encoder gave {rows}x{dim}"
    );
    let data: Vec<f32> = e.flatten_all()?.to_vec1()?;
    let meta = BTreeMap::from([
        ("encoder", encoder.name().to_string()),
        ("prompts", serde_json::to_string(prompts)?),
    ]);
    let header = serde_json::json!({
        "__metadata__": meta,
        "embeddings": {"dtype": "F32", "shape": [rows, dim], "data_offsets": [0, data.len() * 4]},
    });
    let mut h = serde_json::to_vec(&header)?;
    while !h.len().is_multiple_of(8) {
        h.push(b' ');
    }
    let mut bytes = (h.len() as u64).to_le_bytes().to_vec();
    bytes.extend_from_slice(&h);
    for v in &data {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(path, bytes).with_context(|| format!("{}: cannot write", path.display()))
}
