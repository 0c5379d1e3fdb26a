//! Parity with the independent Python implementation of `grasptta` (shared/peer),
//! on the committed fixture (tests/fixtures/parity; its README says how it was made).
//! Tolerances from the scoring-core issue: max depth within 0.02 cm, volume within
//! max(0.5 cm^3, 15%), contact identical, held/dropped (2 cm) agreeing in most cases
//! (the two engines' convex decompositions differ).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn read_jsonl(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// Scores a fixture folder (objects.toml + grasps.jsonl) under `grasptta` with a fresh
/// decomposition cache in `dir`; returns the results folder.
fn eval_grasptta(fixture: &Path, dir: &Path) -> PathBuf {
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_graspbench"))
        .args(["eval", "--protocol", "grasptta", "--objects"])
        .arg(fixture.join("objects.toml"))
        .arg("--grasps")
        .arg(fixture.join("grasps.jsonl"))
        .arg("--out")
        .arg(&out)
        .env("GRASPBENCH_CACHE", dir.join("cache"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

#[test]
fn grasptta_matches_the_peer_implementation() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/parity");
    let dir = tempfile::tempdir().unwrap();
    let out = eval_grasptta(&fixture, dir.path());

    let reference: HashMap<String, Value> = read_jsonl(&fixture.join("reference.jsonl"))
        .into_iter()
        .map(|r| (r["id"].as_str().unwrap().to_string(), r))
        .collect();
    let ours = read_jsonl(&out.join("grasps.jsonl"));
    assert_eq!(ours.len(), reference.len());
    let (mut failures, mut sim_agree) = (vec![], 0);
    for r in &ours {
        let id = r["id"].as_str().unwrap();
        let p = &reference[id];
        assert_eq!(r["status"], "ok", "{id}");
        let (d, pd) = (
            r["max_depth_cm"].as_f64().unwrap(),
            p["max_depth_cm"].as_f64().unwrap(),
        );
        let (v, pv) = (
            r["volume_cm3"].as_f64().unwrap(),
            p["volume_cm3"].as_f64().unwrap(),
        );
        if (d - pd).abs() > 0.02 {
            failures.push(format!("{id}: max depth {d:.4} vs peer {pd:.4} cm"));
        }
        if (v - pv).abs() > f64::max(0.5, 0.15 * pv) {
            failures.push(format!("{id}: volume {v:.3} vs peer {pv:.3} cm^3"));
        }
        // The fixture avoids rounding ties, so the counts behind the figures match exactly.
        for k in ["n_inside", "n_contact"] {
            if r[k] != p[k] {
                failures.push(format!("{id}: {k} {} vs peer {}", r[k], p[k]));
            }
        }
        if r["contact"] != p["contact"] {
            failures.push(format!(
                "{id}: contact {} vs peer {}",
                r["contact"], p["contact"]
            ));
        }
        let held = r["displacement_cm"].as_f64().unwrap() < 2.0;
        let peer_held = p["displacement_cm"].as_f64().unwrap() < 2.0;
        if held == peer_held {
            sim_agree += 1;
        } else {
            eprintln!("{id}: held {held}, peer held {peer_held}");
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    let share = sim_agree as f64 / ours.len() as f64;
    eprintln!("held/dropped agree on {sim_agree} of {} cases", ours.len());
    assert!(
        share >= 0.8,
        "held/dropped agree on only {sim_agree} of {}",
        ours.len()
    );
}

/// The drawn fixture (tests/fixtures/calibration; its README says how it was drawn):
/// every grasp of one YCB and one pybullet random object from the calibration set,
/// against the peer and against the published code itself (GraspTTA's torch ray test
/// for the inside counts, trimesh's `contains` for the volume).
#[test]
fn grasptta_matches_the_published_code_on_drawn_real_meshes() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/calibration");
    let dir = tempfile::tempdir().unwrap();
    let out = eval_grasptta(&fixture, dir.path());
    let by_id = |name: &str| -> HashMap<String, Value> {
        read_jsonl(&fixture.join(name))
            .into_iter()
            .map(|r| (r["id"].as_str().unwrap().to_string(), r))
            .collect()
    };
    let (peer, rays, volumes) = (
        by_id("peer.jsonl"),
        by_id("rays.jsonl"),
        by_id("volumes.jsonl"),
    );
    let ours = read_jsonl(&out.join("grasps.jsonl"));
    assert_eq!(ours.len(), peer.len());
    let (mut failures, mut sim_agree) = (vec![], 0);
    for r in &ours {
        let id = r["id"].as_str().unwrap();
        assert_eq!(r["status"], "ok", "{id}");
        let (p, q, w) = (&peer[id], &rays[id], &volumes[id]);
        let f = |v: &Value, k: &str| v[k].as_f64().unwrap();
        if (f(r, "max_depth_cm") - f(p, "max_depth_cm")).abs() > 0.02 {
            failures.push(format!(
                "{id}: max depth {} vs peer {}",
                r["max_depth_cm"], p["max_depth_cm"]
            ));
        }
        for (who, v) in [("peer", p), ("GraspTTA's torch test", q)] {
            if r["n_inside"] != v["n_inside"] {
                failures.push(format!(
                    "{id}: inside {} vs {who} {}",
                    r["n_inside"], v["n_inside"]
                ));
            }
        }
        if r["contact"] != p["contact"] {
            failures.push(format!(
                "{id}: contact {} vs peer {}",
                r["contact"], p["contact"]
            ));
        }
        let (v, wv) = (f(r, "volume_cm3"), f(w, "volume_cm3"));
        if (v - wv).abs() > f64::max(0.5, 0.15 * wv) {
            failures.push(format!("{id}: volume {v} vs trimesh's contains {wv} cm^3"));
        }
        sim_agree +=
            usize::from((f(r, "displacement_cm") < 2.0) == (f(p, "displacement_cm") < 2.0));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // On the whole calibration set graspbench and pybullet agree on about 4 grasps in 5
    // (docs/calibration.md lists the rest).
    eprintln!(
        "held/dropped agree on {sim_agree} of {} drawn cases",
        ours.len()
    );
    assert!(
        sim_agree as f64 >= 0.7 * ours.len() as f64,
        "held/dropped agree on only {sim_agree} of {}",
        ours.len()
    );
}
