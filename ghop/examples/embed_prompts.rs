//! Regenerates `ghop/assets/prompts-minilm.safetensors`, the precomputed all-MiniLM-L6-v2
//! embeddings of "" and every category's default prompt (`Precomputed::builtin`).
//! Fetches the model first (`graspbench data fetch minilm`, into the data folder) unless
//! `--model DIR` names a folder. The output is byte-identical from run to run.
//!
//!     cargo run --release -p ghop --example embed_prompts [-- --model DIR] [--out FILE]

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Result};
use ghop::embeddings::{builtin_prompts, write_table};
use ghop::minilm::MiniLm;

fn main() -> Result<()> {
    let mut model = None;
    let mut out =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/prompts-minilm.safetensors");
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match (a.as_str(), args.next()) {
            ("--model", Some(v)) => model = Some(PathBuf::from(v)),
            ("--out", Some(v)) => out = PathBuf::from(v),
            _ => bail!("usage: embed_prompts [--model DIR] [--out FILE]"),
        }
    }
    let dir = match model {
        Some(d) => d,
        None => ghop::minilm::fetch(&harness::data::default_root())?,
    };
    let t = Instant::now();
    let enc = MiniLm::load(&dir)?;
    let loaded = t.elapsed().as_secs_f64();
    let prompts = builtin_prompts();
    let t = Instant::now();
    write_table(&enc, &prompts, &out)?;
    let s = t.elapsed().as_secs_f64();
    println!(
        "{}: {} prompts from {} (load {loaded:.2} s, embed {s:.2} s, {:.1} ms a prompt)",
        out.display(),
        prompts.len(),
        dir.display(),
        1e3 * s / prompts.len() as f64
    );
    Ok(())
}
