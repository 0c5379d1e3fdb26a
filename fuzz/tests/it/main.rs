//! The fuzz targets' bounded run: seeded mutations of each target's corpus, and a
//! replay of every corpus and regression file.

mod common;
mod mutations;
mod replay;
