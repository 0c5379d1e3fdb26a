//! `graspbench merge`: shard folders joined into the folder an unsharded run writes,
//! byte for byte.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::fsutil::write_atomic;
use crate::results::GraspResult;
use crate::summary::summarize;

use super::resume::rewrite_csv;
use super::*;

/// Joins the results folders of shards 1/N..N/N of one run into `out_dir`, with exactly
/// the bytes that one unsharded run writes: results in input order, the CSV, the run
/// record and the summary (recomputed over all grasps; nothing is rescored).
pub fn merge(shard_dirs: &[PathBuf], out_dir: &Path, allow_engine_mix: bool) -> Result<RunReport> {
    struct Part {
        config: RunConfig,
        summary: RunSummary,
        lines: Vec<(usize, String, GraspResult)>,
    }
    let mut parts = Vec::new();
    for dir in shard_dirs {
        let read_json = |name: &str| -> Result<String> {
            let p = dir.join(name);
            std::fs::read_to_string(&p).map_err(|e| {
                Error::file(
                    &p,
                    format!("cannot read ({e}); is this a finished shard's results folder?"),
                )
            })
        };
        let config: RunConfig = serde_json::from_str(&read_json(RUN_FILE)?)
            .map_err(|e| Error::file(&dir.join(RUN_FILE), format!("unreadable run record: {e}")))?;
        let summary: RunSummary = serde_json::from_str(&read_json(SUMMARY_FILE)?).map_err(|e| {
            Error::file(&dir.join(SUMMARY_FILE), format!("unreadable summary: {e}"))
        })?;
        let text = read_json(JSONL_FILE)?;
        let mut lines = Vec::new();
        for (i, l) in text.lines().enumerate() {
            let r: GraspResult = serde_json::from_str(l).map_err(|e| {
                Error::file(
                    &dir.join(JSONL_FILE),
                    format!("line {}: unreadable result: {e}", i + 1),
                )
            })?;
            lines.push((r.line, l.to_string(), r));
        }
        parts.push(Part {
            config,
            summary,
            lines,
        });
    }
    let first = parts
        .first()
        .ok_or_else(|| Error::input("merge: no shard folders given"))?;
    let count = first
        .config
        .shard
        .as_deref()
        .map(Shard::parse)
        .transpose()?
        .ok_or_else(|| {
            Error::file(
                &shard_dirs[0],
                "not a shard's results (its run.json has no shard)",
            )
        })?
        .count;
    let mut have = vec![None::<&PathBuf>; count as usize];
    for (p, dir) in parts.iter().zip(shard_dirs) {
        let s = p
            .config
            .shard
            .as_deref()
            .map(Shard::parse)
            .transpose()?
            .ok_or_else(|| Error::file(dir, "not a shard's results (its run.json has no shard)"))?;
        if p.config.protocol_version != first.config.protocol_version {
            return Err(Error::file(
                dir,
                format!(
                    "holds protocol `{}` version {} but {} holds version {}; results of different protocol versions are never merged: rescore the older shards with this graspbench",
                    p.config.protocol,
                    p.config.protocol_version,
                    shard_dirs[0].display(),
                    first.config.protocol_version
                ),
            ));
        }
        if p.config.engine != first.config.engine && !allow_engine_mix {
            return Err(Error::file(
                dir,
                format!(
                    "was simulated with {} but {} with {}; results of different engines are not merged unless asked (--allow-engine-mix): a verdict should not hinge on a mix of contact models",
                    p.config.engine,
                    shard_dirs[0].display(),
                    first.config.engine
                ),
            ));
        }
        let whole = |c: &RunConfig| RunConfig {
            shard: None,
            engine: String::new(),
            ..c.clone()
        };
        if s.count != count || whole(&p.config) != whole(&first.config) {
            return Err(Error::file(
                dir,
                format!("is not a shard of the same run as {} (settings, grasp file or shard count differ)", shard_dirs[0].display()),
            ));
        }
        if let Some(other) = have[s.index as usize - 1].replace(dir) {
            return Err(Error::file(
                dir,
                format!(
                    "shard {s} again (also {}): give each shard's folder once (were two runs given the same --shard?)",
                    other.display()
                ),
            ));
        }
    }
    if let Some(k) = have.iter().position(Option::is_none) {
        return Err(Error::input(format!(
            "merge: shard {}/{count} is missing",
            k + 1
        )));
    }

    let mut lines: Vec<(usize, String, GraspResult)> =
        parts.iter().flat_map(|p| p.lines.iter().cloned()).collect();
    lines.sort_by_key(|(line, _, _)| *line);
    std::fs::create_dir_all(out_dir)
        .map_err(|e| Error::file(out_dir, format!("cannot create the output folder: {e}")))?;
    let _lock = crate::lock::lock_folder(out_dir)?;
    // Shards of several engines (--allow-engine-mix): every engine, in shard order.
    let mut engines: Vec<&str> = Vec::new();
    for p in &parts {
        if !engines.contains(&p.config.engine.as_str()) {
            engines.push(&p.config.engine);
        }
    }
    let engine = engines.join(" + ");
    let config = RunConfig {
        shard: None,
        engine: engine.clone(),
        ..first.config.clone()
    };
    write_atomic(
        &out_dir.join(RUN_FILE),
        &serde_json::to_vec_pretty(&config).expect("config serialises"),
    )?;
    let mut jsonl = String::new();
    for (_, text, _) in &lines {
        jsonl.push_str(text);
        jsonl.push('\n');
    }
    write_atomic(&out_dir.join(JSONL_FILE), jsonl.as_bytes())?;
    let results: Vec<GraspResult> = lines.into_iter().map(|(_, _, r)| light(r)).collect();
    rewrite_csv(&out_dir.join(CSV_FILE), &results)?;
    let mut simulation = first.summary.simulation.clone();
    if let Some(section) = simulation.as_object_mut() {
        section.insert("engine".into(), engine.into());
    }
    let summary = RunSummary {
        simulation,
        n_grasps: results.len(),
        n_failed: results.iter().filter(|r| !r.is_ok()).count(),
        methods: summarize(&results),
        warnings: sorted_unique(
            parts
                .iter()
                .flat_map(|p| p.summary.warnings.clone())
                .collect(),
        ),
        shard: None,
        ..first.summary.clone()
    };
    finish(out_dir, summary, 0)
}
