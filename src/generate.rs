//! `graspbench generate` and `graspbench methods`: run a registered grasp generator over
//! an object set, and list what is registered.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use harness::generate::{generate_file, GenerateOptions, Registry};
use harness::ObjectSet;
use harness::Side;

use crate::progress::Bar;

/// Every generator this build has, `ghop` with GHOP.md's settings and the shipped prior.
pub fn registry() -> Registry {
    registry_with(&GhopFlags::default())
}

/// The generators with `ghop` configured by the command line.
pub fn registry_with(g: &GhopFlags) -> Registry {
    let mut r = Registry::default();
    baselines::register(&mut r);
    let mut o = ghop::synth::SynthOptions::default();
    if let Some(n) = g.ghop_iterations {
        o.iterations = n;
    }
    if g.no_refine {
        o.refine_steps = 0;
    }
    if let Some(k) = g.rank_steps {
        // k respaced indices spread over 0..100 (all 100 by default).
        o.rank_steps = (0..k.clamp(1, 100))
            .map(|i| i * 100 / k.clamp(1, 100))
            .collect();
    }
    if let Some(d) = g.rank_draws {
        o.rank_draws = d;
    }
    if g.official_guidance {
        o.guided = ghop::diffusion::Guided::First(11);
    }
    if let Some(d) = &g.ghop_device {
        o.device = d.clone();
    }
    o.batch = g
        .ghop_batch
        .map(|b| b as usize)
        .unwrap_or_else(|| ghop::synth::default_batch(&o.device));
    r.register(Box::new(ghop::synth::Ghop::new(g.weights.clone(), o)));
    r
}

/// Options of the `ghop` generator.
#[derive(Args, Clone, Debug, Default)]
pub struct GhopFlags {
    /// ghop: prior weights (ours: .safetensors; official: .ckpt); default: the shipped small prior.
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// ghop: SDS iterations (default 500, as G-HOP).
    #[arg(long)]
    pub ghop_iterations: Option<usize>,
    /// ghop: skip the refinement on the object mesh (the raw SDS result).
    #[arg(long)]
    pub no_refine: bool,
    /// ghop: respaced steps of the ranking score (default all 100).
    #[arg(long)]
    pub rank_steps: Option<usize>,
    /// ghop: noise draws per ranking step (default 5).
    #[arg(long)]
    pub rank_draws: Option<usize>,
    /// ghop: classifier-free guidance on channels 0-10 only, as the official code.
    #[arg(long)]
    pub official_guidance: bool,
    /// ghop: where the prior runs: cpu, or cuda[:N] in a build with `--features cuda`.
    #[arg(long)]
    pub ghop_device: Option<String>,
    /// ghop: grasps of an object synthesised together in one batch (default: 1 on the
    /// CPU, 8 on a GPU); each keeps its own seed.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub ghop_batch: Option<u64>,
}

#[derive(Args)]
pub struct GenerateArgs {
    /// Generator (`graspbench methods` lists them).
    #[arg(long)]
    method: String,
    /// Object manifest (.toml/.json) or a built-in set (builtin:primitives).
    #[arg(long)]
    objects: String,
    /// Grasps per object.
    #[arg(short, default_value_t = 4)]
    n: usize,
    /// Seed of the run; each grasp records its own seed, derived from it.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Grasp records to write (JSON Lines); a rerun skips objects already complete.
    #[arg(long)]
    out: PathBuf,
    /// Hand model of the records: open (no files) or mano.
    #[arg(long, default_value = "open")]
    hand_model: String,
    /// right or left.
    #[arg(long, default_value = "right")]
    side: String,
    /// Worker threads (default: all cores); the records do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    #[command(flatten)]
    ghop: GhopFlags,
}

pub fn run(a: GenerateArgs) -> Result<i32> {
    let registry = registry_with(&a.ghop);
    let generator = registry.find(&a.method)?;
    let objects = ObjectSet::open(&a.objects)?;
    let side = match a.side.as_str() {
        "right" => Side::Right,
        "left" => Side::Left,
        other => anyhow::bail!("--side {other}: use right or left"),
    };
    if !["open", "mano"].contains(&a.hand_model.as_str()) {
        anyhow::bail!(
            "--hand-model {}: generators write open or mano hands",
            a.hand_model
        );
    }
    let opts = GenerateOptions {
        n: a.n,
        seed: a.seed,
        hand_model: a.hand_model,
        side,
        threads: a
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
    };
    let started = std::time::Instant::now();
    let bar = Bar::new(generator.name());
    let report = generate_file(generator, &objects, &opts, &a.out, &bar)?;
    let secs = started.elapsed().as_secs_f64();
    eprintln!(
        "{} grasps by `{}` on {} objects in {secs:.1} s ({:.1} grasps/s){}{}; records in {}",
        report.written,
        generator.name(),
        objects.objects.len(),
        report.written as f64 / secs.max(1e-9),
        if report.kept_objects > 0 {
            format!(
                ", {} objects kept from the earlier run",
                report.kept_objects
            )
        } else {
            String::new()
        },
        if report.failures.is_empty() {
            String::new()
        } else {
            format!(", {} failed", report.failures.len())
        },
        a.out.display()
    );
    Ok(if report.written == 0 && report.kept_objects == 0 {
        1
    } else {
        0
    })
}

#[derive(Args)]
pub struct MethodsArgs {}

pub fn methods(_: MethodsArgs) -> Result<i32> {
    println!("| method | what it does | needs |\n|---|---|---|");
    for g in registry().iter() {
        println!("| {} | {} | {} |", g.name(), g.summary(), g.needs());
    }
    println!("\nImport other methods' outputs with `graspbench import --from SOURCE`:");
    for a in baselines::adapters::adapters() {
        println!("- `{}`: {}", a.name(), a.summary());
    }
    Ok(0)
}
