//! `graspbench rank`: G-HOP's ranking score for every grasp of a file (any method's),
//! written into a copy of the records (`ghop::rank`).

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;
use ghop::rank::{identity, rank_file, Noise, RankOptions};
use harness::ObjectSet;

use crate::progress::Bar;

#[derive(Args)]
pub struct RankArgs {
    /// Object manifest (.toml/.json) or a built-in set (builtin:ho3d).
    #[arg(long)]
    objects: String,
    /// Grasp records, JSON Lines (graspbench.grasp/v1); right `open` hands, `mano` ones
    /// with flat_hand_mean, and `mesh` ones with MANO's topology (with --mano-dir) are scored.
    #[arg(long)]
    grasps: PathBuf,
    /// The ranked copy of the records (JSON Lines); a rerun resumes it.
    #[arg(long)]
    out: PathBuf,
    /// Prior weights (ours: .safetensors; official: .ckpt); default: the shipped small prior.
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Respaced steps the score averages over, spread over 0..100 (G-HOP: 100).
    #[arg(long, default_value_t = 100)]
    steps: usize,
    /// Noise draws per step (G-HOP: 5).
    #[arg(long, default_value_t = 5)]
    draws: usize,
    /// Seed of the noise draws.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// `shared`: every grasp of an object gets the same draws (common random numbers, so
    /// that scores differ by the grasps); `per-grasp`: draws from each grasp's id.
    #[arg(long, default_value = "shared")]
    noise: String,
    /// Worker threads (default: all cores); the scores do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Folder with MANO_RIGHT .pkl (or .npz), whose J_regressor places a mesh hand's
    /// joints (default: $GRASPBENCH_MANO_DIR).
    #[arg(long)]
    mano_dir: Option<PathBuf>,
}

pub fn run(a: RankArgs) -> Result<i32> {
    let noise = match a.noise.as_str() {
        "shared" => Noise::Shared,
        "per-grasp" => Noise::PerGrasp,
        other => bail!("--noise {other}: use shared or per-grasp"),
    };
    if a.steps == 0 || a.draws == 0 {
        bail!("--steps and --draws must be at least 1");
    }
    let k = a.steps.min(100);
    let opts = RankOptions {
        steps: (0..k).map(|i| i * 100 / k).collect(),
        draws: a.draws,
        seed: a.seed,
        noise,
    };
    check_grasps(&a.grasps)?;
    let objects = ObjectSet::open(&a.objects)?;
    let device = ghop::device("cpu")?;
    let (prior, sha) = match &a.weights {
        Some(w) => (
            ghop::prior::Prior::load(w, &device)?,
            harness::fsutil::sha256_file(w).map_err(|e| anyhow::anyhow!("{}: {e}", w.display()))?,
        ),
        None => (
            ghop::prior::Prior::shipped(&device)?,
            harness::fsutil::sha256_hex(ghop::prior::SHIPPED_WEIGHTS),
        ),
    };
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let started = std::time::Instant::now();
    let bar = Bar::new("rank");
    let report = rank_file(
        &prior,
        &objects,
        &a.grasps,
        &a.out,
        &identity(&sha, &opts),
        &opts,
        &harness::hand::HandContext::new(
            a.grasps.parent().map(PathBuf::from).unwrap_or_default(),
            a.mano_dir
                .clone()
                .or_else(|| std::env::var_os("GRASPBENCH_MANO_DIR").map(PathBuf::from)),
        ),
        threads,
        &bar,
    )?;
    let secs = started.elapsed().as_secs_f64();
    let new = report.records - report.resumed;
    eprintln!(
        "{} of {} records scored ({} steps x {} draws, {} noise) in {secs:.1} s ({:.2} s per record){}; records in {}",
        report.scored,
        report.records,
        opts.steps.len(),
        opts.draws,
        noise.name(),
        secs / new.max(1) as f64,
        if report.resumed > 0 {
            format!(", {} kept from the earlier run", report.resumed)
        } else {
            String::new()
        },
        a.out.display()
    );
    Ok(if report.scored == 0 { 1 } else { 0 })
}

/// Refuses a --grasps with no grasp record before the prior is loaded: ranking copies
/// lines that are not records as they are, so a wrong file would come back unscored.
fn check_grasps(path: &std::path::Path) -> Result<()> {
    let mut first_error = None;
    let reader = harness::grasp::GraspReader::open(path).map_err(|e| {
        anyhow::anyhow!(
            "{e}; --grasps takes the grasp file (graspbench.grasp/v1 JSON Lines) that `eval` reads"
        )
    })?;
    for line in reader {
        let line = line?;
        match line.record {
            Ok(_) => return Ok(()),
            Err(e) => {
                first_error.get_or_insert(format!("line {}: {e}", line.line));
            }
        }
    }
    match first_error {
        Some(e) => bail!(
            "{}: no line is a grasp record ({e}); --grasps takes graspbench.grasp/v1 JSON Lines, as `eval` does",
            path.display()
        ),
        None => bail!(
            "{}: the grasp file has no records; --grasps takes graspbench.grasp/v1 JSON Lines, as `eval` does",
            path.display()
        ),
    }
}
