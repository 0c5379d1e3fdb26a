//! One run: stream the grasp file, score in parallel, append results in input order,
//! summarise.

use std::collections::HashMap;
use std::fs::OpenOptions;
use std::path::Path;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::evaluate::{EvalOptions, Evaluator};
use crate::fsutil::append_all;
use crate::grasp::{GraspLine, GraspReader};
use crate::hand::HandContext;
use crate::objects::ObjectSet;
use crate::protocol::Protocol;
use crate::results::{csv_row, GraspResult, RESULT_SCHEMA};
use crate::summary::{summarize, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, SUMMARY_SCHEMA};

use super::resume::{check_or_write_config, recover, rewrite_csv, scan_grasp_file, stale};
use super::*;

/// Scores `grasps` under `protocol` into `out_dir` (`grasps.jsonl`, `grasps.csv`,
/// `run.json`, `summary.json`). A rerun in the same folder resumes, and refuses to if
/// the settings in `run.json` differ. A grasp that fails is a failed result, not an error.
pub fn run(
    objects: &ObjectSet,
    grasps: &Path,
    out_dir: &Path,
    protocol: &'static Protocol,
    options: EvalOptions,
    run: &RunOptions,
    progress: &dyn Progress,
) -> Result<RunReport> {
    let (grasps_sha256, total) = scan_grasp_file(grasps)?;
    if total == 0 {
        return Err(Error::file(
            grasps,
            "the grasp file has no records (it is empty or blank); give --grasps a graspbench.grasp/v1 JSON Lines file",
        ));
    }
    std::fs::create_dir_all(out_dir)
        .map_err(|e| Error::file(out_dir, format!("cannot create the output folder: {e}")))?;
    let _lock = crate::lock::lock_folder(out_dir)?;
    let config = RunConfig {
        schema: "graspbench.run/v1".into(),
        version: crate::VERSION.into(),
        protocol: protocol.name.into(),
        protocol_version: protocol.version,
        objects: objects.source.clone(),
        grasps_sha256,
        simulate: options.simulate,
        engine: if options.simulate && protocol.sim != crate::protocol::SimRule::None {
            options.engine.label()
        } else {
            "none".into()
        },
        gravity_axis: options.gravity_axis.name(),
        hand_model: options.hand_model.clone(),
        mano_dir: options.mano_dir.clone(),
        decomposition: options.decomposition_for(protocol),
        shard: run.shard.map(|s| s.to_string()),
    };
    check_or_write_config(out_dir, &config)?;

    let jsonl_path = out_dir.join(JSONL_FILE);
    let csv_path = out_dir.join(CSV_FILE);
    let kept = recover(&jsonl_path)?;
    rewrite_csv(&csv_path, &kept)?;
    let mut jsonl = OpenOptions::new()
        .create(true)
        .append(true)
        .open(&jsonl_path)
        .map_err(|e| Error::file(&jsonl_path, e))?;
    let mut csv = OpenOptions::new()
        .append(true)
        .open(&csv_path)
        .map_err(|e| Error::file(&csv_path, e))?;

    let warnings = std::sync::Mutex::new(objects.notes.clone());
    let warn = |m: String| {
        progress.warn(&m);
        warnings.lock().unwrap().push(m);
    };
    let cache = sim::DecompositionCache::from_env();
    let evaluator = Evaluator::new(objects, protocol, options.clone(), cache, &warn);
    let ctx = HandContext::new(
        grasps.parent().map(Path::to_path_buf).unwrap_or_default(),
        options.mano_dir.clone(),
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(run.threads.max(1))
        .build()
        .map_err(|e| Error::input(format!("cannot start {} threads: {e}", run.threads)))?;

    let shard = run.shard;
    // Lines read, in or out of the shard: the progress bar counts the whole file.
    let read = std::cell::Cell::new(0u64);
    let mut reader = GraspReader::open(grasps)?.filter(|l| {
        read.set(read.get() + 1);
        match (l, shard) {
            (Ok(l), Some(s)) => s.contains(l),
            _ => true,
        }
    });
    let mut seen: HashMap<String, usize> = HashMap::new();
    let mut results: Vec<GraspResult> = Vec::with_capacity(total);
    // Results of the earlier run stand for the first input records; check that they do.
    for old in kept {
        let line = reader.next().transpose()?.ok_or_else(|| stale(out_dir))?;
        if line.line != old.line {
            return Err(stale(out_dir));
        }
        if let Ok(r) = &line.record {
            seen.entry(r.id.clone()).or_insert(line.line);
        }
        results.push(light(old));
    }
    let n_resumed = results.len();
    progress.start(total as u64, read.get());
    let mut reported = read.get();
    // Large enough that uneven grasps (a drop test costs 0.1 to 60 ms) balance across
    // threads within a chunk; each chunk is written and flushed when done.
    let chunk_size = run.threads.max(1) * 64;
    loop {
        let chunk: Vec<GraspLine> = reader.by_ref().take(chunk_size).collect::<Result<_>>()?;
        if chunk.is_empty() {
            break;
        }
        // Duplicate ids are decided in input order, before the parallel part.
        let dup: Vec<Option<usize>> = chunk
            .iter()
            .map(|l| match &l.record {
                Ok(r) => match seen.get(&r.id) {
                    Some(&first) => Some(first),
                    None => {
                        seen.insert(r.id.clone(), l.line);
                        None
                    }
                },
                Err(_) => None,
            })
            .collect();
        let scored: Vec<GraspResult> = pool.install(|| {
            chunk
                .par_iter()
                .zip(dup.par_iter())
                .map(|(l, d)| score_line(&evaluator, &ctx, grasps, protocol, l, *d))
                .collect()
        });
        // The chunk goes out in one append per file, taken back if it fails; a CSV
        // row lost that way is rewritten from the JSONL by the rerun.
        let mut lines = String::new();
        let mut rows = csv::Writer::from_writer(Vec::new());
        for r in scored {
            lines.push_str(&serde_json::to_string(&r).expect("results serialise"));
            lines.push('\n');
            rows.write_record(csv_row(&r))
                .expect("CSV rows go to memory");
            results.push(light(r));
        }
        let rows = rows.into_inner().expect("CSV rows go to memory");
        append_all(&mut jsonl, &jsonl_path, lines.as_bytes())?;
        append_all(&mut csv, &csv_path, &rows)?;
        progress.advance(read.get() - reported);
        reported = read.get();
    }
    progress.finish();

    let summary = RunSummary {
        schema: SUMMARY_SCHEMA.into(),
        version: crate::VERSION.into(),
        protocol: serde_json::to_value(protocol).expect("protocol serialises"),
        units: units(),
        simulation: simulation_section(protocol, &options),
        hand_model: options
            .hand_model
            .clone()
            .unwrap_or_else(|| "per record".into()),
        inputs: RunInputs {
            grasps: grasps.display().to_string(),
            grasps_sha256: config.grasps_sha256.clone(),
            object_set: objects.name.clone(),
            objects: objects.source.clone(),
        },
        n_grasps: results.len(),
        n_failed: results.iter().filter(|r| !r.is_ok()).count(),
        bootstrap: serde_json::json!({"resamples": BOOTSTRAP_RESAMPLES, "seed": BOOTSTRAP_SEED, "interval": 0.95}),
        methods: summarize(&results),
        warnings: sorted_unique(warnings.into_inner().unwrap()),
        shard: config.shard.clone(),
    };
    finish(out_dir, summary, n_resumed)
}

pub(super) fn score_line(
    ev: &Evaluator,
    ctx: &HandContext,
    file: &Path,
    protocol: &Protocol,
    l: &GraspLine,
    duplicate_of: Option<usize>,
) -> GraspResult {
    let here = format!("{}:{}", file.display(), l.line);
    let mut r = GraspResult {
        schema: RESULT_SCHEMA.into(),
        version: crate::VERSION.into(),
        protocol: protocol.name.into(),
        protocol_version: protocol.version,
        id: here.clone(),
        object: String::new(),
        method: "unknown".into(),
        line: l.line,
        seed: None,
        score: None,
        status: String::new(),
        figures: None,
    };
    let rec = match &l.record {
        Ok(rec) => rec,
        Err(e) => {
            r.status = format!("{here}: {e}");
            return r;
        }
    };
    r.id = rec.id.clone();
    r.object = rec.object.clone();
    r.method = rec.method.clone();
    r.seed = rec.seed;
    r.score = rec.score;
    if let Some(first) = duplicate_of {
        r.status = format!(
            "{here}: grasp `{}`: duplicate id (first on line {first}); ids must be unique",
            rec.id
        );
        return r;
    }
    match ev.evaluate(rec, ctx) {
        Ok(f) => {
            r.status = "ok".into();
            r.figures = Some(f);
        }
        Err(e) => r.status = format!("{here}: grasp `{}`: {e}", rec.id),
    }
    r
}

/// summary.json's `simulation`: the engine, the protocol's drop-test parameters, the
/// decomposition, and what the engine sets beyond them; `"off"` without a drop test.
fn simulation_section(protocol: &Protocol, options: &EvalOptions) -> serde_json::Value {
    if options.simulate && protocol.sim != crate::protocol::SimRule::None {
        let mut section = serde_json::json!({
            "engine": options.engine.label(),
            "mode": protocol.sim,
            "gravity_axis": if protocol.sim != crate::protocol::SimRule::Strict { options.gravity_axis.name() } else { "all six".into() },
            "parameters": match protocol.sim {
                crate::protocol::SimRule::Legacy | crate::protocol::SimRule::LegacyFromOrigin => serde_json::json!(sim::DropParams::legacy(options.gravity_axis.vector(crate::evaluate::GRAVITY))),
                crate::protocol::SimRule::Strict => serde_json::json!({
                    "actuated": sim::SqueezeParams::strict(),
                    "hand": crate::articulation::ArticulationParams::strict(),
                    // One of the six; the others differ only in the gravity direction.
                    "static (mesh hands)": sim::DropParams::strict(crate::evaluate::Axis::ALL[0].vector(crate::evaluate::GRAVITY)),
                }),
                crate::protocol::SimRule::None => unreachable!("no simulation section without a drop test"),
            },
            "decomposition": options.decomposition_for(protocol),
        });
        let own = options.engine.parameters();
        if !own.is_null() {
            section["engine_parameters"] = own;
        }
        section
    } else {
        serde_json::json!("off")
    }
}
