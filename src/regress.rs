//! `graspbench regress`: did a grasp generator get worse? Per method and figure, better /
//! same / worse from the bootstrap interval of the difference, a Markdown summary for the
//! CI log, a JUnit XML file for the CI's test view, exit status 1 on a regression.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use reports::regress::{compare_engines, junit, markdown, Tolerance};

#[derive(Args)]
pub struct RegressArgs {
    /// Results folders of the reference run, or folders holding them (matched to
    /// --current by protocol, object set and method).
    #[arg(long, required = true, num_args = 1..)]
    baseline: Vec<PathBuf>,
    /// Results folders of the run under test, or folders holding them.
    #[arg(long, required = true, num_args = 1..)]
    current: Vec<PathBuf>,
    /// TOML: `[tolerance]` absolute and `[relative]` tolerances per figure key.
    #[arg(long)]
    tolerance: Option<PathBuf>,
    /// Write the verdicts as JUnit XML here.
    #[arg(long)]
    junit: Option<PathBuf>,
    /// Write the Markdown summary here too (it always goes to standard output).
    #[arg(long)]
    markdown: Option<PathBuf>,
    /// Compare runs whose drop tests used different physics engines (refused otherwise).
    #[arg(long)]
    allow_engine_mix: bool,
}

pub fn run(a: RegressArgs) -> Result<i32> {
    let load = |dirs: &[PathBuf]| -> Result<Vec<_>> {
        let nested: Vec<Vec<_>> = dirs
            .iter()
            .map(|d| reports::load::load_all(d))
            .collect::<Result<_>>()?;
        Ok(nested.into_iter().flatten().collect())
    };
    let tol = match &a.tolerance {
        Some(p) => Tolerance::load(p)?,
        None => Tolerance::default(),
    };
    let v = compare_engines(
        &load(&a.baseline)?,
        &load(&a.current)?,
        &tol,
        a.allow_engine_mix,
    )?;
    let md = markdown(&v);
    print!("{md}");
    if let Some(p) = &a.markdown {
        std::fs::write(p, &md).with_context(|| format!("{}: cannot write", p.display()))?;
    }
    if let Some(p) = &a.junit {
        std::fs::write(p, junit(&v)).with_context(|| format!("{}: cannot write", p.display()))?;
    }
    Ok(if v.regressed() { 1 } else { 0 })
}
