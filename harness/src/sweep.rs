//! Sweeps: every cell of methods x object sets x protocols x seeds, each scored with
//! [`pipeline::run`] into its own folder, skipped when its inputs have not changed.
//!
//! A cell's folder is `OUT/<method>/<objects>/<protocol>/seed-<s>/` (a shard's is its
//! `shard-K-of-N/` subfolder). It holds the pipeline's files and `cell.json`, whose `hash`
//! is the SHA-256 of the cell's inputs ([`CellInputs`]): the grasp file's bytes, the
//! object set (built-in name, or the manifest's and every mesh's bytes), the protocol,
//! the evaluation options, the seed, the shard and the graspbench version. A cell whose
//! stored hash matches and whose `summary.json` exists is up to date; one whose hash
//! differs is cleared and scored again. The config format is in `docs/sweeps.md`.

use std::cell::OnceCell;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};
use crate::evaluate::{Axis, EvalOptions};
use crate::fsutil::{hex, sha256_file};
use crate::objects::{MeshSource, ObjectSet};
use crate::pipeline::{self, Progress, RunOptions, RunReport, RunSummary, Shard, SUMMARY_FILE};
use crate::protocol::{self, Protocol};

/// The record each cell folder keeps of its inputs.
pub const CELL_FILE: &str = "cell.json";
/// `cell.json`'s `schema` value.
pub const CELL_SCHEMA: &str = "graspbench.sweep-cell/v1";
/// Written at the top of the results tree by an unsharded sweep.
pub const LEADERBOARD_FILE: &str = "leaderboard.md";
/// The results tree when the config names none (relative to the config file).
pub const DEFAULT_OUT: &str = "sweep-results";

/// Where a value stands in the config file, for messages: `file:line: `key`: ...`.
#[derive(Clone, Debug)]
pub struct Origin {
    /// 1-based line in the config file.
    pub line: usize,
    /// The key's path, e.g. `methods[1].grasps`.
    pub key: String,
}

/// One `[[methods]]` table: a method and the grasp file that holds its grasps.
#[derive(Clone, Debug)]
pub struct MethodSpec {
    /// The method's name: its folder in the results tree and its leaderboard row.
    pub name: String,
    /// The grasp file, resolved against the config file's folder.
    pub grasps: PathBuf,
    /// Where `grasps` is in the config, for a message when the file cannot be read.
    pub origin: Origin,
}

/// One `[[objects]]` table: an object set and the protocols and seeds it is run under.
#[derive(Clone, Debug)]
pub struct ObjectsSpec {
    /// The set's name: its folder in the results tree.
    pub name: String,
    /// `builtin:NAME`, or a manifest path resolved against the config file's folder.
    pub source: String,
    /// Its own `protocols`, else the top-level ones; never empty, no repeats.
    pub protocols: Vec<&'static Protocol>,
    /// Its own `seeds`, else the top-level ones, else `[0]`; no repeats.
    pub seeds: Vec<u64>,
    /// Where `source` is in the config, for a message when the set cannot be read.
    pub origin: Origin,
}

/// A parsed and checked sweep config.
#[derive(Clone, Debug)]
pub struct SweepConfig {
    /// The config file: messages name it, and its paths are relative to its folder.
    pub path: PathBuf,
    /// The results tree named by the config (or [`DEFAULT_OUT`]), resolved.
    pub out: PathBuf,
    /// The methods, in config order, with distinct names.
    pub methods: Vec<MethodSpec>,
    /// The object sets, in config order, with distinct names.
    pub objects: Vec<ObjectsSpec>,
    /// `[eval]`: the options every cell is scored with (`mano_dir` defaults to
    /// `$GRASPBENCH_MANO_DIR`).
    pub eval: EvalOptions,
}

/// One cell: indices into the config's methods and object sets.
#[derive(Clone, Copy, Debug)]
pub struct Cell {
    /// Index into [`SweepConfig::methods`].
    pub method: usize,
    /// Index into [`SweepConfig::objects`].
    pub objects: usize,
    /// The protocol it is scored under.
    pub protocol: &'static Protocol,
    /// The seed (recorded only, for now: grasp files are fixed inputs).
    pub seed: u64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    out: Option<toml::Spanned<String>>,
    #[serde(default)]
    protocols: Option<toml::Spanned<Vec<toml::Spanned<String>>>>,
    #[serde(default)]
    seeds: Option<toml::Spanned<Vec<toml::Spanned<u64>>>>,
    #[serde(default)]
    methods: Vec<toml::Spanned<RawMethod>>,
    #[serde(default)]
    objects: Vec<toml::Spanned<RawObjects>>,
    #[serde(default)]
    eval: RawEval,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMethod {
    name: toml::Spanned<String>,
    grasps: toml::Spanned<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObjects {
    name: toml::Spanned<String>,
    source: toml::Spanned<String>,
    protocols: Option<toml::Spanned<Vec<toml::Spanned<String>>>>,
    seeds: Option<toml::Spanned<Vec<toml::Spanned<u64>>>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawEval {
    no_sim: Option<bool>,
    engine: Option<toml::Spanned<String>>,
    hand_model: Option<toml::Spanned<String>>,
    gravity_axis: Option<toml::Spanned<String>>,
    mano_dir: Option<toml::Spanned<String>>,
}

/// 1-based line of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// A sweep config's text being read: errors name its file, line and key; relative
/// paths are resolved from its folder.
struct ConfigText<'a> {
    path: &'a Path,
    text: &'a str,
    base: PathBuf,
}

type Spanned<T> = toml::Spanned<T>;

impl ConfigText<'_> {
    /// An error at a span of the text, naming its key.
    fn at(&self, span: Range<usize>, key: &str, message: String) -> Error {
        Error::line(
            self.path,
            line_of(self.text, span.start),
            format!("`{key}`: {message}"),
        )
    }

    /// TOML's own error, at its line and naming the offending text when it is short.
    fn toml_error(&self, e: &toml::de::Error) -> Error {
        let message = e.message().trim().to_string();
        match e.span() {
            Some(span) => {
                let key = self.text[span.clone()].trim();
                let key = if key.is_empty() || key.contains('\n') || key.len() > 60 {
                    String::new()
                } else {
                    format!("`{key}`: ")
                };
                Error::line(
                    self.path,
                    line_of(self.text, span.start),
                    format!("{key}{message}"),
                )
            }
            None => Error::file(self.path, message),
        }
    }

    /// A path from the config, relative to its folder.
    fn resolve(&self, p: &str) -> PathBuf {
        if p.is_empty() {
            self.base.clone()
        } else {
            self.base.join(p)
        }
    }

    fn protocols(
        &self,
        list: &Spanned<Vec<Spanned<String>>>,
        key: &str,
    ) -> Result<Vec<&'static Protocol>> {
        if list.get_ref().is_empty() {
            return Err(self.at(list.span(), key, "lists no protocol".into()));
        }
        let mut out: Vec<&'static Protocol> = vec![];
        for (i, p) in list.get_ref().iter().enumerate() {
            let key = format!("{key}[{i}]");
            let proto = protocol::by_name(p.get_ref())
                .map_err(|e| self.at(p.span(), &key, e.to_string()))?;
            if out.iter().any(|q| q.name == proto.name) {
                return Err(self.at(
                    p.span(),
                    &key,
                    format!("protocol `{}` is listed twice", proto.name),
                ));
            }
            out.push(proto);
        }
        Ok(out)
    }

    fn seeds(&self, list: &Spanned<Vec<Spanned<u64>>>, key: &str) -> Result<Vec<u64>> {
        if list.get_ref().is_empty() {
            return Err(self.at(
                list.span(),
                key,
                "lists no seed (leave `seeds` out for seed 0)".into(),
            ));
        }
        let mut out = vec![];
        for (i, s) in list.get_ref().iter().enumerate() {
            if out.contains(s.get_ref()) {
                return Err(self.at(
                    s.span(),
                    &format!("{key}[{i}]"),
                    format!("seed {} is listed twice", s.get_ref()),
                ));
            }
            out.push(*s.get_ref());
        }
        Ok(out)
    }

    fn methods(&self, raw_methods: &[Spanned<RawMethod>]) -> Result<Vec<MethodSpec>> {
        if raw_methods.is_empty() {
            return Err(Error::file(
                self.path,
                "`methods`: no `[[methods]]` table (each names a grasp file)",
            ));
        }
        let mut methods: Vec<MethodSpec> = vec![];
        for (i, m) in raw_methods.iter().enumerate() {
            let m = m.get_ref();
            let key = format!("methods[{i}].name");
            check_name(m.name.get_ref()).map_err(|e| self.at(m.name.span(), &key, e))?;
            if methods.iter().any(|o| &o.name == m.name.get_ref()) {
                return Err(self.at(
                    m.name.span(),
                    &key,
                    format!("method `{}` is listed twice", m.name.get_ref()),
                ));
            }
            if m.grasps.get_ref().is_empty() {
                return Err(self.at(
                    m.grasps.span(),
                    &format!("methods[{i}].grasps"),
                    "empty path".into(),
                ));
            }
            methods.push(MethodSpec {
                name: m.name.get_ref().clone(),
                grasps: self.resolve(m.grasps.get_ref()),
                origin: Origin {
                    line: line_of(self.text, m.grasps.span().start),
                    key: format!("methods[{i}].grasps"),
                },
            });
        }
        Ok(methods)
    }

    fn objects(
        &self,
        raw_objects: &[Spanned<RawObjects>],
        default_protocols: Option<Vec<&'static Protocol>>,
        default_seeds: Option<Vec<u64>>,
    ) -> Result<Vec<ObjectsSpec>> {
        if raw_objects.is_empty() {
            return Err(Error::file(
                self.path,
                "`objects`: no `[[objects]]` table (each names an object set)",
            ));
        }
        let mut objects: Vec<ObjectsSpec> = vec![];
        for (i, o) in raw_objects.iter().enumerate() {
            let span = o.span();
            let o = o.get_ref();
            let key = format!("objects[{i}].name");
            check_name(o.name.get_ref()).map_err(|e| self.at(o.name.span(), &key, e))?;
            if objects.iter().any(|p| &p.name == o.name.get_ref()) {
                return Err(self.at(
                    o.name.span(),
                    &key,
                    format!("object set `{}` is listed twice", o.name.get_ref()),
                ));
            }
            let source = o.source.get_ref();
            let source = if source.starts_with("builtin:") {
                // Checked here: a built-in name cannot get better by waiting.
                ObjectSet::open(source).map_err(|e| {
                    self.at(
                        o.source.span(),
                        &format!("objects[{i}].source"),
                        e.to_string(),
                    )
                })?;
                source.clone()
            } else if source.is_empty() {
                return Err(self.at(
                    o.source.span(),
                    &format!("objects[{i}].source"),
                    "empty path".into(),
                ));
            } else {
                self.resolve(source).display().to_string()
            };
            let protocols = match &o.protocols {
                Some(l) => self.protocols(l, &format!("objects[{i}].protocols"))?,
                None => default_protocols.clone().ok_or_else(|| {
                    self.at(
                        span.clone(),
                        &format!("objects[{i}]"),
                        "no `protocols`, here or at the top of the file".into(),
                    )
                })?,
            };
            let seeds = match &o.seeds {
                Some(l) => self.seeds(l, &format!("objects[{i}].seeds"))?,
                None => default_seeds.clone().unwrap_or_else(|| vec![0]),
            };
            objects.push(ObjectsSpec {
                name: o.name.get_ref().clone(),
                source,
                protocols,
                seeds,
                origin: Origin {
                    line: line_of(self.text, o.source.span().start),
                    key: format!("objects[{i}].source"),
                },
            });
        }
        Ok(objects)
    }

    fn eval(&self, raw_eval: &RawEval) -> Result<EvalOptions> {
        let mut eval = EvalOptions {
            simulate: !raw_eval.no_sim.unwrap_or(false),
            ..EvalOptions::default()
        };
        if let Some(g) = &raw_eval.gravity_axis {
            eval.gravity_axis = Axis::parse(g.get_ref())
                .map_err(|e| self.at(g.span(), "eval.gravity_axis", e.to_string()))?;
        }
        if let Some(e) = &raw_eval.engine {
            eval.engine = sim::engine_named(e.get_ref())
                .map_err(|err| self.at(e.span(), "eval.engine", err.to_string()))?;
        }
        if let Some(h) = &raw_eval.hand_model {
            crate::hand::hand_model(h.get_ref())
                .map_err(|e| self.at(h.span(), "eval.hand_model", e.to_string()))?;
            eval.hand_model = Some(h.get_ref().clone());
        }
        eval.mano_dir = match &raw_eval.mano_dir {
            Some(d) => Some(self.resolve(d.get_ref())),
            None => std::env::var_os("GRASPBENCH_MANO_DIR").map(PathBuf::from),
        };
        Ok(eval)
    }
}

/// Names become folder names: letters, digits, `.`, `_`, `-`, not starting with `.`.
fn check_name(name: &str) -> std::result::Result<(), String> {
    let ok = !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'));
    if ok {
        Ok(())
    } else {
        Err(format!(
            "name `{name}` must be letters, digits, `.`, `_` or `-` (not starting with `.`): it names a folder"
        ))
    }
}

impl SweepConfig {
    /// Reads and checks a sweep config; every error names the file, the line and the key.
    pub fn load(path: &Path) -> Result<SweepConfig> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::file(path, format!("cannot read the sweep config: {e}")))?;
        let c = ConfigText {
            path,
            text: &text,
            base: path.parent().unwrap_or(Path::new("")).to_path_buf(),
        };
        let raw: RawConfig = toml::from_str(&text).map_err(|e| c.toml_error(&e))?;
        let default_protocols = raw
            .protocols
            .as_ref()
            .map(|l| c.protocols(l, "protocols"))
            .transpose()?;
        let default_seeds = raw
            .seeds
            .as_ref()
            .map(|l| c.seeds(l, "seeds"))
            .transpose()?;
        let methods = c.methods(&raw.methods)?;
        let objects = c.objects(&raw.objects, default_protocols, default_seeds)?;
        let eval = c.eval(&raw.eval)?;
        let out = match &raw.out {
            Some(o) if o.get_ref().is_empty() => {
                return Err(c.at(o.span(), "out", "empty path".into()))
            }
            Some(o) => c.resolve(o.get_ref()),
            None => c.resolve(DEFAULT_OUT),
        };
        Ok(SweepConfig {
            path: path.to_path_buf(),
            out,
            methods,
            objects,
            eval,
        })
    }

    /// Every cell, methods outermost, then object sets, protocols and seeds in config order.
    pub fn cells(&self) -> Vec<Cell> {
        let mut cells = vec![];
        for method in 0..self.methods.len() {
            for (objects, o) in self.objects.iter().enumerate() {
                for &protocol in &o.protocols {
                    for &seed in &o.seeds {
                        cells.push(Cell {
                            method,
                            objects,
                            protocol,
                            seed,
                        });
                    }
                }
            }
        }
        cells
    }

    /// `method/objects/protocol/seed-s`, the cell's folder under the results tree.
    pub fn cell_name(&self, cell: &Cell) -> String {
        format!(
            "{}/{}/{}/seed-{}",
            self.methods[cell.method].name,
            self.objects[cell.objects].name,
            cell.protocol.name,
            cell.seed
        )
    }

    /// The folder of a cell, or of one shard of it.
    pub fn cell_dir(&self, out: &Path, cell: &Cell, shard: Option<Shard>) -> PathBuf {
        let dir = out
            .join(&self.methods[cell.method].name)
            .join(&self.objects[cell.objects].name)
            .join(cell.protocol.name)
            .join(format!("seed-{}", cell.seed));
        match shard {
            Some(s) => dir.join(shard_folder(s)),
            None => dir,
        }
    }

    fn at(&self, origin: &Origin, message: impl std::fmt::Display) -> Error {
        Error::line(
            &self.path,
            origin.line,
            format!("`{}`: {message}", origin.key),
        )
    }
}

/// `shard-K-of-N`.
pub fn shard_folder(s: Shard) -> String {
    format!("shard-{}-of-{}", s.index, s.count)
}

fn parse_shard_folder(name: &str) -> Option<Shard> {
    let rest = name.strip_prefix("shard-")?;
    let (k, n) = rest.split_once("-of-")?;
    let (index, count) = (k.parse().ok()?, n.parse().ok()?);
    (index >= 1 && index <= count).then_some(Shard { index, count })
}

/// What a cell's result depends on; `cell.json`'s `hash` is the SHA-256 of its JSON.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CellInputs {
    /// The graspbench version.
    pub version: String,
    /// SHA-256 (hex) of the grasp file's bytes.
    pub grasps_sha256: String,
    /// `{"builtin": "builtin:NAME"}`, or `{"manifest_sha256", "meshes"}` with each object's
    /// id, scale and mesh SHA-256 (`null` for a missing mesh).
    pub objects: serde_json::Value,
    /// The protocol's name.
    pub protocol: String,
    /// The evaluation options: `simulate`, `engine`, `gravity_axis`, `hand_model`, `mano_dir` and
    /// the protocol's `decomposition`.
    pub eval: serde_json::Value,
    /// The cell's seed.
    pub seed: u64,
    /// `K/N` for one share of the grasps.
    pub shard: Option<String>,
}

impl CellInputs {
    /// SHA-256 (hex) of these inputs' compact JSON: `cell.json`'s `hash`.
    pub fn hash(&self) -> String {
        hex(&Sha256::digest(
            serde_json::to_vec(self).expect("inputs serialise"),
        ))
    }
}

/// `cell.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CellRecord {
    /// `graspbench.sweep-cell/v1` ([`CELL_SCHEMA`]).
    pub schema: String,
    /// The method's name.
    pub method: String,
    /// The object set's name.
    pub objects: String,
    /// The protocol's name.
    pub protocol: String,
    /// The cell's seed.
    pub seed: u64,
    /// [`CellInputs::hash`] of `inputs`; the cell is redone when it changes.
    pub hash: String,
    /// False while the cell is being scored: a rerun with the same hash resumes it.
    pub complete: bool,
    /// The inputs the hash was taken of, so that a change can be traced.
    pub inputs: CellInputs,
}

/// How a cell ended.
#[derive(Debug)]
pub enum CellOutcome {
    /// Nothing done: the stored hash matches and the summary is there.
    UpToDate(Box<RunSummary>),
    /// Scored (or resumed, see `n_resumed`).
    Ran(RunReport),
    /// Joined from a complete set of `shard-K-of-N/` folders of the same inputs.
    Merged(RunReport),
}

impl CellOutcome {
    /// The cell's summary, whichever way it was obtained.
    pub fn summary(&self) -> &RunSummary {
        match self {
            CellOutcome::UpToDate(s) => s,
            CellOutcome::Ran(r) | CellOutcome::Merged(r) => &r.summary,
        }
    }
}

/// A sweep in progress: the config, and its inputs hashed once each.
pub struct Sweep {
    /// The checked config.
    pub config: SweepConfig,
    grasps: Vec<OnceCell<std::result::Result<String, String>>>,
    objects: Vec<OnceCell<std::result::Result<(ObjectSet, serde_json::Value), String>>>,
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Option<T> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// Reads a results folder's `summary.json`.
pub fn read_summary(dir: &Path) -> Result<RunSummary> {
    let p = dir.join(SUMMARY_FILE);
    let text = std::fs::read_to_string(&p).map_err(|e| Error::file(&p, e))?;
    serde_json::from_str(&text).map_err(|e| Error::file(&p, format!("unreadable summary: {e}")))
}

impl Sweep {
    /// Starts a sweep; nothing is read or hashed until a cell needs it.
    pub fn new(config: SweepConfig) -> Sweep {
        Sweep {
            grasps: config.methods.iter().map(|_| OnceCell::new()).collect(),
            objects: config.objects.iter().map(|_| OnceCell::new()).collect(),
            config,
        }
    }

    fn grasps_sha256(&self, method: usize) -> Result<String> {
        let m = &self.config.methods[method];
        self.grasps[method]
            .get_or_init(|| {
                sha256_file(&m.grasps).map_err(|e| {
                    self.config
                        .at(
                            &m.origin,
                            format!(
                                "cannot read the grasp file {}: {e}; a sweep scores grasp files (relative to its config): \
                                 write this one first (`graspbench generate` or `graspbench import`) or fix the path",
                                m.grasps.display()
                            ),
                        )
                        .to_string()
                })
            })
            .clone()
            .map_err(Error::input)
    }

    /// The object set and what of it goes into the hash: the built-in name, or the
    /// manifest's bytes and each mesh's (`null` for a mesh that is missing: its grasps
    /// fail, and adding it later reruns the cell).
    fn object_set(&self, index: usize) -> Result<&(ObjectSet, serde_json::Value)> {
        let o = &self.config.objects[index];
        self.objects[index]
            .get_or_init(|| {
                let fail = |m: String| self.config.at(&o.origin, m).to_string();
                let set = ObjectSet::open(&o.source).map_err(|e| fail(e.to_string()))?;
                if o.source.starts_with("builtin:") {
                    return Ok((set, serde_json::json!({ "builtin": o.source })));
                }
                let manifest = sha256_file(Path::new(&o.source))
                    .map_err(|e| fail(format!("cannot read {}: {e}", o.source)))?;
                let meshes: Vec<serde_json::Value> = set
                    .objects
                    .iter()
                    .map(|spec| match &spec.source {
                        MeshSource::File { path, scale } => serde_json::json!({
                            "id": spec.id,
                            "scale": scale,
                            "sha256": sha256_file(path).ok(),
                        }),
                        _ => serde_json::json!({ "id": spec.id }),
                    })
                    .collect();
                Ok((
                    set,
                    serde_json::json!({ "manifest_sha256": manifest, "meshes": meshes }),
                ))
            })
            .as_ref()
            .map_err(|e| Error::input(e.clone()))
    }

    /// The inputs of a cell (or of one shard of it).
    pub fn inputs(&self, cell: &Cell, shard: Option<Shard>) -> Result<CellInputs> {
        let grasps_sha256 = self.grasps_sha256(cell.method)?;
        let (_, objects) = self.object_set(cell.objects)?;
        let e = &self.config.eval;
        Ok(CellInputs {
            version: crate::VERSION.into(),
            grasps_sha256,
            objects: objects.clone(),
            protocol: cell.protocol.name.into(),
            eval: serde_json::json!({
                "simulate": e.simulate,
                "engine": e.engine.label(),
                "gravity_axis": e.gravity_axis.name(),
                "hand_model": e.hand_model,
                "mano_dir": e.mano_dir,
                "decomposition": e.decomposition_for(cell.protocol),
            }),
            seed: cell.seed,
            shard: shard.map(|s| s.to_string()),
        })
    }

    /// Scores one cell into `out` (or skips it, or merges its finished shards).
    /// `run.shard` picks one share of the grasps, into the cell's `shard-K-of-N/`.
    /// `force` scores it again even when up to date.
    pub fn run_cell(
        &self,
        out: &Path,
        cell: &Cell,
        run: &RunOptions,
        force: bool,
        progress: &dyn Progress,
    ) -> Result<CellOutcome> {
        let inputs = self.inputs(cell, run.shard)?;
        let hash = inputs.hash();
        let dir = self.config.cell_dir(out, cell, run.shard);
        // The sweep holds `out` (or its shard): a temporary here is a killed run's, and
        // one left by a kill while `cell.json` was first written would otherwise make
        // the folder look like someone else's files.
        crate::fsutil::remove_stale_temporaries(&dir, |_| true)?;
        let cell_file = dir.join(CELL_FILE);
        let stored: Option<CellRecord> = read_json(&cell_file);
        let same = stored.as_ref().is_some_and(|s| s.hash == hash);
        if same && !force && stored.as_ref().is_some_and(|s| s.complete) {
            if let Ok(summary) = read_summary(&dir) {
                return Ok(CellOutcome::UpToDate(Box::new(summary)));
            }
        }
        if !same || force {
            clear(&dir, stored.is_some(), run.shard.is_none())?;
        }
        let mut record = CellRecord {
            schema: CELL_SCHEMA.into(),
            method: self.config.methods[cell.method].name.clone(),
            objects: self.config.objects[cell.objects].name.clone(),
            protocol: cell.protocol.name.into(),
            seed: cell.seed,
            hash,
            complete: false,
            inputs,
        };
        std::fs::create_dir_all(&dir)
            .map_err(|e| Error::file(&dir, format!("cannot create the cell folder: {e}")))?;
        write_record(&cell_file, &record)?;

        let outcome = match self.finished_shards(&dir, cell, run.shard)? {
            Some(shards) => CellOutcome::Merged(pipeline::merge(&shards, &dir, false)?),
            None => {
                let (objects, _) = self.object_set(cell.objects)?;
                CellOutcome::Ran(pipeline::run(
                    objects,
                    &self.config.methods[cell.method].grasps,
                    &dir,
                    cell.protocol,
                    self.config.eval.clone(),
                    run,
                    progress,
                )?)
            }
        };
        record.complete = true;
        write_record(&cell_file, &record)?;
        Ok(outcome)
    }

    /// For an unsharded cell: a complete set of finished shard folders (1..N of one N)
    /// whose inputs are this cell's, if there is one.
    fn finished_shards(
        &self,
        dir: &Path,
        cell: &Cell,
        shard: Option<Shard>,
    ) -> Result<Option<Vec<PathBuf>>> {
        if shard.is_some() {
            return Ok(None);
        }
        let Ok(entries) = std::fs::read_dir(dir) else {
            return Ok(None);
        };
        let mut by_count: BTreeMap<u32, BTreeMap<u32, PathBuf>> = BTreeMap::new();
        for e in entries.flatten() {
            let name = e.file_name();
            let Some(s) = name.to_str().and_then(parse_shard_folder) else {
                continue;
            };
            let path = e.path();
            let finished = read_json::<CellRecord>(&path.join(CELL_FILE)).is_some_and(|r| {
                r.complete
                    && r.hash
                        == self
                            .inputs(cell, Some(s))
                            .map(|i| i.hash())
                            .unwrap_or_default()
            }) && path.join(SUMMARY_FILE).exists();
            if finished {
                by_count.entry(s.count).or_default().insert(s.index, path);
            }
        }
        Ok(by_count
            .into_iter()
            .find(|(n, shards)| shards.len() == *n as usize)
            .map(|(_, shards)| shards.into_values().collect()))
    }
}

fn write_record(path: &Path, record: &CellRecord) -> Result<()> {
    crate::fsutil::write_atomic(
        path,
        &serde_json::to_vec_pretty(record).expect("record serialises"),
    )
}

/// Empties a cell folder before it is scored again. An unsharded cell keeps its
/// `shard-K-of-N/` subfolders (each checks its own hash). A folder with files but no
/// `cell.json` was not written by a sweep and is left alone.
fn clear(dir: &Path, ours: bool, keep_shards: bool) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    let entries: Vec<_> = entries
        .flatten()
        .filter(|e| {
            !(keep_shards
                && e.file_name()
                    .to_str()
                    .and_then(parse_shard_folder)
                    .is_some())
        })
        .collect();
    if entries.is_empty() {
        return Ok(());
    }
    if !ours {
        return Err(Error::file(
            dir,
            format!("holds files but no {CELL_FILE}, so not a sweep's results; move them away or delete them"),
        ));
    }
    for e in entries {
        let p = e.path();
        let r = if e.file_type().is_ok_and(|t| t.is_dir()) {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        r.map_err(|e| Error::file(&p, format!("cannot clear the stale cell: {e}")))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<SweepConfig> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sweep.toml");
        std::fs::write(&path, text).unwrap();
        SweepConfig::load(&path)
    }

    const GOOD: &str = r#"
out = "res"
[[methods]]
name = "a"
grasps = "a.jsonl"
[[methods]]
name = "b"
grasps = "b.jsonl"
[[objects]]
name = "prim"
source = "builtin:primitives"
protocols = ["strict", "grasptta"]
seeds = [0, 1]
[eval]
no_sim = true
"#;

    #[test]
    fn cells_are_the_product() {
        let c = load(GOOD).unwrap();
        let cells = c.cells();
        assert_eq!(cells.len(), 2 * 2 * 2);
        assert_eq!(c.cell_name(&cells[0]), "a/prim/strict/seed-0");
        assert_eq!(c.cell_name(&cells[7]), "b/prim/grasptta/seed-1");
        assert!(!c.eval.simulate);
        assert!(c.out.ends_with("res"));
    }

    #[test]
    fn the_engine_is_read_and_checked() {
        let c = load(&GOOD.replace("no_sim = true", "engine = \"rapier\"")).unwrap();
        assert_eq!(c.eval.engine.name(), "rapier3d");
        let e = load(&GOOD.replace("no_sim = true", "engine = \"bullet\""))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("sweep.toml:15:")
                && e.contains("`eval.engine`")
                && e.contains("unknown physics engine `bullet`; choose one of: rapier, mujoco"),
            "{e}"
        );
    }

    #[test]
    fn errors_name_line_and_key() {
        let e = load(&GOOD.replace("\"grasptta\"", "\"nope\""))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("sweep.toml:12:")
                && e.contains("`objects[0].protocols[1]`")
                && e.contains("unknown protocol `nope`"),
            "{e}"
        );
        let e = load(&GOOD.replace("no_sim", "nosim"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("sweep.toml:15:") && e.contains("nosim"), "{e}");
        let e = load(&GOOD.replace("name = \"b\"", "name = \"a\""))
            .unwrap_err()
            .to_string();
        assert!(e.contains(":7:") && e.contains("`methods[1].name`"), "{e}");
        let e = load(&GOOD.replace("name = \"prim\"", "name = \"../x\""))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`objects[0].name`"), "{e}");
    }

    #[test]
    fn top_level_protocols_and_default_seed() {
        let text = "protocols = [\"grasptta\"]\n[[methods]]\nname = \"a\"\ngrasps = \"a.jsonl\"\n[[objects]]\nname = \"p\"\nsource = \"builtin:primitives\"\n";
        let c = load(text).unwrap();
        assert_eq!(c.objects[0].protocols[0].name, "grasptta");
        assert_eq!(c.objects[0].seeds, vec![0]);
        assert!(c.out.ends_with(DEFAULT_OUT));
        let e = load(&text.replace("protocols = [\"grasptta\"]\n", ""))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`objects[0]`") && e.contains("no `protocols`"),
            "{e}"
        );
    }

    #[test]
    fn shard_folders_round_trip() {
        let s = Shard { index: 2, count: 8 };
        assert_eq!(parse_shard_folder(&shard_folder(s)), Some(s));
        assert_eq!(parse_shard_folder("shard-9-of-8"), None);
    }
}
