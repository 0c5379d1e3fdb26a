//! Every seed and regression input replays clean, and every folder names a target.

use graspbench_fuzz::{check, target, TARGETS};

use crate::common::{folder, inputs, save_dir};

fn replay(kind: &str) -> usize {
    let mut n = 0;
    let mut failures = vec![];
    for (name, f) in TARGETS {
        for (path, bytes) in inputs(kind, name) {
            n += 1;
            if let Err(e) = check::run(name, *f, &bytes, &save_dir()) {
                failures.push(format!("{}: {e}", path.display()));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    n
}

#[test]
fn corpus_replays_clean() {
    assert!(replay("corpus") >= TARGETS.len());
}

#[test]
fn regressions_replay_clean() {
    replay("regressions");
}

#[test]
fn every_folder_names_a_target_and_every_target_has_seeds() {
    for kind in ["corpus", "regressions"] {
        for entry in std::fs::read_dir(folder(kind)).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                let name = path.file_name().unwrap().to_str().unwrap();
                assert!(target(name).is_some(), "{}: no such target", path.display());
            }
        }
    }
    for (name, _) in TARGETS {
        assert!(
            !inputs("corpus", name).is_empty(),
            "fuzz/corpus/{name}/ has no seed input (run fuzz/make_corpus.py)"
        );
    }
}
