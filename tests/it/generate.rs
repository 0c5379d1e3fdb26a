//! `graspbench generate`, `methods` and `import` as a user runs them.

use std::process::{Command, Output};

fn graspbench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_graspbench"))
        .args(args)
        .output()
        .expect("runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `graspbench generate --objects builtin:primitives --out OUT ARGS...`, which must
/// succeed: the records written and the log.
fn generate(out: &std::path::Path, args: &[&str]) -> (String, String) {
    let mut all = vec![
        "generate",
        "--objects",
        "builtin:primitives",
        "--out",
        out.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    let o = graspbench(&all);
    assert!(o.status.success(), "{}", stderr(&o));
    (std::fs::read_to_string(out).unwrap(), stderr(&o))
}

/// The same seed gives the same records whatever the thread count; a rerun into the
/// same file keeps what is there; every record is a valid grasp with its own seed.
#[test]
fn generate_is_deterministic_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, threads: &str| {
        generate(
            &dir.path().join(name),
            &[
                "--method",
                "heuristic",
                "-n",
                "1",
                "--seed",
                "3",
                "--threads",
                threads,
            ],
        )
    };
    let (a, _) = run("a.jsonl", "1");
    let (b, _) = run("b.jsonl", "2");
    assert_eq!(a, b);
    let records: Vec<_> = a
        .lines()
        .map(|l| harness::grasp::parse_line(l).unwrap())
        .collect();
    assert_eq!(records.len(), 5, "one per built-in object");
    assert!(records
        .iter()
        .all(|r| r.method == "heuristic" && r.seed.is_some() && r.hand.model == "open"));
    let (again, log) = run("a.jsonl", "2");
    assert_eq!(again, a);
    assert!(log.contains("5 objects kept"), "{log}");
}

/// `ghop` (shipped prior, a few SDS iterations) gives the same bytes at 1 and 2 threads,
/// and every record carries a finite ranking score; in batches of 2 it gives the same
/// grasps (ids, seeds, scores to float rounding), saying its batch.
#[test]
fn ghop_is_deterministic_across_thread_counts() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, threads: &str, batch: &str| {
        let args = [
            "--ghop-batch",
            batch,
            "--method",
            "ghop",
            "-n",
            "2",
            "--seed",
            "5",
            "--threads",
            threads,
            "--ghop-iterations",
            "4",
            "--rank-steps",
            "2",
            "--rank-draws",
            "1",
            "--no-refine",
        ];
        generate(&dir.path().join(name), &args).0
    };
    let (a, b) = (run("a.jsonl", "1", "1"), run("b.jsonl", "2", "1"));
    assert_eq!(a, b);
    let parse = |text: &str| -> Vec<_> {
        text.lines()
            .map(|l| harness::grasp::parse_line(l).unwrap())
            .collect()
    };
    let records = parse(&a);
    assert_eq!(records.len(), 10);
    assert!(records
        .iter()
        .all(|r| r.method == "ghop" && r.score.is_some_and(f64::is_finite)));
    let batched = parse(&run("c.jsonl", "2", "2"));
    assert_eq!(batched.len(), 10);
    for (one, two) in records.iter().zip(&batched) {
        assert_eq!((&one.id, one.seed), (&two.id, two.seed));
        let (s1, s2) = (one.score.unwrap(), two.score.unwrap());
        assert!(
            (s1 - s2).abs() < 1e-4 * s1.abs(),
            "{}: {s1} vs {s2}",
            one.id
        );
        assert_eq!(two.meta.as_ref().unwrap()["sds_batch"], 2);
    }
}

#[test]
fn methods_lists_generators_and_sources() {
    let o = graspbench(&["methods"]);
    let text = String::from_utf8_lossy(&o.stdout);
    for name in [
        "heuristic",
        "random",
        "ghop",
        "grasptta",
        "gf",
        "ghop-official",
        "ho3d",
        "obman",
    ] {
        assert!(text.contains(name), "{name} missing:\n{text}");
    }
}

#[test]
fn bad_method_and_source_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g.jsonl");
    let o = graspbench(&[
        "generate",
        "--method",
        "nope",
        "--objects",
        "builtin:primitives",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        !o.status.success()
            && stderr(&o).contains("unknown method `nope`")
            && stderr(&o).contains("heuristic")
    );
    let o = graspbench(&[
        "import",
        "--from",
        "nope",
        dir.path().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("grasptta"),
        "{}",
        stderr(&o)
    );
    let o = graspbench(&[
        "import",
        "--from",
        "ghop-official",
        dir.path().join("missing").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success(), "{}", stderr(&o));
}
