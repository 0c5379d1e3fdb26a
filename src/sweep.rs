//! `graspbench sweep`: score every cell of a sweep config (methods x object sets x
//! protocols x seeds), skipping cells whose inputs have not changed, then write and print
//! a leaderboard. The work is in `harness::sweep`; the format is in `docs/sweeps.md`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use harness::pipeline::{RunOptions, RunSummary, Shard};
use harness::sweep::{CellOutcome, Sweep, SweepConfig, LEADERBOARD_FILE};

use crate::progress::Bar;

#[derive(Args)]
pub struct SweepArgs {
    /// The sweep config (TOML): methods, object sets, protocols, seeds; see docs/sweeps.md.
    config: PathBuf,
    /// Results tree (default: the config's `out`, else `sweep-results` next to it).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads per cell (default: all cores); results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Score only share K of N of every cell's grasps, into `<cell>/shard-K-of-N/`, and
    /// write no leaderboard; a later unsharded sweep merges the finished shards.
    #[arg(long)]
    shard: Option<String>,
    /// Score every cell again, even those that are up to date.
    #[arg(long)]
    force: bool,
}

pub fn run(a: SweepArgs) -> Result<i32> {
    let config = SweepConfig::load(&a.config)?;
    let shard = a.shard.as_deref().map(Shard::parse).transpose()?;
    let out = a.out.clone().unwrap_or_else(|| config.out.clone());
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let run = RunOptions { threads, shard };
    std::fs::create_dir_all(&out)
        .with_context(|| format!("{}: cannot create the results folder", out.display()))?;
    // One sweep per results tree, but the shards of a split sweep run side by side.
    let _lock = match shard {
        None => harness::lock::lock_folder(&out)?,
        Some(s) => harness::lock::lock_file(&out.join(harness::sweep::shard_folder(s)))?,
    };
    let sweep = Sweep::new(config);
    let cells = sweep.config.cells();
    let (mut ran, mut fresh, mut failed) = (0, 0, vec![]);
    let mut done: Vec<(usize, RunSummary)> = vec![];
    for (i, cell) in cells.iter().enumerate() {
        let name = sweep.config.cell_name(cell);
        let label = format!("[{}/{}] {name}", i + 1, cells.len());
        let bar = Bar::new(&label);
        match sweep.run_cell(&out, cell, &run, a.force, &bar) {
            Ok(outcome) => {
                let s = outcome.summary();
                let what = match &outcome {
                    CellOutcome::UpToDate(_) => {
                        fresh += 1;
                        "up to date".to_string()
                    }
                    CellOutcome::Ran(r) => {
                        ran += 1;
                        format!(
                            "{} grasps scored, {} failed{}",
                            s.n_grasps - s.n_failed,
                            s.n_failed,
                            if r.n_resumed > 0 {
                                format!(" ({} kept from the interrupted run)", r.n_resumed)
                            } else {
                                String::new()
                            }
                        )
                    }
                    CellOutcome::Merged(_) => {
                        ran += 1;
                        format!(
                            "merged from shards: {} grasps scored, {} failed",
                            s.n_grasps - s.n_failed,
                            s.n_failed
                        )
                    }
                };
                eprintln!("{label}: {what}");
                done.push((i, outcome.summary().clone()));
            }
            Err(e) => {
                eprintln!("{label}: FAILED: {e}");
                failed.push(name);
            }
        }
    }
    eprintln!(
        "{} cells{}: {ran} scored, {fresh} up to date, {} failed; results in {}",
        cells.len(),
        shard.map(|s| format!(" (shard {s})")).unwrap_or_default(),
        failed.len(),
        out.display()
    );
    if shard.is_none() {
        let board = leaderboard(&sweep, &done, &failed);
        let path = out.join(LEADERBOARD_FILE);
        write_if_changed(&path, &board)?;
        print!("{board}");
        eprintln!("leaderboard: {}", path.display());
    }
    if !failed.is_empty() {
        eprintln!("failed cells: {}", failed.join(", "));
        return Ok(1);
    }
    Ok(0)
}

/// One table per protocol (in the order first seen), one row per method x object set
/// (x seed when a set has several; x the records' own `method` when a grasp file holds
/// several), drawn by the reports crate's Markdown exporter, as `graspbench report` does.
fn leaderboard(sweep: &Sweep, done: &[(usize, RunSummary)], failed: &[String]) -> String {
    use reports::export::{Exporter, Markdown};
    let config = &sweep.config;
    let cells = config.cells();
    let several_seeds = config.objects.iter().any(|o| o.seeds.len() > 1);
    // Rows by object set, then method and seed.
    let mut order: Vec<&(usize, RunSummary)> = done.iter().collect();
    order.sort_by_key(|(i, _)| {
        let c = &cells[*i];
        (c.objects, c.method, c.seed)
    });
    let runs: Vec<(&str, RunSummary)> = order
        .iter()
        .map(|(i, s)| {
            let cell = &cells[*i];
            let mut label = config.methods[cell.method].name.clone();
            if several_seeds {
                label.push_str(&format!(" (seed {})", cell.seed));
            }
            let methods = if s.methods.len() == 1 {
                s.methods
                    .values()
                    .map(|m| (label.clone(), m.clone()))
                    .collect()
            } else {
                s.methods
                    .iter()
                    .map(|(rec, m)| (format!("{label} / {rec}"), m.clone()))
                    .collect()
            };
            let summary = RunSummary {
                methods,
                ..s.clone()
            };
            (config.objects[cell.objects].name.as_str(), summary)
        })
        .collect();
    let refs: Vec<(&str, &RunSummary)> = runs.iter().map(|(set, s)| (*set, s)).collect();
    let sets: Vec<&str> = config.objects.iter().map(|o| o.name.as_str()).collect();
    let mut out = format!(
        "# Sweep leaderboard\n\n{}: {} cells; object sets: {}. Rows: method{}; `method / record method` when a grasp file holds records of several methods.\n",
        config.path.display(),
        cells.len(),
        sets.join(", "),
        if several_seeds { " (seed)" } else { "" }
    );
    for table in reports::export::tables(&refs) {
        out.push_str(&format!("\n## `{}`\n\n", table.protocol));
        out.push_str(&Markdown.export(&[table]));
    }
    if done.is_empty() {
        out.push_str("\nNo cell finished.\n");
    }
    if !failed.is_empty() {
        out.push_str(&format!(
            "\nFailed cells (not in the tables): {}\n",
            failed.join(", ")
        ));
    }
    out
}

/// Leaves the file (and its modification time) alone when nothing changed.
fn write_if_changed(path: &Path, text: &str) -> Result<()> {
    if std::fs::read_to_string(path).is_ok_and(|old| old == text) {
        return Ok(());
    }
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    harness::fsutil::write_atomic(path, text.as_bytes())?;
    Ok(())
}
