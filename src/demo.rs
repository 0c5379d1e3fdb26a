//! `graspbench demo`: the main job on built-in defaults, with no files needed.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use harness::evaluate::EvalOptions;
use harness::pipeline::{self, RunOptions};
use harness::ObjectSet;

use crate::progress::Bar;

#[derive(Args)]
pub struct DemoArgs {
    /// Output folder (the grasps, one results folder per protocol, report and plots); its
    /// earlier demo results are replaced.
    #[arg(long, default_value = "graspbench-demo")]
    out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Full size: two `ghop` grasps per object with G-HOP's own settings (500 SDS
    /// iterations, ranking over 100 steps x 5 draws) instead of the quick demo's one
    /// grasp at 10 iterations (minutes instead of seconds; docs/ghop.md has its time).
    #[arg(long)]
    full: bool,
}

pub fn run(a: DemoArgs) -> Result<i32> {
    let objects = ObjectSet::primitives();
    // The demo owns its folder and starts afresh: results of an older version (other
    // grasps) would otherwise be refused as another run's.
    for stale in [
        "strict",
        "grasptta",
        "heuristic.jsonl",
        "random.jsonl",
        "ghop.jsonl",
    ] {
        let p = a.out.join(stale);
        if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else if p.exists() {
            std::fs::remove_file(&p)
        } else {
            Ok(())
        }
        .with_context(|| format!("{}: cannot clear the demo's old output", p.display()))?;
    }
    let grasps = harness::demo::write_demo_grasps(&objects, &a.out)?;
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    generate_baselines(&objects, &grasps, threads, a.full)?;
    let mut code = 0;
    let mut folders = Vec::new();
    for name in ["strict", "grasptta"] {
        let protocol = harness::protocol::by_name(name)?;
        let out = a.out.join(name);
        let bar = Bar::new(name);
        let report = pipeline::run(
            &objects,
            &grasps,
            &out,
            protocol,
            EvalOptions::default(),
            &RunOptions {
                threads,
                shard: None,
            },
            &bar,
        )?;
        println!("{}", reports::markdown_summary(&report.summary));
        code = code.max(crate::eval::exit_code(&report, true));
        folders.push(out);
    }
    write_reports(&folders, &a.out)?;
    println!(
        "Leaderboard (both protocols; `graspbench report` made it):\n\n{}",
        std::fs::read_to_string(a.out.join("report.md"))?
    );
    println!(
        "Grasps: {}; results: {}/<protocol>/{{grasps.csv,grasps.jsonl,summary.json}}; report: {}/report.{{md,html}}, plots in {}/plots/",
        grasps.display(),
        a.out.display(),
        a.out.display(),
        a.out.display()
    );
    Ok(code)
}

/// Grasps per object from `heuristic` and `random`.
const BASELINE_GRASPS: usize = 2;

/// `ghop` grasps per object and settings. The quick demo cuts G-HOP so that the whole
/// demo runs in about a minute on 2 cores: one grasp per object, 10 SDS iterations
/// (G-HOP: 500), a ranking over 2 respaced steps x 1 draw (G-HOP: 100 x 5), refinement
/// as G-HOP (101 steps). `--full` (and `graspbench generate --method ghop`) use G-HOP's
/// settings.
fn demo_ghop(full: bool) -> (usize, crate::generate::GhopFlags) {
    if full {
        return (2, crate::generate::GhopFlags::default());
    }
    let flags = crate::generate::GhopFlags {
        ghop_iterations: Some(10),
        rank_steps: Some(2),
        rank_draws: Some(1),
        ..Default::default()
    };
    (1, flags)
}

/// Appends `heuristic`, `random` and `ghop` grasps (seed 0) to the demo's grasp file,
/// each generated into its own file first.
fn generate_baselines(
    objects: &ObjectSet,
    grasps: &Path,
    threads: usize,
    full: bool,
) -> Result<()> {
    let (ghop_grasps, flags) = demo_ghop(full);
    let registry = crate::generate::registry_with(&flags);
    let dir = grasps.parent().unwrap_or(Path::new("."));
    let mut all = std::fs::read_to_string(grasps)
        .with_context(|| format!("{}: cannot read", grasps.display()))?;
    for method in ["heuristic", "random", "ghop"] {
        let out = dir.join(format!("{method}.jsonl"));
        let opts = harness::generate::GenerateOptions {
            n: if method == "ghop" {
                ghop_grasps
            } else {
                BASELINE_GRASPS
            },
            seed: 0,
            threads,
            ..Default::default()
        };
        let report = harness::generate::generate_file(
            registry.find(method)?,
            objects,
            &opts,
            &out,
            &Bar::new(method),
        )?;
        if !report.failures.is_empty() {
            anyhow::bail!("demo: `{method}` failed on {:?}", report.failures);
        }
        all.push_str(
            &std::fs::read_to_string(&out)
                .with_context(|| format!("{}: cannot read", out.display()))?,
        );
    }
    std::fs::write(grasps, all).with_context(|| format!("{}: cannot write", grasps.display()))
}

/// What a user makes of the results next: the tables and an HTML report of both
/// protocols, the README's plots (max depth per method, displacement histogram, the
/// `wrap` contact map under `strict`, best and worst grasps by max depth).
fn write_reports(folders: &[PathBuf], out: &Path) -> Result<()> {
    use reports::export::{tables_of, Exporter, Markdown};
    use reports::plot::{self, Format};
    let results = folders
        .iter()
        .map(|f| reports::load::load(f))
        .collect::<Result<Vec<_>>>()?;
    let write = |name: &str, bytes: &[u8]| -> Result<()> {
        let path = out.join(name);
        std::fs::write(&path, bytes).with_context(|| format!("{}: cannot write", path.display()))
    };
    let runs: Vec<_> = results.iter().map(|r| &r.summary).collect();
    let md = Markdown.export(&tables_of(&results)) + &reports::validity_markdown(&runs);
    write("report.md", md.as_bytes())?;
    write("report.html", reports::html::report(&results)?.as_bytes())?;
    std::fs::create_dir_all(out.join("plots"))?;
    write(
        "plots/max_depth_cm.png",
        &plot::distribution(&results, "max_depth_cm", Format::Png)?,
    )?;
    write(
        "plots/displacement.png",
        &plot::displacement_histogram(&results, Format::Png)?,
    )?;
    let strict = &results[0];
    let map = plot::contact_map(strict, "wrap", &plot::flat_open_hand()?)?;
    write(
        "plots/contact_wrap.png",
        &plot::encode_image(&map, Format::Png)?,
    )?;
    let thumbs = plot::thumbnails(strict, &plot::ThumbnailOptions::new("max_depth_cm", 3))?;
    write(
        "plots/best_worst_max_depth.png",
        &plot::encode_image(&thumbs, Format::Png)?,
    )?;
    Ok(())
}
