//! Tables of results in several formats, hyperfine-style: one [`Table`] model built
//! from summaries, one [`Exporter`] per format, each in its own module.

mod csv;
mod json;
mod latex;
mod markdown;

use std::collections::BTreeSet;

use anyhow::{bail, Result};
use harness::pipeline::RunSummary;
use harness::summary::Stats;
use serde::Serialize;

use crate::load::Results;
use harness::figures::{Better, Figure, FIGURES};

pub use self::csv::Csv;
pub use self::json::Json;
pub use self::latex::Latex;
pub use self::markdown::Markdown;

/// One protocol's table: a row per (object set, method), a cell per figure.
#[derive(Clone, Debug, Serialize)]
pub struct Table {
    pub protocol: String,
    /// The protocol's version: runs of different versions get different tables, so
    /// numbers of two definitions never share one.
    pub protocol_version: u64,
    /// The drop tests' engine and its version; `None` when the runs simulated nothing.
    /// Runs of different engines get different tables.
    pub engine: Option<String>,
    /// graspbench versions that produced the rows (one, unless results are mixed).
    pub versions: Vec<String>,
    #[serde(serialize_with = "column_keys")]
    pub columns: Vec<&'static Figure>,
    pub rows: Vec<Row>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub object_set: String,
    pub method: String,
    /// Grasps scored.
    pub n: usize,
    /// Grasps that could not be scored.
    pub n_failed: usize,
    /// One per column; `None` where the run has no such figure.
    pub cells: Vec<Option<Stats>>,
    /// Per column: the best mean of its object set (only when the set has two or more rows).
    pub best: Vec<bool>,
}

fn column_keys<S: serde::Serializer>(c: &[&'static Figure], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(c.iter().map(|c| c.key))
}

impl Table {
    /// The caption every format prints: protocol, statistic, version.
    pub fn caption(&self) -> String {
        let diversity = if self.columns.iter().any(|c| c.key == "entropy") {
            " (entropy and cluster size: of all the method's grasps)"
        } else {
            ""
        };
        format!(
            "Protocol `{}` version {} ({}): mean over grasps{diversity}; n = grasps scored, failed = grasps that could not be.",
            self.protocol,
            self.protocol_version,
            self.provenance()
        )
    }

    /// `graspbench 0.1.0, drop tests in rapier3d 0.36.1`: what made the rows (no engine
    /// when nothing was simulated).
    pub fn provenance(&self) -> String {
        let engine = self
            .engine
            .as_ref()
            .map(|e| format!(", drop tests in {e}"))
            .unwrap_or_default();
        format!("graspbench {}{engine}", self.versions.join(", "))
    }

    /// Whether rows come from more than one object set (then tables show the set).
    pub fn many_sets(&self) -> bool {
        self.rows
            .iter()
            .map(|r| &r.object_set)
            .collect::<BTreeSet<_>>()
            .len()
            > 1
    }
}

/// A cell's mean, formatted with the column's decimals; `-` when absent.
pub fn mean_text(cell: &Option<Stats>, column: &Figure) -> String {
    cell.as_ref()
        .and_then(|s| s.mean)
        .map(|v| format!("{v:.*}", column.decimals))
        .unwrap_or_else(|| "-".into())
}

/// Tables of runs given with their object-set names, one per protocol (and engine) in the order
/// first seen; rows in the order given, methods by name within a run.
pub fn tables(runs: &[(&str, &RunSummary)]) -> Vec<Table> {
    let mut out: Vec<Table> = Vec::new();
    for (set, s) in runs {
        let protocol = s
            .protocol
            .get("name")
            .and_then(|v| v.as_str())
            .unwrap_or("?")
            .to_string();
        let protocol_version = crate::load::protocol_version(&s.protocol);
        let engine = s
            .simulation
            .get("engine")
            .and_then(|v| v.as_str())
            .map(str::to_string);
        let t = match out.iter().position(|t| {
            t.protocol == protocol && t.protocol_version == protocol_version && t.engine == engine
        }) {
            Some(i) => &mut out[i],
            None => {
                out.push(Table {
                    protocol,
                    protocol_version,
                    engine,
                    versions: vec![],
                    columns: vec![],
                    rows: vec![],
                });
                out.last_mut().unwrap()
            }
        };
        if !t.versions.contains(&s.version) {
            t.versions.push(s.version.clone());
        }
        for (name, m) in &s.methods {
            t.rows.push(Row {
                object_set: set.to_string(),
                method: name.clone(),
                n: m.n_grasps - m.n_failed,
                n_failed: m.n_failed,
                // Filled below, once the table's columns are known.
                cells: FIGURES
                    .iter()
                    .map(|c| m.figures.get(c.key).cloned())
                    .collect(),
                best: vec![],
            });
        }
    }
    for t in &mut out {
        let keep: Vec<usize> = (0..FIGURES.len())
            .filter(|&i| {
                t.rows
                    .iter()
                    .any(|r| r.cells[i].as_ref().is_some_and(|s| s.mean.is_some()))
            })
            .collect();
        t.columns = keep.iter().map(|&i| &FIGURES[i]).collect();
        for r in &mut t.rows {
            r.cells = keep.iter().map(|&i| r.cells[i].take()).collect();
        }
        mark_best(t);
    }
    out
}

/// Tables of loaded results folders, the object set named as the run recorded it.
pub fn tables_of(results: &[Results]) -> Vec<Table> {
    let runs: Vec<(&str, &RunSummary)> = results
        .iter()
        .map(|r| (r.summary.inputs.object_set(), &r.summary))
        .collect();
    tables(&runs)
}

fn mark_best(t: &mut Table) {
    let n_cols = t.columns.len();
    for r in &mut t.rows {
        r.best = vec![false; n_cols];
    }
    let sets: Vec<String> = t.rows.iter().map(|r| r.object_set.clone()).collect();
    for set in sets.iter().collect::<BTreeSet<_>>() {
        let group: Vec<usize> = (0..t.rows.len()).filter(|&i| &sets[i] == set).collect();
        if group.len() < 2 {
            continue;
        }
        for (c, col) in t.columns.iter().enumerate() {
            let mean = |i: usize| t.rows[i].cells[c].as_ref().and_then(|s| s.mean);
            let best = group
                .iter()
                .filter_map(|&i| mean(i))
                .fold(None, |b: Option<f64>, v| {
                    Some(match (b, col.better) {
                        (None, _) => v,
                        (Some(b), Better::Lower) => b.min(v),
                        (Some(b), Better::Higher) => b.max(v),
                    })
                });
            // Ties at the printed precision are all best.
            let text = |v: f64| format!("{v:.*}", col.decimals);
            let winners: Vec<usize> = match best {
                Some(b) => group
                    .iter()
                    .copied()
                    .filter(|&i| mean(i).is_some_and(|v| text(v) == text(b)))
                    .collect(),
                None => vec![],
            };
            for i in winners {
                t.rows[i].best[c] = true;
            }
        }
    }
}

/// Writes tables in one format.
pub trait Exporter {
    fn export(&self, tables: &[Table]) -> String;
}

/// The exporter for a format name (`md`, `latex`, `csv`, `json`).
pub fn exporter(format: &str) -> Result<Box<dyn Exporter>> {
    Ok(match format {
        "md" | "markdown" => Box::new(Markdown),
        "latex" | "tex" => Box::new(Latex),
        "csv" => Box::new(Csv),
        "json" => Box::new(Json),
        other => bail!("unknown report format `{other}`: use md, latex, csv, json or html"),
    })
}
