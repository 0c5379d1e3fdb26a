//! The graspbench crate's integration tests, one binary (one link) with a module per file.

mod cli;
mod common;
mod crash;
mod data;
mod engines;
mod errors;
mod generate;
mod hand_export;
mod html_browser;
mod parity;
mod report;
mod sweep;
