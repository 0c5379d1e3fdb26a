//! `--engine` as a user meets it: what a build without MuJoCo says, engines never mixed
//! silently by `merge` and `regress`, and (with the `mujoco` feature) MuJoCo's results
//! byte-identical whatever the thread count.

use crate::common::{graspbench, p, text};
use std::path::{Path, PathBuf};
use std::process::Output;

/// The demo's grasps in `dir`.
fn demo_grasps(dir: &Path) -> PathBuf {
    harness::demo::write_demo_grasps(&harness::objects::ObjectSet::primitives(), dir).unwrap()
}

fn eval(grasps: &Path, protocol: &str, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "eval",
        "--objects",
        "builtin:primitives",
        "--grasps",
        p(grasps),
        "--protocol",
        protocol,
        "--out",
        p(out),
    ];
    args.extend_from_slice(extra);
    graspbench(&args)
}

#[test]
fn an_unknown_engine_is_refused_with_the_choices() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = demo_grasps(dir.path());
    let o = eval(
        &grasps,
        "grasptta",
        &dir.path().join("r"),
        &["--engine", "bullet"],
    );
    assert!(!o.status.success());
    assert!(
        text(&o).contains("unknown physics engine `bullet`; choose one of: rapier, mujoco"),
        "{}",
        text(&o)
    );
}

#[cfg(not(feature = "mujoco"))]
#[test]
fn mujoco_on_a_build_without_it_says_how_to_build_it() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = demo_grasps(dir.path());
    let o = eval(
        &grasps,
        "grasptta",
        &dir.path().join("r"),
        &["--engine", "mujoco"],
    );
    assert!(!o.status.success());
    let t = text(&o);
    assert!(
        t.contains("scripts/mujoco.sh") && t.contains("--features mujoco"),
        "{t}"
    );
    assert!(!dir.path().join("r").join("grasps.jsonl").exists());
}

/// Rewrites a JSON file through `edit`.
fn edit_json(path: &Path, edit: impl Fn(&mut serde_json::Value)) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(path, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
}

#[test]
fn merge_and_regress_refuse_a_mix_of_engines_unless_asked() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = demo_grasps(dir.path());
    let shards: Vec<PathBuf> = (1..=2).map(|k| dir.path().join(format!("s{k}"))).collect();
    for (k, s) in shards.iter().enumerate() {
        let o = eval(
            &grasps,
            "grasptta",
            s,
            &["--shard", &format!("{}/2", k + 1)],
        );
        assert!(o.status.success(), "{}", text(&o));
    }
    let rapier = format!("rapier3d {}", sim::RAPIER_VERSION);
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(shards[0].join("run.json")).unwrap())
            .unwrap();
    assert_eq!(run["engine"], rapier.as_str());
    // rapier takes the protocol's parameters as they are: nothing of its own.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(shards[0].join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["simulation"]["engine"], rapier.as_str());
    assert!(
        summary["simulation"].get("engine_parameters").is_none(),
        "{summary}"
    );
    // The second shard as if simulated by another engine.
    edit_json(&shards[1].join("run.json"), |v| {
        v["engine"] = "mujoco 3.17.0".into()
    });
    let merged = dir.path().join("merged");
    let args = ["merge", p(&shards[0]), p(&shards[1]), "--out", p(&merged)];
    let o = graspbench(&args);
    assert!(!o.status.success());
    let t = text(&o);
    assert!(
        t.contains("mujoco 3.17.0") && t.contains(&rapier) && t.contains("--allow-engine-mix"),
        "{t}"
    );
    let o = graspbench(&[&args[..], &["--allow-engine-mix"]].concat());
    assert!(o.status.success(), "{}", text(&o));
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["engine"], format!("{rapier} + mujoco 3.17.0").as_str());

    // regress: the same run as baseline and, relabelled, as current.
    let whole = dir.path().join("whole");
    assert!(eval(&grasps, "grasptta", &whole, &[]).status.success());
    let other = dir.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    for f in ["run.json", "grasps.jsonl", "grasps.csv", "summary.json"] {
        std::fs::copy(whole.join(f), other.join(f)).unwrap();
    }
    edit_json(&other.join("summary.json"), |v| {
        v["simulation"]["engine"] = "mujoco 3.17.0".into()
    });
    let args = ["regress", "--baseline", p(&whole), "--current", p(&other)];
    let o = graspbench(&args);
    assert!(!o.status.success());
    let t = text(&o);
    assert!(
        t.contains("engine mismatch") && t.contains("--allow-engine-mix"),
        "{t}"
    );
    let o = graspbench(&[&args[..], &["--allow-engine-mix"]].concat());
    assert!(o.status.success(), "{}", text(&o));
}

#[cfg(feature = "mujoco")]
#[test]
fn mujoco_gives_the_same_bytes_on_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = demo_grasps(dir.path());
    let runs: Vec<PathBuf> = ["1", "2"]
        .iter()
        .map(|t| {
            let out = dir.path().join(format!("t{t}"));
            let o = eval(
                &grasps,
                "strict",
                &out,
                &["--engine", "mujoco", "--threads", t],
            );
            assert!(o.status.success(), "{}", text(&o));
            out
        })
        .collect();
    for f in ["grasps.jsonl", "grasps.csv", "summary.json"] {
        assert_eq!(
            std::fs::read(runs[0].join(f)).unwrap(),
            std::fs::read(runs[1].join(f)).unwrap(),
            "{f} differs"
        );
    }
    let first = std::fs::read_to_string(runs[0].join("grasps.jsonl")).unwrap();
    let record: serde_json::Value = serde_json::from_str(first.lines().next().unwrap()).unwrap();
    assert_eq!(record["sim"]["engine"], "mujoco 3.17.0");
    // What MuJoCo sets beyond the protocol's parameters is in the summary.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(runs[0].join("summary.json")).unwrap())
            .unwrap();
    let own = &summary["simulation"]["engine_parameters"];
    assert_eq!(own["armature_kg_m2"], sim::MUJOCO_ARMATURE, "{summary}");
    assert_eq!(own["cone"], "elliptic");
}
