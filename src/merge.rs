//! `graspbench merge`: join the results folders of `eval --shard K/N` runs.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

#[derive(Args)]
pub struct MergeArgs {
    /// The shards' results folders (1/N..N/N, any order).
    #[arg(required = true)]
    shards: Vec<PathBuf>,
    /// Output folder: the same files, byte for byte, as one unsharded run.
    #[arg(long)]
    out: PathBuf,
    /// Merge shards simulated with different physics engines (refused otherwise); the
    /// merged run names every engine.
    #[arg(long)]
    allow_engine_mix: bool,
}

pub fn run(a: MergeArgs) -> Result<i32> {
    let report = harness::pipeline::merge(&a.shards, &a.out, a.allow_engine_mix)?;
    print!("{}", reports::markdown_summary(&report.summary));
    eprintln!(
        "{} shards merged: {} grasps, {} failed; results in {}",
        a.shards.len(),
        report.n_grasps,
        report.n_failed,
        report.out_dir.display()
    );
    Ok(0)
}
