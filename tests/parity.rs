//! Parity with the independent Python implementation of `grasptta` (shared/peer),
//! on the committed fixture (tests/fixtures/parity; its README says how it was made).
//! Tolerances from the scoring-core issue: max depth within 0.02 cm, volume within
//! max(0.5 cm^3, 15%), contact identical, held/dropped (2 cm) agreeing in most cases
//! (the two engines' convex decompositions differ).

use std::collections::HashMap;
use std::path::Path;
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

#[test]
fn grasptta_matches_the_peer_implementation() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/parity");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_graspbench"))
        .args(["eval", "--protocol", "grasptta", "--objects"])
        .arg(fixture.join("objects.toml"))
        .arg("--grasps")
        .arg(fixture.join("grasps.jsonl"))
        .arg("--out")
        .arg(&out)
        .env("GRASPBENCH_CACHE", dir.path().join("cache"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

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
