//! The catalogue of bad input (docs/errors.md): one test per kind, each running the
//! real binary on a tiny input written here, and checking the exit status and the
//! message's stable part. A grasp-level problem fails that grasp alone: its status
//! names the line and id, and the good grasp beside it is still scored.

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::{graspbench, p, text};
use harness::io::write_obj;
use harness::primitives::cuboid;

/// An open-hand record on the built-in box: scored without trouble.
fn good(id: &str) -> String {
    format!(r#"{{"id":"{id}","object":"primitives/box","hand":{{"model":"open"}}}}"#)
}

/// `lines` written to `name` in `dir`.
fn write(dir: &Path, name: &str, lines: &[String]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    path
}

/// `eval --no-sim` of `grasps` on `objects` into `dir/out`: the output and each
/// result's (id, status), in input order.
fn eval(dir: &Path, objects: &str, grasps: &Path) -> (Output, Vec<(String, String)>) {
    let out = dir.join("out");
    let o = graspbench(&eval_line(objects, grasps, &out, &["--no-sim"]));
    let results = std::fs::read_to_string(out.join("grasps.jsonl")).unwrap_or_default();
    let statuses = results
        .lines()
        .map(|l| {
            let r: serde_json::Value = serde_json::from_str(l).unwrap();
            let field = |k: &str| r[k].as_str().unwrap().to_string();
            (field("id"), field("status"))
        })
        .collect();
    (o, statuses)
}

/// Scores `ok` and `bad` (one record each, in that order) and checks that `bad` failed
/// with a status holding each of `says`, naming its line, while `ok` was scored.
fn one_bad_grasp(bad: &str, says: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    one_bad_grasp_in(dir.path(), "builtin:primitives", &good("ok"), bad, says);
}

fn one_bad_grasp_in(dir: &Path, objects: &str, ok: &str, bad: &str, says: &[&str]) {
    let grasps = write(dir, "grasps.jsonl", &[ok.to_string(), bad.to_string()]);
    let (o, statuses) = eval(dir, objects, &grasps);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(statuses.len(), 2, "{}", text(&o));
    assert_eq!(statuses[0].1, "ok", "the good grasp is still scored");
    let status = &statuses[1].1;
    let line = format!("{}:2: ", grasps.display());
    assert!(status.starts_with(&line), "`{status}` should name `{line}`");
    for s in says {
        assert!(status.contains(s), "status `{status}` should say `{s}`");
    }
    assert!(text(&o).contains("1 failed"), "{}", text(&o));
}

/// Runs the binary, expecting `code` and a message holding each of `says`.
fn refused(args: &[&str], code: i32, says: &[&str]) {
    let o = graspbench(args);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(code), "{t}");
    for s in says {
        assert!(t.contains(s), "`{s}` not in: {t}");
    }
}

/// `eval --objects OBJECTS --grasps GRASPS --out OUT` and `extra`, as arguments.
fn eval_line<'a>(
    objects: &'a str,
    grasps: &'a Path,
    out: &'a Path,
    extra: &[&'a str],
) -> Vec<&'a str> {
    let mut args = vec![
        "eval",
        "--objects",
        objects,
        "--grasps",
        p(grasps),
        "--out",
        p(out),
    ];
    args.extend_from_slice(extra);
    args
}

/// A manifest `objects.toml` in `dir` listing `(id, mesh file)` pairs.
fn manifest(dir: &Path, objects: &[(&str, &str)]) -> String {
    let mut m = String::from("name = \"t\"\n");
    for (id, mesh) in objects {
        m.push_str(&format!("[[object]]\nid = \"{id}\"\nmesh = \"{mesh}\"\n"));
    }
    let path = dir.join("objects.toml");
    std::fs::write(&path, m).unwrap();
    p(&path).to_string()
}

/// A finished `eval --no-sim` of one good grasp under `protocol` into `dir/name`.
fn scored_run(dir: &Path, name: &str, protocol: &str, extra: &[&str]) -> PathBuf {
    let grasps = write(dir, "one.jsonl", &[good("ok")]);
    let out = dir.join(name);
    let mut args = eval_line(
        "builtin:primitives",
        &grasps,
        &out,
        &["--no-sim", "--protocol", protocol],
    );
    args.extend_from_slice(extra);
    let o = graspbench(&args);
    assert!(o.status.success(), "{}", text(&o));
    out
}

/// A sweep config `sweep.toml` in `dir`: one method, the built-in set, `strict`, no
/// drop test, with `extra` added to its top.
fn sweep_config(dir: &Path, extra: &str, grasps: &str) -> PathBuf {
    let path = dir.join("sweep.toml");
    std::fs::write(
        &path,
        format!(
            "protocols = [\"strict\"]\n{extra}\n[[methods]]\nname = \"m\"\ngrasps = \"{grasps}\"\n\
             [[objects]]\nname = \"p\"\nsource = \"builtin:primitives\"\n[eval]\nno_sim = true\n"
        ),
    )
    .unwrap();
    path
}

// ---- eval: the run as a whole ----

#[test]
fn eval_unknown_protocol() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = write(dir.path(), "grasps.jsonl", &[good("ok")]);
    let out = dir.path().join("out");
    refused(
        &eval_line(
            "builtin:primitives",
            &grasps,
            &out,
            &["--protocol", "nonsense"],
        ),
        2,
        &["unknown protocol `nonsense`; available: strict, grasptta"],
    );
}

#[test]
fn eval_mixed_up_shard() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = write(dir.path(), "grasps.jsonl", &[good("ok")]);
    let out = dir.path().join("out");
    refused(
        &eval_line("builtin:primitives", &grasps, &out, &["--shard", "3/2"]),
        2,
        &["shard `3/2`: expected K/N with 1 <= K <= N"],
    );
}

#[test]
fn eval_unknown_builtin_object_set() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = write(dir.path(), "grasps.jsonl", &[good("ok")]);
    let out = dir.path().join("out");
    refused(
        &eval_line("builtin:nope", &grasps, &out, &[]),
        2,
        &["unknown built-in object set `nope`", "`builtin:primitives`"],
    );
}

#[test]
fn eval_grasp_file_that_is_a_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("grasps.csv");
    std::fs::write(&csv, "id,object,model\ng1,primitives/box,open\n").unwrap();
    let (o, statuses) = eval(dir.path(), "builtin:primitives", &csv);
    assert_eq!(o.status.code(), Some(1), "nothing could be scored");
    assert_eq!(statuses.len(), 2);
    for (i, (_, status)) in statuses.iter().enumerate() {
        assert!(
            status.starts_with(&format!("{}:{}: ", csv.display(), i + 1))
                && status.contains("looks like CSV, not JSON")
                && status.contains("`graspbench import`"),
            "{status}"
        );
    }
}

#[test]
fn eval_empty_grasp_file() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = dir.path().join("grasps.jsonl");
    std::fs::write(&grasps, "\n").unwrap();
    let (o, statuses) = eval(dir.path(), "builtin:primitives", &grasps);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(statuses.is_empty());
    assert!(
        text(&o).contains(
            "grasps.jsonl: the grasp file has no records (it is empty or blank); give --grasps"
        ),
        "{}",
        text(&o)
    );
}

// ---- eval: one bad grasp among good ones ----

#[test]
fn eval_mesh_hand_in_millimetres() {
    let dir = tempfile::tempdir().unwrap();
    let hand = cuboid([0.19, 0.09, 0.03]).map_vertices(|v| v.map(|c| c * 1000.0));
    write_obj(&hand, &dir.path().join("hand_mm.obj")).unwrap();
    one_bad_grasp_in(
        dir.path(),
        "builtin:primitives",
        &good("ok"),
        r#"{"id":"mm","object":"primitives/box","hand":{"model":"mesh","path":"hand_mm.obj"}}"#,
        &[
            "grasp `mm`",
            "the hand is 190.0 m long",
            "looks like millimetres; graspbench expects metres",
            "by 0.001",
        ],
    );
}

#[test]
fn eval_translation_in_millimetres() {
    one_bad_grasp(
        r#"{"id":"mm","object":"primitives/box","hand":{"model":"open","transl":[0,120,0]}}"#,
        &[
            "grasp `mm`",
            "m from object `primitives/box`",
            "looks like millimetres or centimetres; graspbench expects metres",
        ],
    );
}

#[test]
fn eval_left_hand_labelled_right() {
    let dir = tempfile::tempdir().unwrap();
    let left = dir.path().join("left.obj");
    let o = graspbench(&[
        "hand",
        "export",
        "--pose",
        "fist",
        "--side",
        "left",
        "--out",
        p(&left),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let mesh = |id: &str, side: &str| {
        format!(
            r#"{{"id":"{id}","object":"primitives/box","hand":{{"model":"mesh","path":"left.obj","side":"{side}"}}}}"#
        )
    };
    one_bad_grasp_in(
        dir.path(),
        "builtin:primitives",
        &mesh("labelled-left", "left"),
        &mesh("labelled-right", "right"),
        &[
            "grasp `labelled-right`",
            "left.obj: the mesh is a left hand",
            "hand.side is `right`",
            "set hand.side to `left`",
        ],
    );
}

#[test]
fn eval_object_pose_not_a_rotation() {
    one_bad_grasp(
        r#"{"id":"scaled","object":"primitives/box","hand":{"model":"open"},"object_pose":{"rotation":[[2,0,0],[0,2,0],[0,0,2]]}}"#,
        &[
            "grasp `scaled`",
            "the rotation matrix is not orthonormal",
            "give a rotation",
            "manifest's `scale`",
        ],
    );
}

#[test]
fn eval_nan_in_a_pose() {
    one_bad_grasp(
        r#"{"id":"nan","object":"primitives/box","hand":{"model":"open","transl":[NaN,0,0]}}"#,
        &["NaN and Infinity are not JSON numbers: write finite values"],
    );
}

#[test]
fn eval_wrong_length_hand_pose() {
    one_bad_grasp(
        r#"{"id":"short","object":"primitives/box","hand":{"model":"open","hand_pose":[0,0,0,0]}}"#,
        &[
            "grasp `short`",
            "hand.hand_pose has 4 values: give 45 axis-angle values",
        ],
    );
}

#[test]
fn eval_wrong_length_translation() {
    one_bad_grasp(
        r#"{"id":"short","object":"primitives/box","hand":{"model":"open","transl":[0,0.1]}}"#,
        &[
            "grasp `short`",
            "hand.transl has 2 values, not 3: give x, y, z in metres",
        ],
    );
}

#[test]
fn eval_duplicate_grasp_ids() {
    one_bad_grasp(
        &good("ok"),
        &[
            "grasp `ok`",
            "duplicate id (first on line 1); ids must be unique",
        ],
    );
}

#[test]
fn eval_unknown_object_id() {
    one_bad_grasp(
        r#"{"id":"ghost","object":"primitives/teapot","hand":{"model":"open"}}"#,
        &[
            "grasp `ghost`",
            "unknown object `primitives/teapot`",
            "pass the set that has it with --objects",
        ],
    );
}

#[test]
fn eval_unknown_hand_model() {
    one_bad_grasp(
        r#"{"id":"nano","object":"primitives/box","hand":{"model":"nano"}}"#,
        &["unknown hand model `nano`: use `mesh`, `mano` or `open`"],
    );
}

#[test]
fn eval_hand_mesh_not_found() {
    one_bad_grasp(
        r#"{"id":"gone","object":"primitives/box","hand":{"model":"mesh","path":"gone.obj"}}"#,
        &[
            "gone.obj: hand mesh not found",
            "relative to the grasp file's folder",
        ],
    );
}

#[test]
fn eval_hand_mesh_that_is_not_a_mesh() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("hand.ply"), "ply\nformat ascii 1.0\n").unwrap();
    one_bad_grasp_in(
        dir.path(),
        "builtin:primitives",
        &good("ok"),
        r#"{"id":"junk","object":"primitives/box","hand":{"model":"mesh","path":"hand.ply"}}"#,
        &["grasp `junk`", "hand.ply: cannot read PLY"],
    );
}

// ---- eval: object manifests ----

#[test]
fn manifest_with_a_missing_mesh() {
    let dir = tempfile::tempdir().unwrap();
    write_obj(&cuboid([0.06, 0.05, 0.1]), &dir.path().join("box.obj")).unwrap();
    let objects = manifest(dir.path(), &[("t/box", "box.obj"), ("t/gone", "gone.obj")]);
    let on = |id: &str, object: &str| {
        format!(r#"{{"id":"{id}","object":"{object}","hand":{{"model":"open"}}}}"#)
    };
    one_bad_grasp_in(
        dir.path(),
        &objects,
        &on("ok", "t/box"),
        &on("bad", "t/gone"),
        &[
            "grasp `bad`",
            "gone.obj: mesh of object `t/gone` not found",
            "relative to the manifest's folder; fix its `mesh` or add the file",
        ],
    );
}

#[test]
fn manifest_with_an_object_in_millimetres() {
    let dir = tempfile::tempdir().unwrap();
    let mug = cuboid([0.08, 0.08, 0.1]);
    write_obj(&mug, &dir.path().join("m.obj")).unwrap();
    write_obj(
        &mug.map_vertices(|v| v.map(|c| c * 1000.0)),
        &dir.path().join("mm.obj"),
    )
    .unwrap();
    let objects = manifest(dir.path(), &[("t/m", "m.obj"), ("t/mm", "mm.obj")]);
    let on = |id: &str, object: &str| {
        format!(r#"{{"id":"{id}","object":"{object}","hand":{{"model":"open"}}}}"#)
    };
    one_bad_grasp_in(
        dir.path(),
        &objects,
        &on("ok", "t/m"),
        &on("bad", "t/mm"),
        &[
            "grasp `bad`",
            "object `t/mm` is 100.0 m long",
            "looks like millimetres or centimetres",
            "0.001 for millimetres",
        ],
    );
}

#[test]
fn manifest_with_duplicate_ids() {
    let dir = tempfile::tempdir().unwrap();
    write_obj(&cuboid([0.06, 0.05, 0.1]), &dir.path().join("box.obj")).unwrap();
    let objects = manifest(dir.path(), &[("t/box", "box.obj"), ("t/box", "box.obj")]);
    let grasps = write(dir.path(), "grasps.jsonl", &[good("ok")]);
    let out = dir.path().join("out");
    refused(
        &eval_line(&objects, &grasps, &out, &[]),
        2,
        &[
            "objects.toml: object id `t/box` is listed twice (objects 1 and 2)",
            "rename or remove one",
        ],
    );
}

// ---- generate, import, rank ----

#[test]
fn generate_unknown_method() {
    let dir = tempfile::tempdir().unwrap();
    refused(
        &[
            "generate",
            "--method",
            "nope",
            "--objects",
            "builtin:primitives",
            "--out",
            p(&dir.path().join("g.jsonl")),
        ],
        2,
        &[
            "unknown method `nope`; registered: heuristic, random, ghop",
            "`graspbench methods`",
        ],
    );
}

#[test]
fn import_unknown_source() {
    let dir = tempfile::tempdir().unwrap();
    let input = write(dir.path(), "x.json", &["{}".into()]);
    refused(
        &[
            "import",
            "--from",
            "nope",
            p(&input),
            "--out",
            p(&dir.path().join("g.jsonl")),
        ],
        2,
        &["unknown source `nope` for --from; known: grasptta"],
    );
}

#[test]
fn import_a_file_of_another_format() {
    let dir = tempfile::tempdir().unwrap();
    let input = write(dir.path(), "grasps.jsonl", &[good("ok")]);
    refused(
        &[
            "import",
            "--from",
            "grasptta",
            p(&input),
            "--out",
            p(&dir.path().join("g.jsonl")),
        ],
        2,
        &["grasps.jsonl: not named obj_id_N.json"],
    );
}

#[test]
fn import_where_every_file_is_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let input = write(dir.path(), "table.csv", &["id,object".into()]);
    refused(
        &[
            "import",
            "--from",
            "obman",
            p(&input),
            "--out",
            p(&dir.path().join("g.jsonl")),
        ],
        1,
        &[
            "skipped",
            "table.csv",
            "nothing imported from",
            "is it what `--from obman` reads?",
        ],
    );
}

#[test]
fn rank_a_missing_grasp_file() {
    let dir = tempfile::tempdir().unwrap();
    refused(
        &[
            "rank",
            "--objects",
            "builtin:primitives",
            "--grasps",
            p(&dir.path().join("gone.jsonl")),
            "--out",
            p(&dir.path().join("r.jsonl")),
        ],
        2,
        &["gone.jsonl: cannot open the grasp file", "--grasps takes"],
    );
}

#[test]
fn rank_a_grasp_file_that_is_a_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write(dir.path(), "grasps.csv", &["id,object,model".into()]);
    refused(
        &[
            "rank",
            "--objects",
            "builtin:primitives",
            "--grasps",
            p(&csv),
            "--out",
            p(&dir.path().join("r.jsonl")),
        ],
        2,
        &[
            "grasps.csv: no line is a grasp record (line 1:",
            "looks like CSV",
            "--grasps takes graspbench.grasp/v1 JSON Lines",
        ],
    );
    assert!(!dir.path().join("r.jsonl").exists());
}

// ---- report, merge, regress ----

#[test]
fn report_on_a_folder_with_no_results() {
    let dir = tempfile::tempdir().unwrap();
    refused(
        &["report", p(dir.path())],
        2,
        &["no summary.json, and no results folder inside; point to a folder written by `graspbench eval`"],
    );
}

#[test]
fn report_on_a_run_that_did_not_finish() {
    let dir = tempfile::tempdir().unwrap();
    let run = scored_run(dir.path(), "run", "strict", &[]);
    std::fs::remove_file(run.join("summary.json")).unwrap();
    refused(
        &["report", p(&run)],
        2,
        &[
            "has grasps.jsonl but no summary.json: the run did not finish",
            "rerun the same `graspbench eval` command",
        ],
    );
}

#[test]
fn report_on_results_of_another_graspbench_version() {
    let dir = tempfile::tempdir().unwrap();
    let run = scored_run(dir.path(), "run", "strict", &[]);
    let summary = run.join("summary.json");
    let text = std::fs::read_to_string(&summary).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["schema"] = "graspbench.summary/v2".into();
    std::fs::write(&summary, v.to_string()).unwrap();
    refused(
        &["report", p(&run)],
        2,
        &[
            "summary.json: schema `graspbench.summary/v2`: version 2 is not known to graspbench",
            "upgrade graspbench, or rescore",
        ],
    );
    // Same schema, an older version whose fields differ.
    v["schema"] = "graspbench.summary/v1".into();
    v["version"] = "0.0.1".into();
    v.as_object_mut().unwrap().remove("methods");
    std::fs::write(&summary, v.to_string()).unwrap();
    refused(
        &["report", p(&run)],
        2,
        &[
            "graspbench 0.0.1 wrote it",
            "rescore the grasps with this graspbench",
        ],
    );
}

#[test]
fn merge_of_overlapping_shards() {
    let dir = tempfile::tempdir().unwrap();
    let a = scored_run(dir.path(), "a", "strict", &["--shard", "1/1"]);
    let b = scored_run(dir.path(), "b", "strict", &["--shard", "1/1"]);
    refused(
        &["merge", p(&a), p(&b), "--out", p(&dir.path().join("m"))],
        2,
        &["shard 1/1 again (also", "give each shard's folder once"],
    );
}

#[test]
fn regress_against_a_baseline_of_another_protocol() {
    let dir = tempfile::tempdir().unwrap();
    let base = scored_run(dir.path(), "base", "grasptta", &[]);
    let cur = scored_run(dir.path(), "cur", "strict", &[]);
    refused(
        &["regress", "--baseline", p(&base), "--current", p(&cur)],
        2,
        &[
            "protocol mismatch on objects `primitives`",
            "compare runs of the same protocol",
        ],
    );
}

#[test]
fn regress_with_an_unknown_tolerance_key() {
    let dir = tempfile::tempdir().unwrap();
    let run = scored_run(dir.path(), "run", "strict", &[]);
    let tol = dir.path().join("tol.toml");
    std::fs::write(&tol, "[tolerance]\nmax_depht_cm = 0.1\n").unwrap();
    refused(
        &[
            "regress",
            "--baseline",
            p(&run),
            "--current",
            p(&run),
            "--tolerance",
            p(&tol),
        ],
        2,
        &["tol.toml: unknown key `max_depht_cm` in [tolerance] (known figures: max_depth_cm"],
    );
}

// ---- sweep, data ----

#[test]
fn sweep_with_an_unknown_protocol() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "g.jsonl", &[good("ok")]);
    let config = sweep_config(dir.path(), "", "g.jsonl");
    let text = std::fs::read_to_string(&config).unwrap();
    std::fs::write(
        &config,
        text.replace("[\"strict\"]", "[\"strict\", \"nope\"]"),
    )
    .unwrap();
    refused(
        &["sweep", p(&config)],
        2,
        &["sweep.toml:1: `protocols[1]`: unknown protocol `nope`; available: strict"],
    );
}

#[test]
fn sweep_with_an_unknown_key() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "g.jsonl", &[good("ok")]);
    let config = sweep_config(dir.path(), "colour = \"red\"", "g.jsonl");
    refused(
        &["sweep", p(&config)],
        2,
        &["sweep.toml:2: `colour`: unknown field `colour`, expected one of"],
    );
}

#[test]
fn sweep_with_an_unknown_method() {
    // A sweep scores grasp files: a method named for a generator, with no file yet.
    let dir = tempfile::tempdir().unwrap();
    let config = sweep_config(dir.path(), "", "ghop.jsonl");
    refused(
        &["sweep", p(&config)],
        1,
        &[
            "m/p/strict/seed-0: FAILED",
            "`methods[0].grasps`: cannot read the grasp file",
            "ghop.jsonl",
            "write this one first (`graspbench generate` or `graspbench import`)",
        ],
    );
}

#[test]
fn data_fetch_of_an_unknown_dataset() {
    refused(
        &["data", "fetch", "nope"],
        2,
        &["unknown object set `nope`: `graspbench data fetch` takes ycb"],
    );
}
