//! Seeded mutations of each target's seeds and regressions: a few thousand inputs per
//! target, the same on every run, each under the time limit of [`check::run`].

use graspbench_fuzz::{check, mutate::Mutator, target, TARGETS};

use crate::common::{inputs, save_dir};

/// Inputs per target: a few seconds of a debug build.
const INPUTS: usize = 3000;

fn mutations_of(name: &str) {
    let f = target(name).unwrap_or_else(|| panic!("no target `{name}`"));
    let seeds: Vec<Vec<u8>> = ["corpus", "regressions"]
        .iter()
        .flat_map(|kind| inputs(kind, name))
        .map(|(_, bytes)| bytes)
        .collect();
    let mut mutator = Mutator::new(&seeds, 21);
    for _ in 0..INPUTS {
        if let Err(e) = check::run(name, f, &mutator.next_input(), &save_dir()) {
            panic!("{e}");
        }
    }
}

macro_rules! targets {
    ($($name:ident),* $(,)?) => {
        $(#[test]
        fn $name() {
            mutations_of(stringify!($name));
        })*

        #[test]
        fn every_target_has_a_mutation_test() {
            let listed = [$(stringify!($name)),*];
            let names: Vec<&str> = TARGETS.iter().map(|(n, _)| *n).collect();
            assert_eq!(listed.as_slice(), names.as_slice());
        }
    };
}

targets!(
    grasp_jsonl,
    manifest_toml,
    manifest_json,
    mesh_obj,
    mesh_ply,
    mesh_stl,
    pickle,
    mano_pkl,
    npy,
    npz,
    ckpt,
    safetensors,
    sweep,
    tokenizer,
);
