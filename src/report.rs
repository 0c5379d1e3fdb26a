//! `graspbench report`: tables (and, in HTML, plots) from results folders.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;

#[derive(Args)]
pub struct ReportArgs {
    /// Results folders written by `graspbench eval` (any protocols and object sets), or
    /// folders holding them (as `demo` writes them), each in the order of their names.
    #[arg(required = true)]
    results: Vec<PathBuf>,
    /// md, latex, csv, json or html (default: from --out's extension, else md).
    #[arg(long)]
    format: Option<String>,
    /// Output file (default: standard output; html needs a file).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also show each method's best and worst --rank-fraction of grasps by this column
    /// (e.g. `score`, G-HOP's ranking: its Tab. 3), ranked within each object.
    #[arg(long)]
    rank_by: Option<String>,
    #[arg(long, default_value_t = 0.1)]
    rank_fraction: f64,
}

pub fn run(a: ReportArgs) -> Result<i32> {
    let format = match (&a.format, &a.out) {
        (Some(f), _) => f.clone(),
        (None, Some(out)) => format_of(out),
        (None, None) => "md".into(),
    };
    let results = a
        .results
        .iter()
        .map(|p| reports::load::load_all(p))
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .flatten()
        .map(|r| match &a.rank_by {
            Some(key) => reports::load::with_rank_split(&r, key, a.rank_fraction),
            None => Ok(r),
        })
        .collect::<Result<Vec<_>>>()?;
    let text = if format == "html" {
        reports::html::report(&results)?
    } else {
        let tables = reports::export::tables_of(&results);
        let mut text = reports::export::exporter(&format)?.export(&tables);
        if format == "md" {
            let runs: Vec<_> = results.iter().map(|r| &r.summary).collect();
            text.push_str(&reports::validity_markdown(&runs));
        }
        text
    };
    match &a.out {
        Some(out) => {
            std::fs::write(out, text)
                .with_context(|| format!("{}: cannot write", out.display()))?;
            eprintln!(
                "{format} report of {} results folders: {}",
                results.len(),
                out.display()
            );
        }
        None => print!("{text}"),
    }
    Ok(0)
}

/// The format a file name asks for.
fn format_of(out: &Path) -> String {
    match out.extension().and_then(|e| e.to_str()).unwrap_or("") {
        "tex" => "latex".into(),
        "htm" | "html" => "html".into(),
        "markdown" | "md" | "" => "md".into(),
        other => other.to_string(),
    }
}
