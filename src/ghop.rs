//! `graspbench ghop`: the G-HOP model's tools.

use std::path::Path;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use ghop::nn::config::GhopConfig;

#[derive(Args)]
pub struct GhopArgs {
    #[command(subcommand)]
    command: GhopCommand,
}

#[derive(Subcommand)]
enum GhopCommand {
    /// Parameter counts per module of a configuration.
    Info {
        /// official, small, or a configuration JSON file.
        #[arg(long, default_value = "official")]
        config: String,
    },
}

pub fn run(a: GhopArgs) -> Result<i32> {
    match a.command {
        GhopCommand::Info { config } => {
            let cfg = config_named(&config)?;
            println!("| module | parameters |\n|---|---:|");
            for (name, n) in ghop::nn::try_info(&cfg)? {
                println!("| {name} | {n} |");
            }
            Ok(0)
        }
    }
}

/// A preset by name, or a configuration file.
fn config_named(name: &str) -> Result<GhopConfig> {
    Ok(match name {
        "official" => GhopConfig::official(),
        "small" => GhopConfig::small(),
        path => {
            let text = std::fs::read_to_string(Path::new(path)).with_context(|| {
                format!("--config {path}: not `official` or `small`, and cannot read it as a file")
            })?;
            GhopConfig::from_json(&text)
                .with_context(|| format!("{path}: not a G-HOP configuration"))?
        }
    })
}
