//! `graspbench generate`, `methods` and `import` as a user runs them.

use crate::common::{graspbench, stderr};

/// `graspbench generate --objects builtin:primitives --out OUT ARGS...`, which must
/// succeed: the records written and the log.
fn generate(out: &std::path::Path, args: &[&str]) -> (String, String) {
    let o = run_generate(out, args);
    assert!(o.status.success(), "{}", stderr(&o));
    (std::fs::read_to_string(out).unwrap(), stderr(&o))
}

/// `graspbench generate --objects builtin:primitives --out OUT ARGS...`, as it ends.
fn run_generate(out: &std::path::Path, args: &[&str]) -> std::process::Output {
    let mut all = vec![
        "generate",
        "--objects",
        "builtin:primitives",
        "--out",
        out.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    graspbench(&all)
}

/// The same seed gives the same records whatever the thread count; a rerun into the
/// same file keeps what is there, and one with another seed is refused (naming the line)
/// instead of keeping the first seed's grasps as its own; every record is a valid grasp
/// with its own seed.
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
    let path = dir.path().join("a.jsonl");
    let o = run_generate(&path, &["--method", "heuristic", "-n", "1", "--seed", "4"]);
    let err = stderr(&o);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("a.jsonl:1:") && err.contains("--seed 4"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        a,
        "the file is untouched"
    );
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

/// `graspbench rank` on the planner's grasps of the primitives: the same bytes at one
/// and two threads; a record's score is the same ranked alone as among the others; an
/// interrupted output (a torn last line) resumes to the same bytes; a record the prior
/// cannot score (a left hand) keeps a status and no score, and the others go on.
#[test]
fn rank_is_deterministic_independent_of_neighbours_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = dir.path().join("h.jsonl");
    generate(&grasps, &["--method", "heuristic", "-n", "1"]);
    let mut lines: Vec<String> = std::fs::read_to_string(&grasps)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    let mut left: serde_json::Value = serde_json::from_str(&lines[0]).unwrap();
    left["id"] = "left".into();
    left["hand"]["side"] = "left".into();
    lines.push(left.to_string());
    std::fs::write(&grasps, lines.join("\n") + "\n").unwrap();
    let rank = |input: &std::path::Path, out: &str, threads: &str| -> String {
        let out = dir.path().join(out);
        let o = graspbench(&[
            "rank",
            "--objects",
            "builtin:primitives",
            "--grasps",
            input.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--steps",
            "2",
            "--draws",
            "1",
            "--threads",
            threads,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read_to_string(out).unwrap()
    };
    let one = rank(&grasps, "r1.jsonl", "1");
    assert_eq!(one, rank(&grasps, "r2.jsonl", "2"));
    let records: Vec<serde_json::Value> = one
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), 6);
    for r in &records[..5] {
        assert!(r["score"].as_f64().unwrap().is_finite(), "{r}");
        assert_eq!(r["meta"]["ranking"]["status"], "ok");
        assert_eq!(r["meta"]["ranking"]["noise"], "shared");
    }
    assert!(records[5].get("score").is_none());
    let status = records[5]["meta"]["ranking"]["status"].as_str().unwrap();
    assert!(
        status.contains("left") && status.contains("right `open` hands"),
        "{status}"
    );

    let alone = dir.path().join("alone.jsonl");
    std::fs::write(&alone, format!("{}\n", lines[2])).unwrap();
    let ranked_alone = rank(&alone, "alone-out.jsonl", "1");
    assert_eq!(ranked_alone.lines().next(), one.lines().nth(2));

    // Interrupted after two records and part of a third.
    let torn = dir.path().join("torn.jsonl");
    let cut: usize = one.lines().take(2).map(|l| l.len() + 1).sum::<usize>() + 10;
    std::fs::write(&torn, &one[..cut]).unwrap();
    assert_eq!(rank(&grasps, "torn.jsonl", "2"), one);
}
