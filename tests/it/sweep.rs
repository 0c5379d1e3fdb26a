//! `graspbench sweep` end to end: every cell scored once, nothing redone while inputs
//! stand still, only the changed method's cells redone, shards merged, and bad configs
//! named by file, line and key.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::SystemTime;

use harness::ObjectSet;

use crate::common::{graspbench, stderr};

/// The demo's records (built-in open hand on the built-in objects), 4 per object.
fn demo_lines(dir: &Path) -> Vec<String> {
    let path =
        harness::demo::write_demo_grasps(&ObjectSet::primitives(), &dir.join("demo")).unwrap();
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect()
}

fn write_lines(path: &Path, lines: &[String]) {
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
}

/// Methods `a` (sphere records) and `b` (box records), one object set, the given
/// protocols, no drop test.
fn setup(protocols: &str) -> (tempfile::TempDir, PathBuf, Vec<String>) {
    let dir = tempfile::tempdir().unwrap();
    let lines = demo_lines(dir.path());
    write_lines(&dir.path().join("a.jsonl"), &lines[0..4]);
    write_lines(&dir.path().join("b.jsonl"), &lines[4..8]);
    let config = dir.path().join("sweep.toml");
    std::fs::write(
        &config,
        format!(
            r#"out = "results"

[[methods]]
name = "a"
grasps = "a.jsonl"

[[methods]]
name = "b"
grasps = "b.jsonl"

[[objects]]
name = "primitives"
source = "builtin:primitives"
protocols = [{protocols}]
seeds = [0]

[eval]
no_sim = true
"#
        ),
    )
    .unwrap();
    (dir, config, lines)
}

fn sweep(config: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["sweep", config.to_str().unwrap()];
    args.extend_from_slice(extra);
    graspbench(&args)
}

/// Every file under a folder with its bytes and modification time; lock files left
/// out (each run that takes a lock writes its process id there).
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, (Vec<u8>, SystemTime)> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let e = e.unwrap();
            let p = e.path();
            if e.file_type().unwrap().is_dir() {
                stack.push(p);
            } else if p.to_string_lossy().ends_with(".lock") {
                continue;
            } else {
                let bytes = std::fs::read(&p).unwrap();
                let mtime = e.metadata().unwrap().modified().unwrap();
                out.insert(p.strip_prefix(dir).unwrap().to_path_buf(), (bytes, mtime));
            }
        }
    }
    out
}

fn summary(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn cells_run_once_and_rerun_only_when_their_inputs_change() {
    let (dir, config, lines) = setup(r#""grasptta", "strict""#);
    let out = dir.path().join("results");
    let cells: Vec<String> = ["a", "b"]
        .iter()
        .flat_map(|m| ["grasptta", "strict"].map(|p| format!("{m}/primitives/{p}/seed-0")))
        .collect();

    // First run: every cell folder and the leaderboard.
    let o = sweep(&config, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for c in &cells {
        let d = out.join(c);
        for f in [
            "summary.json",
            "cell.json",
            "grasps.jsonl",
            "grasps.csv",
            "run.json",
        ] {
            assert!(d.join(f).exists(), "{c}: no {f}\n{}", stderr(&o));
        }
        assert_eq!(summary(&d)["n_grasps"], 4, "{c}");
        let cell: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("cell.json")).unwrap()).unwrap();
        assert_eq!(cell["seed"], 0);
        assert_eq!(cell["complete"], true);
        assert_eq!(cell["hash"].as_str().unwrap().len(), 64);
    }
    let board = std::fs::read_to_string(out.join("leaderboard.md")).unwrap();
    assert!(
        board.contains("## `grasptta`") && board.contains("## `strict`"),
        "{board}"
    );
    // The demo files hold several record methods: rows are `method / record method`.
    for row in ["| a / wrap |", "| b / miss |"] {
        assert!(board.contains(row), "no row {row}:\n{board}");
    }
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        board,
        "the leaderboard is printed"
    );
    assert_eq!(
        stderr(&o).matches("grasps scored").count(),
        4,
        "{}",
        stderr(&o)
    );

    // Second run: nothing to do, nothing touched.
    let before = snapshot(&out);
    let o = sweep(&config, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let err = stderr(&o);
    for c in &cells {
        assert!(
            err.contains(&format!("{c}: up to date")),
            "{c} redone:\n{err}"
        );
    }
    assert!(!err.contains("grasps scored"), "{err}");
    assert!(
        before == snapshot(&out),
        "a run with nothing to do changed files"
    );

    // Changing b's grasp file reruns b's cells only.
    write_lines(&dir.path().join("b.jsonl"), &lines[4..7]);
    let o = sweep(&config, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let err = stderr(&o);
    let after = snapshot(&out);
    for c in &cells {
        if c.starts_with("a/") {
            assert!(err.contains(&format!("{c}: up to date")), "{err}");
            for (p, v) in before.iter().filter(|(p, _)| p.starts_with(c)) {
                assert!(after.get(p) == Some(v), "{} changed", p.display());
            }
        } else {
            assert!(
                err.contains(&format!("{c}: 3 grasps scored, 0 failed")),
                "{err}"
            );
            assert_eq!(summary(&out.join(c))["n_grasps"], 3);
        }
    }
}

#[test]
fn a_cell_killed_while_its_record_was_first_written_is_scored_again() {
    let (dir, config, _) = setup(r#""grasptta""#);
    let out = dir.path().join("results");
    let o = sweep(&config, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let want = snapshot(&out);
    // What a SIGKILL inside the first `cell.json` write leaves: the folder and the
    // half-written temporary, nothing else.
    let cell = out.join("a/primitives/grasptta/seed-0");
    std::fs::remove_dir_all(&cell).unwrap();
    std::fs::create_dir_all(&cell).unwrap();
    std::fs::write(cell.join(".cell.json.4242.0.tmp"), "{\"schema\": ").unwrap();
    let o = sweep(&config, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("a/primitives/grasptta/seed-0: 4 grasps scored"),
        "{}",
        stderr(&o)
    );
    let got = snapshot(&out);
    assert_eq!(
        want.keys().collect::<Vec<_>>(),
        got.keys().collect::<Vec<_>>()
    );
    for (p, (bytes, _)) in &want {
        assert!(&got[p].0 == bytes, "{} differs", p.display());
    }
}

#[test]
fn bad_configs_name_the_file_line_and_key() {
    let (dir, config, _) = setup(r#""grasptta""#);
    let text = std::fs::read_to_string(&config).unwrap();
    let shown = config.display().to_string();

    // Unknown protocol: the whole config is refused, before any work.
    std::fs::write(
        &config,
        text.replace(r#"["grasptta"]"#, r#"["grasptta", "nope"]"#),
    )
    .unwrap();
    let o = sweep(&config, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("{shown}:14:"))
            && err.contains("`objects[0].protocols[1]`")
            && err.contains("unknown protocol `nope`"),
        "{err}"
    );
    assert!(!dir.path().join("results").exists());

    // Unknown key, with its line.
    std::fs::write(&config, text.replace("no_sim", "nosim")).unwrap();
    let err = stderr(&sweep(&config, &[]));
    assert!(
        err.contains(&format!("{shown}:18:")) && err.contains("nosim"),
        "{err}"
    );

    // A missing grasp file fails that method's cells; the others still run; exit 1.
    std::fs::write(&config, text.replace("\"b.jsonl\"", "\"missing.jsonl\"")).unwrap();
    let o = sweep(&config, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("b/primitives/grasptta/seed-0: FAILED")
            && err.contains(&format!("{shown}:9:"))
            && err.contains("`methods[1].grasps`")
            && err.contains("missing.jsonl"),
        "{err}"
    );
    assert!(err.contains("1 failed"), "{err}");
    assert!(dir
        .path()
        .join("results/a/primitives/grasptta/seed-0/summary.json")
        .exists());
    let board = std::fs::read_to_string(dir.path().join("results/leaderboard.md")).unwrap();
    assert!(
        board.contains("Failed cells") && board.contains("b/primitives/grasptta/seed-0"),
        "{board}"
    );
}

#[test]
fn shards_then_an_unsharded_sweep_merges_them() {
    let (dir, config, _) = setup(r#""grasptta""#);
    let out = dir.path().join("results");
    for k in ["1/2", "2/2"] {
        let o = sweep(&config, &["--shard", k]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert!(o.stdout.is_empty(), "a shard prints no leaderboard");
    }
    assert!(!out.join("leaderboard.md").exists());
    let cell = out.join("a/primitives/grasptta/seed-0");
    for s in ["shard-1-of-2", "shard-2-of-2"] {
        assert!(cell.join(s).join("summary.json").exists(), "no {s}");
    }
    let o = sweep(&config, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert_eq!(
        err.matches("merged from shards: 4 grasps scored").count(),
        2,
        "{err}"
    );
    assert!(out.join("leaderboard.md").exists());

    // The merged cell holds the bytes of an unsharded run.
    let whole = dir.path().join("whole");
    let o = sweep(&config, &["--out", whole.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for f in ["grasps.jsonl", "summary.json"] {
        let merged = std::fs::read(cell.join(f)).unwrap();
        let direct = std::fs::read(whole.join("a/primitives/grasptta/seed-0").join(f)).unwrap();
        assert!(merged == direct, "{f} differs");
    }
    // And is up to date afterwards.
    let err = stderr(&sweep(&config, &[]));
    assert_eq!(err.matches(": up to date").count(), 2, "{err}");
}
