//! Grasp generators: one [`GraspGenerator`] trait that every method implements (native
//! baselines, G-HOP), a [`Registry`] by name (as lm-evaluation-harness registers
//! models), and [`generate_file`], which runs a generator over an object set into a
//! grasp file.
//!
//! Every generated record carries its seed: the run's seed mixed with the object id and
//! the grasp's index, so one grasp can be regenerated alone, and results do not depend
//! on the order or number of threads.

use std::collections::BTreeSet;
use std::fs::OpenOptions;
use std::io::{BufRead, BufReader};
use std::path::Path;

use rayon::prelude::*;
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};
use crate::grasp::GraspRecord;
use crate::hand::mano::Side;
use crate::mesh::Mesh;
use crate::objects::{ObjectSet, ObjectSpec};
use crate::pipeline::Progress;

/// What every generator is asked.
#[derive(Clone, Debug)]
pub struct GenerateOptions {
    /// Grasps per object.
    pub n: usize,
    /// The run's seed; each grasp's own seed is derived from it ([`grasp_seed`]).
    pub seed: u64,
    /// `open` (default, no files) or `mano`.
    pub hand_model: String,
    /// Which hand the generated grasps use (their `hand.side`).
    pub side: Side,
    /// Worker threads (objects x grasps run in parallel).
    pub threads: usize,
}

impl Default for GenerateOptions {
    fn default() -> Self {
        Self {
            n: 1,
            seed: 0,
            hand_model: "open".into(),
            side: Side::Right,
            threads: 1,
        }
    }
}

/// One object as a generator sees it: its manifest entry and its mesh (metres).
pub struct Target<'a> {
    /// The object's manifest entry (id, source, ...).
    pub spec: &'a ObjectSpec,
    /// The object's mesh, in its own frame (m).
    pub mesh: &'a Mesh,
}

/// A method that makes grasps for an object.
pub trait GraspGenerator: Sync {
    /// The name `--method` selects and records carry as `method`.
    fn name(&self) -> &'static str;
    /// One line for `graspbench methods`.
    fn summary(&self) -> &'static str;
    /// What it needs beyond the object (weights, MANO files), or "nothing".
    fn needs(&self) -> &'static str;
    /// Per-object work shared by all its grasps (signed-distance fields, ...).
    fn prepare(&self, target: &Target) -> Result<Box<dyn Prepared + '_>>;
}

/// A generator readied for one object.
pub trait Prepared: Send + Sync {
    /// The `index`-th grasp with its own seed; the record's id, object, method and seed
    /// are set by the caller.
    fn grasp(&self, index: usize, seed: u64, opts: &GenerateOptions) -> Result<GraspRecord>;

    /// How many grasps [`Prepared::grasps`] takes at once (1: one at a time). A batch is
    /// a run of consecutive indices, so its makeup does not depend on the thread count.
    fn batch(&self) -> usize {
        1
    }

    /// Several grasps at once, `(index, seed)` each, in order (a generator that batches
    /// them on its device overrides this); one result per grasp.
    fn grasps(&self, batch: &[(usize, u64)], opts: &GenerateOptions) -> Vec<Result<GraspRecord>> {
        batch
            .iter()
            .map(|&(k, seed)| self.grasp(k, seed, opts))
            .collect()
    }
}

/// Generators by name.
#[derive(Default)]
pub struct Registry {
    generators: Vec<Box<dyn GraspGenerator>>,
}

impl Registry {
    /// Adds a generator; panics if one of the same name is already registered.
    pub fn register(&mut self, g: Box<dyn GraspGenerator>) {
        assert!(
            self.get(g.name()).is_none(),
            "generator `{}` registered twice",
            g.name()
        );
        self.generators.push(g);
    }

    /// The generator of a name, `None` when none is registered under it.
    pub fn get(&self, name: &str) -> Option<&dyn GraspGenerator> {
        self.generators
            .iter()
            .find(|g| g.name() == name)
            .map(|g| g.as_ref())
    }

    /// The generator of a name, or an error listing the registered ones.
    pub fn find(&self, name: &str) -> Result<&dyn GraspGenerator> {
        self.get(name).ok_or_else(|| {
            Error::input(format!(
                "unknown method `{name}`; registered: {} (`graspbench methods` describes them)",
                self.names().join(", ")
            ))
        })
    }

    /// The registered names, in registration order.
    pub fn names(&self) -> Vec<&'static str> {
        self.generators.iter().map(|g| g.name()).collect()
    }

    /// The registered generators, in registration order.
    pub fn iter(&self) -> impl Iterator<Item = &dyn GraspGenerator> {
        self.generators.iter().map(|g| g.as_ref())
    }
}

/// The seed of grasp `index` of `object` in a run seeded `seed`.
pub fn grasp_seed(seed: u64, object: &str, index: usize) -> u64 {
    let mut h = Sha256::new();
    h.update(seed.to_le_bytes());
    h.update(object.as_bytes());
    h.update((index as u64).to_le_bytes());
    u64::from_le_bytes(h.finalize()[..8].try_into().expect("8 bytes"))
}

/// What [`generate_file`] did.
#[derive(Debug, Default)]
pub struct GenerateReport {
    /// Grasp records appended to the file by this run.
    pub written: usize,
    /// Objects whose grasps were already in the file from an earlier run.
    pub kept_objects: usize,
    /// `(object id, why)` for objects or grasps that could not be generated.
    pub failures: Vec<(String, String)>,
}

/// Runs `generator` on every object of `objects`, `opts.n` grasps each, appending the
/// records to `out` (JSON Lines) one object at a time, flushed, so an interrupted run
/// keeps what it wrote; a rerun skips objects already complete in the file. A failing
/// object or grasp is reported and counted; the others go on.
pub fn generate_file(
    generator: &dyn GraspGenerator,
    objects: &ObjectSet,
    opts: &GenerateOptions,
    out: &Path,
    progress: &dyn Progress,
) -> Result<GenerateReport> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, e))?;
    }
    let _lock = crate::lock::lock_file(out)?;
    let progress_file = progress_path(out);
    cut_to_recorded_progress(out, &progress_file)?;
    let done = complete_objects(out, generator.name(), opts)?;
    let mut file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(out)
        .map_err(|e| Error::file(out, e))?;
    record_progress(&file, out, &progress_file)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.max(1))
        .build()
        .map_err(|e| Error::input(format!("cannot start {} threads: {e}", opts.threads)))?;
    let mut report = GenerateReport::default();
    let total = (objects.objects.len() * opts.n) as u64;
    let kept = objects
        .objects
        .iter()
        .filter(|o| done.contains(&o.id))
        .count();
    progress.start(total, (kept * opts.n) as u64);
    for spec in &objects.objects {
        if done.contains(&spec.id) {
            report.kept_objects += 1;
            continue;
        }
        let grasps = pool.install(|| object_grasps(generator, spec, opts));
        let grasps = match grasps {
            Ok(g) => g,
            Err(e) => {
                progress.warn(&format!("object `{}`: {e}", spec.id));
                report.failures.push((spec.id.clone(), e.to_string()));
                progress.advance(opts.n as u64);
                continue;
            }
        };
        let mut text = String::new();
        for (k, g) in grasps.into_iter().enumerate() {
            match g {
                Ok(rec) => {
                    text.push_str(&serde_json::to_string(&rec).expect("records serialise"));
                    text.push('\n');
                    report.written += 1;
                }
                Err(e) => {
                    let what = format!("{}/{}/{k:04}", spec.id, generator.name());
                    progress.warn(&format!("grasp `{what}`: {e}"));
                    report.failures.push((what, e.to_string()));
                }
            }
        }
        crate::fsutil::append_all(&mut file, out, text.as_bytes())?;
        record_progress(&file, out, &progress_file)?;
        progress.advance(opts.n as u64);
    }
    progress.finish();
    std::fs::remove_file(&progress_file).map_err(|e| Error::file(&progress_file, e))?;
    Ok(report)
}

/// `.NAME.progress` beside a grasp file being written: the length of its complete
/// objects' records. A killed run can leave part of an object's records (a write cut
/// short at a line break looks whole), so a rerun cuts the file back to that length
/// rather than guess from the lines; the file is removed when the run finishes.
fn progress_path(out: &Path) -> std::path::PathBuf {
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy())
        .unwrap_or_default();
    out.with_file_name(format!(".{name}.progress"))
}

const PROGRESS_SCHEMA: &str = "graspbench.generate-progress/v1";

fn record_progress(file: &std::fs::File, out: &Path, progress_file: &Path) -> Result<()> {
    let bytes = file.metadata().map_err(|e| Error::file(out, e))?.len();
    crate::fsutil::write_atomic(
        progress_file,
        serde_json::json!({ "schema": PROGRESS_SCHEMA, "bytes": bytes })
            .to_string()
            .as_bytes(),
    )
}

/// Cuts `out` to the length its progress file records, if a run was interrupted.
fn cut_to_recorded_progress(out: &Path, progress_file: &Path) -> Result<()> {
    let Ok(text) = std::fs::read_to_string(progress_file) else {
        return Ok(());
    };
    let unreadable = |why: &str| {
        Error::file(
            progress_file,
            format!("{why}; delete it and {} to start over", out.display()),
        )
    };
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|_| unreadable("not a progress record"))?;
    let bytes = match (v["schema"].as_str(), v["bytes"].as_u64()) {
        (Some(PROGRESS_SCHEMA), Some(b)) => b,
        _ => return Err(unreadable("not a progress record")),
    };
    let file = OpenOptions::new()
        .write(true)
        .open(out)
        .map_err(|e| Error::file(out, e))?;
    let len = file.metadata().map_err(|e| Error::file(out, e))?.len();
    if len < bytes {
        return Err(unreadable(&format!(
            "records {bytes} bytes of finished objects, but the grasp file has {len}"
        )));
    }
    file.set_len(bytes).map_err(|e| Error::file(out, e))
}

/// One object's grasps, in index order (batches of [`Prepared::batch`] consecutive
/// indices, computed in parallel).
fn object_grasps(
    generator: &dyn GraspGenerator,
    spec: &ObjectSpec,
    opts: &GenerateOptions,
) -> Result<Vec<Result<GraspRecord>>> {
    let mesh = spec.load()?;
    let prepared = generator.prepare(&Target { spec, mesh: &mesh })?;
    let seeds: Vec<(usize, u64)> = (0..opts.n)
        .map(|k| (k, grasp_seed(opts.seed, &spec.id, k)))
        .collect();
    let batches: Vec<Vec<Result<GraspRecord>>> = seeds
        .par_chunks(prepared.batch().max(1))
        .map(|batch| {
            let recs = prepared.grasps(batch, opts);
            assert_eq!(recs.len(), batch.len(), "one result per grasp of a batch");
            recs.into_iter()
                .zip(batch)
                .map(|(rec, &(k, seed))| {
                    let mut rec = rec?;
                    rec.schema = Some(crate::grasp::GRASP_SCHEMA.into());
                    rec.id = format!("{}/{}/{k:04}", spec.id, generator.name());
                    rec.object = spec.id.clone();
                    rec.method = generator.name().into();
                    rec.seed = Some(seed);
                    Ok(rec)
                })
                .collect()
        })
        .collect();
    Ok(batches.into_iter().flatten().collect())
}

/// Objects with all `n` grasps of `method` already in `path`; a torn last line (an
/// interrupted write) is cut off, and an object with some but not all of its grasps is
/// an error (the file was not written by this run's settings).
fn complete_objects(path: &Path, method: &str, opts: &GenerateOptions) -> Result<BTreeSet<String>> {
    let n = opts.n;
    let Ok(f) = std::fs::File::open(path) else {
        return Ok(BTreeSet::new());
    };
    let mut counts: std::collections::BTreeMap<String, usize> = Default::default();
    let mut good = 0u64;
    let mut reader = BufReader::new(f);
    let mut line = String::new();
    let mut lineno = 0;
    loop {
        line.clear();
        let k = reader
            .read_line(&mut line)
            .map_err(|e| Error::file(path, e))?;
        if k == 0 || !line.ends_with('\n') {
            break;
        }
        lineno += 1;
        let rec: GraspRecord = serde_json::from_str(&line).map_err(|e| {
            Error::line(
                path,
                lineno,
                format!("not a grasp record ({e}); use a new --out file"),
            )
        })?;
        if rec.method != method {
            return Err(Error::line(
                path,
                lineno,
                format!(
                    "holds grasps of method `{}`, not `{method}`; use a new --out file",
                    rec.method
                ),
            ));
        }
        // A rerun with another --seed must not keep the first run's grasps as its own.
        let index = rec
            .id
            .rsplit('/')
            .next()
            .and_then(|k| k.parse::<usize>().ok());
        let expected = index.map(|k| grasp_seed(opts.seed, &rec.object, k));
        if expected.is_none() || rec.seed != expected {
            return Err(Error::line(
                path,
                lineno,
                format!(
                    "grasp `{}` was not made with --seed {} (its seed is {}); rerun with the \
                     earlier run's --seed to finish it, or use a new --out file",
                    rec.id,
                    opts.seed,
                    rec.seed.map_or("missing".into(), |s| s.to_string())
                ),
            ));
        }
        *counts.entry(rec.object).or_default() += 1;
        good += k as u64;
    }
    std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .and_then(|f| f.set_len(good))
        .map_err(|e| Error::file(path, e))?;
    // Failed grasps leave an object short; it counts as done (its failures were
    // reported), unless more grasps were asked for than the file could hold.
    for (obj, c) in &counts {
        if *c > n {
            return Err(Error::file(
                path,
                format!("holds {c} grasps of `{obj}`, more than -n {n}; use a new --out file"),
            ));
        }
    }
    Ok(counts.into_keys().collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::HandSpec;
    use crate::pipeline::Quiet;

    /// Makes grasps in batches of 2, writing each batch's indices into its records; the
    /// grasp of index 3 fails.
    struct Batches;

    struct Ready;

    impl GraspGenerator for Batches {
        fn name(&self) -> &'static str {
            "batches"
        }
        fn summary(&self) -> &'static str {
            "test"
        }
        fn needs(&self) -> &'static str {
            "nothing"
        }
        fn prepare(&self, _: &Target) -> Result<Box<dyn Prepared + '_>> {
            Ok(Box::new(Ready))
        }
    }

    impl Prepared for Ready {
        fn grasp(&self, k: usize, s: u64, o: &GenerateOptions) -> Result<GraspRecord> {
            self.grasps(&[(k, s)], o).pop().unwrap()
        }
        fn batch(&self) -> usize {
            2
        }
        fn grasps(&self, b: &[(usize, u64)], _: &GenerateOptions) -> Vec<Result<GraspRecord>> {
            let members: Vec<usize> = b.iter().map(|&(k, _)| k).collect();
            b.iter()
                .map(|&(k, seed)| {
                    if k == 3 {
                        return Err(Error::input("index 3 fails"));
                    }
                    Ok(GraspRecord {
                        seed: Some(seed),
                        score: Some(k as f64),
                        meta: Some(serde_json::json!({ "batch": members })),
                        ..GraspRecord::generated(HandSpec::default())
                    })
                })
                .collect()
        }
    }

    /// Batches are runs of consecutive indices whatever the thread count; records come
    /// out in index order with the seeds of their indices; a failed grasp fails alone.
    #[test]
    fn batches_are_consecutive_indices_in_order() {
        let dir = tempfile::tempdir().unwrap();
        let objects = ObjectSet::from_meshes(
            "one",
            vec![("box".into(), crate::primitives::cuboid([0.05; 3]))],
        )
        .unwrap();
        let mut texts = Vec::new();
        for threads in [1, 3] {
            let out = dir.path().join(format!("{threads}.jsonl"));
            let opts = GenerateOptions {
                n: 5,
                threads,
                ..GenerateOptions::default()
            };
            let rep = generate_file(&Batches, &objects, &opts, &out, &Quiet).unwrap();
            assert_eq!((rep.written, rep.failures.len()), (4, 1));
            assert_eq!(rep.failures[0].0, "box/batches/0003");
            let text = std::fs::read_to_string(&out).unwrap();
            let recs: Vec<GraspRecord> = text
                .lines()
                .map(|l| serde_json::from_str(l).unwrap())
                .collect();
            let got: Vec<(f64, serde_json::Value)> = recs
                .iter()
                .map(|r| (r.score.unwrap(), r.meta.clone().unwrap()["batch"].clone()))
                .collect();
            let want = [
                (0, vec![0, 1]),
                (1, vec![0, 1]),
                (2, vec![2, 3]),
                (4, vec![4]),
            ];
            for ((s, b), (k, members)) in got.iter().zip(&want) {
                assert_eq!((*s, b), (*k as f64, &serde_json::json!(members)));
            }
            for r in &recs {
                let k = r.score.unwrap() as usize;
                assert_eq!(r.seed, Some(grasp_seed(0, "box", k)));
                assert_eq!(r.id, format!("box/batches/{k:04}"));
            }
            texts.push(text);
        }
        assert_eq!(texts[0], texts[1]);
    }
}
