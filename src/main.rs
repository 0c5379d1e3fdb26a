//! The `graspbench` command: argument parsing and wiring only; the work is in the
//! library crates.

mod demo;
mod eval;
mod hand;
mod progress;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "graspbench",
    version,
    about = "Score human grasps under named, published protocols"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Score a grasp file under one protocol.
    Eval(eval::EvalArgs),
    /// Score built-in demo grasps on the built-in objects under `strict` and `grasptta`.
    Demo(demo::DemoArgs),
    /// Hand tools: `hand export` writes a posed hand as OBJ, to look at it.
    Hand(hand::HandArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Eval(a) => eval::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Hand(a) => hand::run(a),
    };
    match result {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(2);
        }
    }
}
