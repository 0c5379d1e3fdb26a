//! Fuzz targets of graspbench's file parsers: each feeds arbitrary bytes to the parser
//! the commands use and must return (with a value or an error) for every input, in
//! bounded time and memory. `cargo test -p graspbench-fuzz` runs every target on its seed
//! corpus (`fuzz/corpus/TARGET/`), its regressions (`fuzz/regressions/TARGET/`) and a
//! few thousand seeded mutations of them ([`mutate`], [`check`]); `scripts/fuzz.sh`
//! runs one under libFuzzer (`fuzz/libfuzzer/`, outside the workspace). See
//! docs/fuzzing.md.

pub mod check;
pub mod mutate;
mod targets;

/// A fuzz target: it must return, whatever the bytes.
pub type Target = fn(&[u8]);

/// Every target by name; the name is also its corpus and regression folder's.
pub const TARGETS: &[(&str, Target)] = &[
    ("grasp_jsonl", targets::grasp_jsonl),
    ("manifest_toml", targets::manifest_toml),
    ("manifest_json", targets::manifest_json),
    ("mesh_obj", targets::mesh_obj),
    ("mesh_ply", targets::mesh_ply),
    ("mesh_stl", targets::mesh_stl),
    ("pickle", targets::pickle),
    ("mano_pkl", targets::mano_pkl),
    ("npy", targets::npy),
    ("npz", targets::npz),
    ("ckpt", targets::ckpt),
    ("safetensors", targets::safetensors),
    ("sweep", targets::sweep),
    ("tokenizer", targets::tokenizer),
];

/// The target called `name`.
pub fn target(name: &str) -> Option<Target> {
    TARGETS.iter().find(|(n, _)| *n == name).map(|(_, f)| *f)
}
