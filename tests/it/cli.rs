//! The `graspbench` command as a user runs it: output files, determinism across
//! thread counts, resuming, and what bad input gets.

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::{graspbench, text};
use harness::io::write_obj;
use harness::primitives::{capsule, tessellated_box};

/// Two fingers pinching the built-in box (6 cm wide in x) and a slab that misses it.
fn write_hands(dir: &Path) {
    let finger = |x: f64| capsule(0.009, 0.04, 24, 6).map_vertices(|p| [p[0] + x, p[1], p[2]]);
    let mut pinch = finger(-0.03 - 0.0075);
    let right = finger(0.03 + 0.0075);
    let base = pinch.vertices.len() as u32;
    pinch.vertices.extend(right.vertices);
    pinch
        .faces
        .extend(right.faces.iter().map(|f| f.map(|i| i + base)));
    write_obj(&pinch, &dir.join("pinch.obj")).unwrap();
    let slab =
        tessellated_box([0.02, 0.08, 0.08], 0.004).map_vertices(|p| [p[0] + 0.05, p[1], p[2]]);
    write_obj(&slab, &dir.join("slab.obj")).unwrap();
}

fn record(id: &str, object: &str, hand: &str) -> String {
    format!(
        r#"{{"schema":"graspbench.grasp/v1","id":"{id}","object":"{object}","method":"m","hand":{{"model":"mesh","path":"{hand}"}}}}"#
    )
}

fn setup(lines: &[String]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    write_hands(dir.path());
    let grasps = dir.path().join("grasps.jsonl");
    std::fs::write(&grasps, lines.join("\n") + "\n").unwrap();
    (dir, grasps)
}

fn eval(grasps: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "eval",
        "--objects",
        "builtin:primitives",
        "--grasps",
        grasps.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    graspbench(&args)
}

fn good_lines(n: usize) -> Vec<String> {
    (0..n)
        .map(|i| {
            let (object, hand) = [
                ("primitives/box", "pinch.obj"),
                ("primitives/sphere", "slab.obj"),
                ("primitives/cylinder", "pinch.obj"),
            ][i % 3];
            record(&format!("g{i:03}"), object, hand)
        })
        .collect()
}

#[test]
fn strict_articulated_hand_gives_the_same_bytes_whatever_the_thread_count() {
    // The demo's open-hand grasps of two objects: the articulated hand squeezes each.
    let dir = tempfile::tempdir().unwrap();
    let all =
        harness::demo::write_demo_grasps(&harness::objects::ObjectSet::primitives(), dir.path())
            .unwrap();
    let lines: Vec<String> = std::fs::read_to_string(all)
        .unwrap()
        .lines()
        .filter(|l| l.contains("primitives/box") || l.contains("primitives/torus"))
        .map(String::from)
        .collect();
    let grasps = dir.path().join("two.jsonl");
    std::fs::write(&grasps, lines.join("\n") + "\n").unwrap();
    let (a, b) = (dir.path().join("t1"), dir.path().join("t2"));
    for (out, t) in [(&a, "1"), (&b, "2")] {
        let o = eval(&grasps, out, &["--protocol", "strict", "--threads", t]);
        assert!(o.status.success(), "{}", text(&o));
    }
    let jsonl = std::fs::read_to_string(a.join("grasps.jsonl")).unwrap();
    assert_eq!(jsonl.matches(r#""sim_mode":"actuated""#).count(), 8);
    for f in ["grasps.csv", "grasps.jsonl", "summary.json"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs"
        );
    }
}

#[test]
fn strict_runs_mesh_hands_static_and_says_so() {
    // Mesh hands have no joints to squeeze with: each is flagged, counted and warned.
    let (dir, grasps) = setup(&good_lines(3));
    let out = dir.path().join("out");
    let o = eval(&grasps, &out, &["--protocol", "strict"]);
    assert!(o.status.success(), "{}", text(&o));
    let jsonl = std::fs::read_to_string(out.join("grasps.jsonl")).unwrap();
    assert_eq!(jsonl.matches(r#""sim_mode":"static""#).count(), 3);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["methods"]["m"]["n_static_sim"], 3);
    let warnings = summary["warnings"].as_array().unwrap();
    assert!(
        warnings
            .iter()
            .any(|w| w.as_str().unwrap().contains("mesh hands")),
        "{warnings:?}"
    );
}

#[test]
fn same_bytes_whatever_the_thread_count() {
    let (dir, grasps) = setup(&good_lines(9));
    let (a, b) = (dir.path().join("t1"), dir.path().join("t2"));
    for (out, t) in [(&a, "1"), (&b, "2")] {
        let o = eval(&grasps, out, &["--protocol", "grasptta", "--threads", t]);
        assert!(o.status.success(), "{}", text(&o));
    }
    for f in ["grasps.csv", "grasps.jsonl", "summary.json"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs"
        );
    }
    let csv = std::fs::read_to_string(a.join("grasps.csv")).unwrap();
    assert!(csv.starts_with(
        "id,object,method,protocol,protocol_version,status,max_depth_cm,mean_depth_cm,volume_cm3,contact,"
    ));
    assert_eq!(csv.lines().count(), 10);
    // Rows in input order.
    let ids: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(ids, (0..9).map(|i| format!("g{i:03}")).collect::<Vec<_>>());
}

#[test]
fn an_interrupted_run_resumes_to_the_same_results() {
    let (dir, grasps) = setup(&good_lines(7));
    let full = dir.path().join("full");
    assert!(eval(&grasps, &full, &["--protocol", "ghop", "--no-sim"])
        .status
        .success());
    // Interrupt: keep three results and half of the fourth line.
    let part = dir.path().join("part");
    assert!(eval(&grasps, &part, &["--protocol", "ghop", "--no-sim"])
        .status
        .success());
    let jsonl = std::fs::read_to_string(part.join("grasps.jsonl")).unwrap();
    let cut: usize = jsonl.match_indices('\n').nth(2).unwrap().0 + 1 + 40;
    std::fs::write(part.join("grasps.jsonl"), &jsonl[..cut]).unwrap();
    std::fs::remove_file(part.join("summary.json")).unwrap();
    let o = eval(&grasps, &part, &["--protocol", "ghop", "--no-sim"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("3 kept from the earlier run"),
        "{}",
        text(&o)
    );
    for f in ["grasps.csv", "grasps.jsonl", "summary.json"] {
        assert_eq!(
            std::fs::read(full.join(f)).unwrap(),
            std::fs::read(part.join(f)).unwrap(),
            "{f} differs"
        );
    }
    // Another protocol into the same folder is refused.
    let o = eval(&grasps, &part, &["--protocol", "grasptta", "--no-sim"]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("holds results of another run"),
        "{}",
        text(&o)
    );
}

#[test]
fn bad_grasps_are_reported_counted_and_do_not_stop_the_others() {
    let dir = tempfile::tempdir().unwrap();
    write_hands(dir.path());
    std::fs::write(dir.path().join("empty.obj"), "# nothing\n").unwrap();
    std::fs::write(
        dir.path().join("flat.obj"),
        "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",
    )
    .unwrap();
    let lines = vec![
        record("ok1", "primitives/box", "pinch.obj"),
        "{\"id\": \"broken\", ".to_string(),
        record("ghost", "primitives/teapot", "pinch.obj"),
        record("nomesh", "primitives/box", "missing.obj"),
        record("empty", "primitives/box", "empty.obj"),
        record("flat", "primitives/box", "flat.obj"),
        record("ok1", "primitives/box", "pinch.obj"),
        r#"{"schema":"graspbench.grasp/v2","id":"future","object":"primitives/box","hand":{"model":"mesh","path":"pinch.obj"}}"#.into(),
        r#"{"id":"nan","object":"primitives/box","hand":{"model":"mesh","path":"pinch.obj","transl":[NaN,0,0]}}"#.into(),
        r#"{"id":"badrot","object":"primitives/box","hand":{"model":"mesh","path":"pinch.obj"},"object_pose":{"rotation":[[2,0,0],[0,1,0],[0,0,1]]}}"#.into(),
        record("ok2", "primitives/sphere", "slab.obj"),
    ];
    let grasps = dir.path().join("grasps.jsonl");
    std::fs::write(&grasps, lines.join("\n") + "\n").unwrap();
    let out = dir.path().join("out");
    let o = eval(&grasps, &out, &["--protocol", "grasptta", "--no-sim"]);
    assert!(
        o.status.success(),
        "bad grasps alone do not fail the run: {}",
        text(&o)
    );
    let csv = std::fs::read_to_string(out.join("grasps.csv")).unwrap();
    let mut reader = csv::Reader::from_reader(csv.as_bytes());
    let column = reader
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == "status")
        .unwrap();
    let status: Vec<String> = reader
        .records()
        .map(|r| r.unwrap()[column].to_string())
        .collect();
    let expect = [
        "ok",
        "grasps.jsonl:2: not a valid grasp record",
        "grasps.jsonl:3: grasp `ghost`: unknown object `primitives/teapot`",
        "missing.obj: hand mesh not found",
        "empty.obj: the mesh is empty",
        "flat.obj: the mesh is degenerate",
        "grasps.jsonl:7: grasp `ok1`: duplicate id (first on line 1)",
        "version 2 is not known",
        "NaN and Infinity are not JSON numbers",
        "not orthonormal",
        "ok",
    ];
    assert_eq!(status.len(), expect.len());
    for (s, e) in status.iter().zip(expect) {
        assert!(s.contains(e), "status `{s}` should say `{e}`");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["n_failed"], 9);
    assert_eq!(summary["n_grasps"], 11);
    // --strict-input turns any failure into a non-zero exit.
    let o = eval(
        &grasps,
        &dir.path().join("out2"),
        &["--protocol", "grasptta", "--no-sim", "--strict-input"],
    );
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn bad_commands_say_what_to_do() {
    let (dir, grasps) = setup(&good_lines(1));
    let o = eval(&grasps, &dir.path().join("o"), &["--protocol", "nonsense"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).contains(
            "unknown protocol `nonsense`; available: strict, grasptta, obman, halo, oakink, ghop"
        ),
        "{}",
        text(&o)
    );
    let o = graspbench(&[
        "eval",
        "--objects",
        "nowhere.toml",
        "--grasps",
        grasps.to_str().unwrap(),
        "--out",
        "x",
    ]);
    assert!(
        text(&o).contains("nowhere.toml: cannot read the object manifest"),
        "{}",
        text(&o)
    );
    let o = eval(&grasps, &dir.path().join("o"), &["--gravity-axis", "w"]);
    assert!(
        text(&o).contains("gravity axis `w` is not one of"),
        "{}",
        text(&o)
    );
    // A CUDA device in a build without the `cuda` feature (the tests' build).
    let out = dir.path().join("s");
    let o = graspbench(&[
        "ghop",
        "sample",
        "--category",
        "mug",
        "-n",
        "1",
        "--device",
        "cuda",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_ne!(o.status.code(), Some(0));
    assert!(text(&o).contains("built without CUDA"), "{}", text(&o));
    assert!(text(&o).contains("--features cuda"), "{}", text(&o));
    let o = graspbench(&[
        "ghop",
        "sample",
        "--category",
        "mug",
        "--device",
        "tpu",
        "--out",
        "x",
    ]);
    assert!(text(&o).contains("use cpu, cuda or cuda:N"), "{}", text(&o));
}

#[test]
fn manifests_in_toml_and_json_with_a_non_watertight_mesh() {
    let dir = tempfile::tempdir().unwrap();
    write_hands(dir.path());
    // A box missing one face: allowed, with one warning for the object.
    let mut open_box = harness::primitives::cuboid([0.06, 0.05, 0.10]);
    open_box.faces.truncate(10);
    std::fs::create_dir(dir.path().join("meshes")).unwrap();
    write_obj(&open_box, &dir.path().join("meshes/open_box.obj")).unwrap();
    std::fs::write(
        dir.path().join("set.toml"),
        "name = \"t\"\n[[object]]\nid = \"t/open_box\"\nmesh = \"meshes/open_box.obj\"\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("set.json"),
        r#"{"name":"t","object":[{"id":"t/open_box","mesh":"meshes/open_box.obj","scale":1.0}]}"#,
    )
    .unwrap();
    // No `name`: the set is named after the file, and the summary says so.
    std::fs::write(
        dir.path().join("unnamed.toml"),
        "[[object]]\nid = \"t/open_box\"\nmesh = \"meshes/open_box.obj\"\n",
    )
    .unwrap();
    let grasps = dir.path().join("grasps.jsonl");
    std::fs::write(
        &grasps,
        format!(
            "{}\n{}\n",
            record("a", "t/open_box", "pinch.obj"),
            record("b", "t/open_box", "pinch.obj")
        ),
    )
    .unwrap();
    for m in ["set.toml", "set.json", "unnamed.toml"] {
        let out = dir.path().join(format!("out-{m}"));
        let o = graspbench(&[
            "eval",
            "--objects",
            dir.path().join(m).to_str().unwrap(),
            "--grasps",
            grasps.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-sim",
        ]);
        assert!(o.status.success(), "{}", text(&o));
        let t = text(&o);
        assert_eq!(t.matches("is not watertight").count(), 1, "{t}");
        let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
        assert!(summary.contains("not watertight"));
        let summary: serde_json::Value = serde_json::from_str(&summary).unwrap();
        let named = m != "unnamed.toml";
        assert_eq!(
            summary["inputs"]["object_set"],
            if named { "t" } else { "unnamed" }
        );
        let says = summary["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains("has no `name`"));
        assert_eq!(says, !named, "{summary}");
    }
}

#[test]
fn demo_runs_on_built_in_defaults() {
    let dir = tempfile::tempdir().unwrap();
    let o = graspbench(&["demo", "--out", dir.path().to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("Protocol `strict`") && t.contains("Protocol `grasptta`"),
        "{t}"
    );
    let summary = |p: &str| -> serde_json::Value {
        let text = std::fs::read_to_string(dir.path().join(p).join("summary.json")).unwrap();
        let s: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(s["n_failed"], 0, "{p}");
        s
    };
    let mean = |p: &str, method: &str, figure: &str| -> f64 {
        summary(p)["methods"][method]["figures"][figure]["mean"]
            .as_f64()
            .unwrap()
    };
    // The demo places the open hand by signed distance (winding number); `strict`'s
    // depth test finds the 1.5 mm it aimed for on every object, the legacy ray test
    // on the flat-faced ones (on the finely tessellated sphere, torus and mug its
    // determinant offset leaves gaps and overlaps at edges, and some hand vertices far
    // from the surface count as inside, as in the published code; tests/it/parity.rs
    // checks that against the original).
    let d = mean("strict", "wrap", "max_depth_cm");
    assert!((d - 0.15).abs() < 0.01, "strict: wrap is {d} cm deep");
    assert!(mean("strict", "deep", "max_depth_cm") > 4.0 * d);
    let csv = std::fs::read_to_string(dir.path().join("grasptta/grasps.csv")).unwrap();
    let mut reader = csv::Reader::from_reader(csv.as_bytes());
    let headers = reader.headers().unwrap().clone();
    let col = |name: &str| headers.iter().position(|h| h == name).unwrap();
    let (id, depth) = (col("id"), col("max_depth_cm"));
    let mut flat = 0;
    for r in reader.records().map(Result::unwrap) {
        for (object, method, want) in [
            ("box", "wrap", 0.15),
            ("cylinder", "wrap", 0.15),
            ("box", "deep", 0.8),
            ("cylinder", "deep", 0.8),
        ] {
            if r[id] == *format!("primitives/{object}/{method}") {
                let d: f64 = r[depth].parse().unwrap();
                assert!(
                    (d - want).abs() < 0.01,
                    "grasptta: {} is {d} cm deep",
                    &r[id]
                );
                flat += 1;
            }
        }
    }
    assert_eq!(flat, 4);
    for p in ["strict", "grasptta"] {
        assert_eq!(mean(p, "touch", "contact"), 1.0, "{p}");
        assert_eq!(mean(p, "miss", "sim_success"), 0.0, "{p}");
    }
    // A static hand 1 mm short holds nothing under strict (no squeeze, no friction);
    // under the legacy drop an object that falls onto a palm 1 mm below it stays there.
    assert_eq!(mean("strict", "touch", "sim_success"), 0.0);
    for m in ["wrap", "deep"] {
        assert!(mean("strict", m, "sim_success") <= mean("grasptta", m, "sim_success"));
    }
    // Without the legacy ray test's misses, a hand 2 cm away touches nothing.
    assert_eq!(mean("strict", "miss", "contact"), 0.0);
    assert_eq!(mean("strict", "miss", "max_depth_cm"), 0.0);
    assert!(mean("grasptta", "wrap", "sim_success") > 0.0);
    let grasps = std::fs::read_to_string(dir.path().join("grasps.jsonl")).unwrap();
    assert!(grasps.lines().all(|l| l.contains(r#""model":"open""#)));
    // The generators' grasps are scored too; ghop's carry the prior's ranking score.
    for m in ["heuristic", "random", "ghop"] {
        assert!(summary("strict")["methods"][m].is_object(), "{m} missing");
    }
    let ghop: Vec<serde_json::Value> = grasps
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .filter(|r: &serde_json::Value| r["method"] == "ghop")
        .collect();
    assert_eq!(ghop.len(), 5, "the quick demo: one ghop grasp per object");
    assert!(ghop
        .iter()
        .all(|r| r["score"].as_f64().is_some_and(f64::is_finite)));
}
