//! `eval` as a library call: stream a grasp file, score grasps in parallel, write each
//! result as it is ready and in input order (appended and flushed, so an interrupted
//! run loses nothing and a rerun in the same folder resumes), then summarise.

use std::collections::{BTreeMap, HashMap};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};
use crate::evaluate::{EvalOptions, Evaluator, ENGINE};
use crate::grasp::{GraspLine, GraspReader};
use crate::hand::HandContext;
use crate::mesh::hex;
use crate::objects::ObjectSet;
use crate::protocol::Protocol;
use crate::results::{csv_row, GraspResult, CSV_COLUMNS, RESULT_SCHEMA};
use crate::summary::{
    summarize, MethodSummary, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, SUMMARY_SCHEMA,
};

/// How a run reports progress and warnings; the command line draws bars, tests and
/// libraries stay quiet.
pub trait Progress: Sync {
    /// `total` grasps in the input, `done` of them already scored by an earlier run.
    fn start(&self, total: u64, done: u64);
    fn advance(&self, n: u64);
    fn warn(&self, message: &str);
    fn finish(&self);
}

/// Reports nothing.
pub struct Quiet;

impl Progress for Quiet {
    fn start(&self, _: u64, _: u64) {}
    fn advance(&self, _: u64) {}
    fn warn(&self, _: &str) {}
    fn finish(&self) {}
}

#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Worker threads; results do not depend on it.
    pub threads: usize,
    /// Score only this share of the grasps; [`merge`] joins the shards.
    pub shard: Option<Shard>,
}

/// Share `index` of `count` (1-based) of a grasp file, for batch schedulers: a grasp
/// belongs to the share its id hashes to, so shares are stable whatever the file's order
/// or the machine, and every copy of a duplicate id lands in the same share.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl Shard {
    /// `K/N` with 1 <= K <= N.
    pub fn parse(s: &str) -> Result<Self> {
        let bad = || {
            Error::input(format!("shard `{s}`: expected K/N with 1 <= K <= N, e.g. 2/8 (Slurm: $((SLURM_ARRAY_TASK_ID+1))/$SLURM_ARRAY_TASK_COUNT)"))
        };
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (u32, u32) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// Whether a grasp file line is in this share: by grasp id, or by line number for a
    /// line that has no readable id.
    pub fn contains(&self, line: &GraspLine) -> bool {
        let key = match &line.record {
            Ok(r) => format!("id:{}", r.id),
            Err(_) => format!("line:{}", line.line),
        };
        let h = Sha256::digest(key.as_bytes());
        let v = u64::from_le_bytes(h[..8].try_into().expect("8 bytes"));
        v % self.count as u64 == (self.index - 1) as u64
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The settings a run's results depend on; a resumed run must match them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    pub schema: String,
    pub version: String,
    pub protocol: String,
    /// Runs written before protocols had versions are version 1.
    #[serde(default = "crate::results::first_version")]
    pub protocol_version: u32,
    pub objects: String,
    pub grasps_sha256: String,
    pub simulate: bool,
    pub gravity_axis: String,
    pub hand_model: Option<String>,
    pub mano_dir: Option<PathBuf>,
    pub decomposition: sim::DecompositionParams,
    /// `K/N` for one share of the grasps; absent for a whole run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunSummary {
    pub schema: String,
    pub version: String,
    pub protocol: serde_json::Value,
    pub units: BTreeMap<String, String>,
    pub simulation: serde_json::Value,
    pub hand_model: String,
    pub inputs: serde_json::Value,
    pub n_grasps: usize,
    pub n_failed: usize,
    pub bootstrap: serde_json::Value,
    pub methods: BTreeMap<String, MethodSummary>,
    /// Sorted and without repeats, so the bytes do not depend on the thread count.
    pub warnings: Vec<String>,
    /// `K/N` when these are the results of one share of the grasps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
}

#[derive(Debug)]
pub struct RunReport {
    pub out_dir: PathBuf,
    pub n_grasps: usize,
    pub n_failed: usize,
    /// Results kept from an earlier, interrupted run in the same folder.
    pub n_resumed: usize,
    pub summary: RunSummary,
}

const RUN_FILE: &str = "run.json";
pub const JSONL_FILE: &str = "grasps.jsonl";
pub const CSV_FILE: &str = "grasps.csv";
pub const SUMMARY_FILE: &str = "summary.json";

pub fn run(
    objects: &ObjectSet,
    grasps: &Path,
    out_dir: &Path,
    protocol: &'static Protocol,
    options: EvalOptions,
    run: &RunOptions,
    progress: &dyn Progress,
) -> Result<RunReport> {
    std::fs::create_dir_all(out_dir)
        .map_err(|e| Error::file(out_dir, format!("cannot create the output folder: {e}")))?;
    let (grasps_sha256, total) = scan_grasp_file(grasps)?;
    let config = RunConfig {
        schema: "graspbench.run/v1".into(),
        version: crate::VERSION.into(),
        protocol: protocol.name.into(),
        protocol_version: protocol.version,
        objects: objects.source.clone(),
        grasps_sha256,
        simulate: options.simulate,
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
    let mut csv = csv::Writer::from_writer(
        OpenOptions::new()
            .append(true)
            .open(&csv_path)
            .map_err(|e| Error::file(&csv_path, e))?,
    );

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
        for r in scored {
            let mut line = serde_json::to_string(&r).expect("results serialise");
            line.push('\n');
            jsonl
                .write_all(line.as_bytes())
                .map_err(|e| Error::file(&jsonl_path, e))?;
            csv.write_record(csv_row(&r))
                .map_err(|e| Error::file(&csv_path, e))?;
            results.push(light(r));
        }
        jsonl.flush().map_err(|e| Error::file(&jsonl_path, e))?;
        csv.flush().map_err(|e| Error::file(&csv_path, e))?;
        progress.advance(read.get() - reported);
        reported = read.get();
    }
    progress.finish();

    let summary = RunSummary {
        schema: SUMMARY_SCHEMA.into(),
        version: crate::VERSION.into(),
        protocol: serde_json::to_value(protocol).expect("protocol serialises"),
        units: units(),
        simulation: if options.simulate && protocol.sim != crate::protocol::SimRule::None {
            serde_json::json!({
                "engine": ENGINE,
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
            })
        } else {
            serde_json::json!("off")
        },
        hand_model: options
            .hand_model
            .clone()
            .unwrap_or_else(|| "per record".into()),
        inputs: serde_json::json!({
            "grasps": grasps.display().to_string(),
            "grasps_sha256": config.grasps_sha256,
            "objects": objects.source,
            "object_set": objects.name,
        }),
        n_grasps: results.len(),
        n_failed: results.iter().filter(|r| !r.is_ok()).count(),
        bootstrap: serde_json::json!({"resamples": BOOTSTRAP_RESAMPLES, "seed": BOOTSTRAP_SEED, "interval": 0.95}),
        methods: summarize(&results),
        warnings: sorted_unique(warnings.into_inner().unwrap()),
        shard: config.shard.clone(),
    };
    finish(out_dir, summary, n_resumed)
}

/// Writes the summary and reports the run.
fn finish(out_dir: &Path, summary: RunSummary, n_resumed: usize) -> Result<RunReport> {
    write_atomic(
        &out_dir.join(SUMMARY_FILE),
        &serde_json::to_vec_pretty(&summary).expect("summary serialises"),
    )?;
    Ok(RunReport {
        out_dir: out_dir.to_path_buf(),
        n_grasps: summary.n_grasps,
        n_failed: summary.n_failed,
        n_resumed,
        summary,
    })
}

fn score_line(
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

/// Lines in order, each once.
fn sorted_unique(mut v: Vec<String>) -> Vec<String> {
    v.sort();
    v.dedup();
    v
}

/// Joins the results folders of shards 1/N..N/N of one run into `out_dir`, with exactly
/// the bytes that one unsharded run writes: results in input order, the CSV, the run
/// record and the summary (recomputed over all grasps; nothing is rescored).
pub fn merge(shard_dirs: &[PathBuf], out_dir: &Path) -> Result<RunReport> {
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
        let whole = |c: &RunConfig| RunConfig {
            shard: None,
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
                format!("shard {s} again (also {})", other.display()),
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
    let config = RunConfig {
        shard: None,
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
    let summary = RunSummary {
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

/// The part of a result the summary needs (drops the contact map).
fn light(mut r: GraspResult) -> GraspResult {
    if let Some(f) = &mut r.figures {
        f.contact_vertices = None;
    }
    r
}

fn units() -> BTreeMap<String, String> {
    [
        ("max_depth_cm", "cm"),
        ("mean_depth_cm", "cm"),
        ("volume_cm3", "cm^3"),
        ("contact", "fraction of grasps with contact (5 mm)"),
        ("contact_2mm", "fraction of grasps with contact (2 mm)"),
        ("contact_area_frac", "fraction of hand surface area"),
        ("displacement_cm", "cm"),
        ("sim_success", "fraction of grasps held (< 2 cm)"),
        (
            "entropy",
            "nats: entropy of k-means (k = 20) cluster counts of canonical keypoints, per method",
        ),
        (
            "cluster_size_cm",
            "cm: mean distance to the k-means centre, per method",
        ),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect()
}

fn stale(out_dir: &Path) -> Error {
    Error::file(out_dir, "the results there do not match the grasp file (it changed since that run); use a new --out folder")
}

fn check_or_write_config(out_dir: &Path, config: &RunConfig) -> Result<()> {
    let path = out_dir.join(RUN_FILE);
    if path.exists() {
        let text = std::fs::read_to_string(&path).map_err(|e| Error::file(&path, e))?;
        let old: RunConfig = serde_json::from_str(&text).map_err(|e| {
            Error::file(
                &path,
                format!("unreadable run record ({e}); use a new --out folder"),
            )
        })?;
        if old.protocol == config.protocol && old.protocol_version != config.protocol_version {
            return Err(Error::file(
                out_dir,
                format!(
                    "holds results of protocol `{}` version {}, and this graspbench scores version {}; results of different protocol versions are never mixed: use a new --out folder",
                    old.protocol, old.protocol_version, config.protocol_version
                ),
            ));
        }
        if &old != config {
            return Err(Error::file(
                out_dir,
                format!(
                    "holds results of another run (protocol `{}`, objects `{}`, graspbench {}); use a new --out folder, or delete it to start over",
                    old.protocol, old.objects, old.version
                ),
            ));
        }
        return Ok(());
    }
    write_atomic(
        &path,
        &serde_json::to_vec_pretty(config).expect("config serialises"),
    )
}

/// Complete, readable lines of an earlier run; a torn last line is cut off.
fn recover(path: &Path) -> Result<Vec<GraspResult>> {
    let Ok(file) = File::open(path) else {
        return Ok(vec![]);
    };
    let mut reader = BufReader::new(file);
    let mut kept = vec![];
    let mut good_bytes = 0u64;
    let mut buf = String::new();
    loop {
        buf.clear();
        let n = reader
            .read_line(&mut buf)
            .map_err(|e| Error::file(path, e))?;
        if n == 0 || !buf.ends_with('\n') {
            break;
        }
        match serde_json::from_str::<GraspResult>(&buf) {
            Ok(r) => kept.push(r),
            Err(_) => break,
        }
        good_bytes += n as u64;
    }
    let file = OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(|e| Error::file(path, e))?;
    file.set_len(good_bytes).map_err(|e| Error::file(path, e))?;
    Ok(kept)
}

fn rewrite_csv(path: &Path, results: &[GraspResult]) -> Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(|e| Error::file(path, e))?;
    w.write_record(CSV_COLUMNS)
        .map_err(|e| Error::file(path, e))?;
    for r in results {
        w.write_record(csv_row(r))
            .map_err(|e| Error::file(path, e))?;
    }
    w.flush().map_err(|e| Error::file(path, e))
}

/// One pass over the grasp file: its SHA-256 (for the resume check) and its number of
/// non-blank lines (for the progress bar).
fn scan_grasp_file(path: &Path) -> Result<(String, usize)> {
    let f = File::open(path)
        .map_err(|e| Error::file(path, format!("cannot open the grasp file: {e}")))?;
    let mut reader = BufReader::new(f);
    let (mut h, mut n, mut line) = (Sha256::new(), 0, Vec::new());
    loop {
        line.clear();
        if reader
            .read_until(b'\n', &mut line)
            .map_err(|e| Error::file(path, e))?
            == 0
        {
            break;
        }
        h.update(&line);
        if !line.iter().all(u8::is_ascii_whitespace) {
            n += 1;
        }
    }
    Ok((hex(&h.finalize()), n))
}

/// Writes via a temporary file and a rename, so a reader never sees half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(|e| Error::file(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::file(path, e))
}
