//! `graspbench eval`: score a grasp file under one protocol.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use harness::evaluate::{Axis, EvalOptions};
use harness::pipeline::{self, RunOptions};
use harness::ObjectSet;

use crate::progress::Bar;

#[derive(Args)]
pub struct EvalArgs {
    /// Object manifest (.toml/.json) or a built-in set (builtin:primitives).
    #[arg(long)]
    objects: String,
    /// Grasp records, JSON Lines (graspbench.grasp/v1).
    #[arg(long)]
    grasps: PathBuf,
    #[arg(long, default_value = harness::protocol::DEFAULT, help = harness::protocol::names_help())]
    protocol: String,
    /// Output folder: grasps.csv, grasps.jsonl, summary.json; a rerun resumes.
    #[arg(long)]
    out: PathBuf,
    /// Worker threads (default: all cores); results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Gravity direction of legacy drop tests, in the grasp frame.
    #[arg(long, default_value = "y", allow_hyphen_values = true)]
    gravity_axis: String,
    /// Skip the drop test.
    #[arg(long)]
    no_sim: bool,
    /// Physics engine of the drop tests: rapier, or mujoco (a build with `--features
    /// mujoco`).
    #[arg(long, default_value = "rapier")]
    engine: String,
    /// Use this hand model for every record (mesh, mano, open).
    #[arg(long)]
    hand_model: Option<String>,
    /// Folder with MANO_RIGHT/MANO_LEFT .pkl (or .npz) (default: $GRASPBENCH_MANO_DIR).
    #[arg(long)]
    mano_dir: Option<PathBuf>,
    /// Exit non-zero when any grasp could not be scored.
    #[arg(long)]
    strict_input: bool,
    /// Score only share K of N (by grasp id), e.g. for a Slurm array; `graspbench merge`
    /// joins the shards' folders.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
}

pub fn run(a: EvalArgs) -> Result<i32> {
    let protocol = harness::protocol::by_name(&a.protocol)?;
    let objects = ObjectSet::open(&a.objects)?;
    let options = EvalOptions {
        gravity_axis: Axis::parse(&a.gravity_axis).map_err(anyhow::Error::msg)?,
        simulate: !a.no_sim,
        engine: sim::engine_named(&a.engine)?,
        hand_model: a.hand_model,
        mano_dir: a
            .mano_dir
            .or_else(|| std::env::var_os("GRASPBENCH_MANO_DIR").map(PathBuf::from)),
        ..EvalOptions::default()
    };
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let shard = a.shard.as_deref().map(pipeline::Shard::parse).transpose()?;
    let bar = Bar::new(protocol.name);
    let report = pipeline::run(
        &objects,
        &a.grasps,
        &a.out,
        protocol,
        options,
        &RunOptions { threads, shard },
        &bar,
    )?;
    print!("{}", reports::markdown_summary(&report.summary));
    eprintln!(
        "{} grasps scored under `{}`{}, {} failed{}; results in {}",
        report.n_grasps - report.n_failed,
        protocol.name,
        shard.map(|s| format!(" (shard {s})")).unwrap_or_default(),
        report.n_failed,
        if report.n_resumed > 0 {
            format!(" ({} kept from the earlier run)", report.n_resumed)
        } else {
            String::new()
        },
        report.out_dir.display()
    );
    Ok(exit_code(&report, a.strict_input))
}

/// 1 when nothing could be scored, or when anything failed and the user asked for that.
pub fn exit_code(report: &pipeline::RunReport, strict_input: bool) -> i32 {
    let nothing = report.n_grasps == report.n_failed;
    if nothing || (strict_input && report.n_failed > 0) {
        1
    } else {
        0
    }
}
