//! `graspbench demo`: the main job on built-in defaults, with no files needed.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use harness::evaluate::EvalOptions;
use harness::objects::ObjectSet;
use harness::pipeline::{self, RunOptions};

use crate::progress::Bar;

#[derive(Args)]
pub struct DemoArgs {
    /// Output folder (the grasps, and one results folder per protocol).
    #[arg(long, default_value = "graspbench-demo")]
    out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

pub fn run(a: DemoArgs) -> Result<i32> {
    let objects = ObjectSet::primitives();
    let grasps = harness::demo::write_demo_grasps(&objects, &a.out)?;
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let mut code = 0;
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
            &RunOptions { threads },
            &bar,
        )?;
        println!("{}", reports::markdown_summary(&report.summary));
        code = code.max(crate::eval::exit_code(&report, true));
    }
    println!(
        "Grasps: {}; results: {}/<protocol>/{{grasps.csv,grasps.jsonl,summary.json}}",
        grasps.display(),
        a.out.display()
    );
    Ok(code)
}
