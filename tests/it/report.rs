//! From results to tables, plots, merged shards and regression verdicts, as a user runs
//! them: every check reads what the command wrote and compares it with a value derived
//! from the per-grasp results independently.

use crate::common::{graspbench, p, text};
use std::path::Path;
use std::process::Output;

fn ok(o: &Output) -> String {
    let t = text(o);
    assert!(o.status.success(), "{t}");
    t
}

/// `graspbench eval --no-sim` of `grasps` on the built-in primitives.
/// The demo's grasps on the primitives, written to `dir/grasps.jsonl`.
fn demo_grasps(dir: &Path) -> std::path::PathBuf {
    harness::demo::write_demo_grasps(&harness::objects::ObjectSet::primitives(), dir).unwrap()
}

fn eval_no_sim(grasps: &Path, protocol: &str, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "eval",
        "--objects",
        "builtin:primitives",
        "--grasps",
        p(grasps),
        "--protocol",
        protocol,
        "--no-sim",
        "--out",
        p(out),
    ];
    args.extend_from_slice(extra);
    graspbench(&args)
}

/// Per method, the mean of a grasps.csv column over rows that have it.
fn csv_means(path: &Path, column: &str) -> Vec<(String, f64)> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h = r.headers().unwrap().clone();
    let (mi, ci) = (
        h.iter().position(|c| c == "method").unwrap(),
        h.iter().position(|c| c == column).unwrap(),
    );
    let mut acc: std::collections::BTreeMap<String, (f64, usize)> = Default::default();
    for rec in r.records() {
        let rec = rec.unwrap();
        if let Ok(v) = rec[ci].parse::<f64>() {
            let e = acc.entry(rec[mi].to_string()).or_default();
            e.0 += v;
            e.1 += 1;
        }
    }
    acc.into_iter()
        .map(|(m, (s, n))| (m, s / n as f64))
        .collect()
}

#[test]
fn demo_results_in_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let demo = dir.path().join("demo");
    ok(&graspbench(&["demo", "--out", p(&demo)]));
    let strict = demo.join("strict");
    let legacy = demo.join("grasptta");
    let report = |format: &str| -> String {
        let out = dir.path().join(format!("report.{format}"));
        ok(&graspbench(&[
            "report",
            p(&strict),
            p(&legacy),
            "--format",
            format,
            "--out",
            p(&out),
        ]));
        std::fs::read_to_string(out).unwrap()
    };

    // CSV: one row per protocol and method; its means are the per-grasp means.
    let csv_text = report("csv");
    let mut rows = csv::Reader::from_reader(csv_text.as_bytes());
    let h = rows.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let rows: Vec<csv::StringRecord> = rows.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 14, "2 protocols x 7 methods: {csv_text}");
    for (folder, protocol) in [(&strict, "strict"), (&legacy, "grasptta")] {
        for key in ["max_depth_cm", "volume_cm3", "displacement_cm"] {
            for (method, mean) in csv_means(&folder.join("grasps.csv"), key) {
                let row = rows
                    .iter()
                    .find(|r| &r[col("protocol")] == protocol && r[col("method")] == method)
                    .unwrap();
                let v: f64 = row[col(key)].parse().unwrap();
                assert!(
                    (v - mean).abs() <= 1e-9 * mean.abs().max(1.0),
                    "{protocol} {method} {key}: {v} vs {mean}"
                );
            }
        }
        assert!(rows
            .iter()
            .all(|r| &r[col("graspbench_version")] == env!("CARGO_PKG_VERSION")));
    }

    // Markdown: a table per protocol, caption with protocol, version and engine, units and
    // arrows in the header, the best wrap/deep/touch/miss mean in bold.
    let md = report("md");
    for protocol in ["strict", "grasptta"] {
        assert!(
            md.contains(&format!(
                "Protocol `{protocol}` version {} (graspbench {}, drop tests in rapier3d {})",
                harness::protocol::by_name(protocol).unwrap().version,
                env!("CARGO_PKG_VERSION"),
                sim::RAPIER_VERSION
            )),
            "{md}"
        );
    }
    assert!(
        md.contains("max depth (cm) ↓") && md.contains("contact ratio ↑"),
        "{md}"
    );
    // touch and miss have zero depth under strict: the lowest, in bold.
    let touch = md.lines().find(|l| l.starts_with("| touch |")).unwrap();
    assert!(touch.contains("**0.000**"), "{touch}");

    // LaTeX: booktabs, bold best, protocol in the caption, unit typeset.
    let tex = report("latex");
    for needle in [
        "\\toprule",
        "\\midrule",
        "\\bottomrule",
        "\\textbf{",
        "\\texttt{strict}",
        "cm$^3$",
        "$\\downarrow$",
    ] {
        assert!(tex.contains(needle), "{needle} missing:\n{tex}");
    }
    assert_eq!(tex.matches("\\begin{table}").count(), 2);
    for protocol in ["strict", "grasptta"] {
        let caption = format!(
            "\\texttt{{{protocol}}} version {} (graspbench {}, drop tests in rapier3d {})",
            harness::protocol::by_name(protocol).unwrap().version,
            env!("CARGO_PKG_VERSION"),
            sim::RAPIER_VERSION
        );
        assert!(tex.contains(&caption), "{caption} missing:\n{tex}");
    }

    // JSON: the same cells as the summaries.
    let json: serde_json::Value = serde_json::from_str(&report("json")).unwrap();
    assert_eq!(json["schema"], "graspbench.report/v1");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(strict.join("summary.json")).unwrap())
            .unwrap();
    let t = &json["tables"][0];
    assert_eq!(t["protocol"], "strict");
    let i = t["columns"]
        .as_array()
        .unwrap()
        .iter()
        .position(|c| c == "max_depth_cm")
        .unwrap();
    let wrap = t["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["method"] == "wrap")
        .unwrap();
    assert_eq!(
        wrap["cells"][i],
        summary["methods"]["wrap"]["figures"]["max_depth_cm"]
    );

    // HTML: one self-contained file with tables, inline plots and the parameters.
    let html = report("html");
    assert!(
        html.matches("<table>").count() == 2 && html.contains("<svg"),
        "no tables or plots"
    );
    // The demo's `ghop` grasps carry a score, but one per object pairs nothing: no
    // validity table (a table of undefined values would say nothing).
    assert_eq!(html.matches("<caption>Ranking score").count(), 0);
    assert!(html.contains("data:image/png;base64,"), "no contact map");
    assert!(
        html.contains("winding") || html.contains("WindingNumber"),
        "no protocol parameters"
    );
    for external in ["<script src", "<link ", "src=\"http", "href=\"http"] {
        assert!(!html.contains(external), "references {external}");
    }

    // G-HOP Tab. 3's rows, ranked within each object: by max depth (lower is better),
    // `heuristic`'s two grasps per object give one best and one worst each, whose mean
    // depth is that of the objects' shallower and deeper grasp. `ghop`'s one grasp per
    // object ranks nothing, by its score or any column.
    let ranked_json = |key: &str| -> serde_json::Value {
        let out = dir.path().join(format!("ranked-{key}.json"));
        ok(&graspbench(&[
            "report",
            p(&strict),
            "--rank-by",
            key,
            "--format",
            "json",
            "--out",
            p(&out),
        ]));
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap()
    };
    let ranked = ranked_json("max_depth_cm");
    let mut rows = csv::Reader::from_path(strict.join("grasps.csv")).unwrap();
    let h = rows.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let (mc, oc, dc) = (col("method"), col("object"), col("max_depth_cm"));
    let mut by_object: std::collections::BTreeMap<String, Vec<f64>> = Default::default();
    for r in rows.records().map(|r| r.unwrap()) {
        if &r[mc] == "heuristic" {
            by_object
                .entry(r[oc].to_string())
                .or_default()
                .push(r[dc].parse().unwrap());
        }
    }
    assert!(by_object.values().all(|d| d.len() == 2), "{by_object:?}");
    let mean = |pick: fn(f64, f64) -> f64| {
        by_object.values().map(|d| pick(d[0], d[1])).sum::<f64>() / by_object.len() as f64
    };
    let table = &ranked["tables"][0];
    let idx = table["columns"]
        .as_array()
        .unwrap()
        .iter()
        .position(|c| c == "max_depth_cm")
        .unwrap();
    let methods: Vec<&str> = table["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["method"].as_str().unwrap())
        .collect();
    for (label, want) in [("best", mean(f64::min)), ("worst", mean(f64::max))] {
        let name = format!("heuristic ({label} 10% by max_depth_cm)");
        let row = table["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["method"] == name.as_str())
            .unwrap_or_else(|| panic!("{name} missing from {methods:?}"));
        assert_eq!(row["n"], by_object.len(), "{row}");
        let got = row["cells"][idx]["mean"].as_f64().unwrap();
        assert!((got - want).abs() < 1e-9, "{name}: {got} vs {want}");
    }
    assert!(
        !methods.iter().any(|m| m.starts_with("ghop (")),
        "{methods:?}"
    );
    let by_score = ranked_json("score").to_string();
    assert!(
        !by_score.contains("by score)"),
        "one grasp per object was ranked"
    );
}

#[test]
fn shards_merge_into_the_bytes_of_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let demo = dir.path().join("demo");
    let grasps = demo.join("grasps.jsonl");
    // The demo's grasps, plus a line that is not a grasp: it has a shard too.
    std::fs::create_dir_all(&demo).unwrap();
    let records = demo_grasps(&demo);
    assert_eq!(records, grasps);
    let mut text = std::fs::read_to_string(&grasps).unwrap();
    text.push_str("{\"schema\": \"graspbench.grasp/v1\", truncated\n");
    std::fs::write(&grasps, text).unwrap();
    let eval = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "eval",
            "--objects",
            "builtin:primitives",
            "--grasps",
            p(&grasps),
            "--protocol",
            "strict",
            "--no-sim",
            "--out",
            p(out),
        ];
        args.extend_from_slice(extra);
        graspbench(&args)
    };
    let whole = dir.path().join("whole");
    eval(&whole, &["--threads", "2"]);
    let shards: Vec<_> = (1..=3)
        .map(|k| dir.path().join(format!("shard{k}")))
        .collect();
    let mut n = 0;
    for (k, s) in shards.iter().enumerate() {
        eval(s, &["--shard", &format!("{}/3", k + 1), "--threads", "1"]);
        n += std::fs::read_to_string(s.join("grasps.jsonl"))
            .unwrap()
            .lines()
            .count();
    }
    assert_eq!(n, 21, "every line in exactly one shard");
    let merged = dir.path().join("merged");
    ok(&graspbench(&[
        "merge",
        p(&shards[2]),
        p(&shards[0]),
        p(&shards[1]),
        "--out",
        p(&merged),
    ]));
    for f in ["run.json", "grasps.jsonl", "grasps.csv", "summary.json"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
            "{f} differs"
        );
    }
    // A missing shard, or a shard twice, is refused.
    let o = graspbench(&[
        "merge",
        p(&shards[0]),
        p(&shards[1]),
        "--out",
        p(&dir.path().join("x")),
    ]);
    assert!(
        !o.status.success() && String::from_utf8_lossy(&o.stderr).contains("shard 3/3 is missing")
    );
    let o = graspbench(&[
        "merge",
        p(&shards[0]),
        p(&shards[0]),
        p(&shards[1]),
        "--out",
        p(&dir.path().join("y")),
    ]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("again"));
    let o = graspbench(&[
        "eval",
        "--objects",
        "builtin:primitives",
        "--grasps",
        p(&grasps),
        "--out",
        p(&dir.path().join("z")),
        "--shard",
        "4/3",
    ]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("1 <= K <= N"));
}

#[test]
fn regress_passes_identical_runs_and_fails_a_planted_regression() {
    let dir = tempfile::tempdir().unwrap();
    let demo = dir.path().join("demo");
    let grasps = demo_grasps(&demo);
    // strict: its winding-number depths are the placement's (0.15 cm for every `wrap`),
    // so a planted 5 mm is far outside the interval.
    let base = dir.path().join("base");
    ok(&eval_no_sim(&grasps, "strict", &base, &[]));
    let regress = |current: &Path| {
        let junit = dir.path().join("junit.xml");
        let o = graspbench(&[
            "regress",
            "--baseline",
            p(&base),
            "--current",
            p(current),
            "--junit",
            p(&junit),
        ]);
        (o, std::fs::read_to_string(junit).unwrap())
    };

    // The same results: nothing changed.
    let (o, xml) = regress(&base);
    let md = ok(&o);
    assert!(md.contains("PASS"), "{md}");
    assert!(
        xml.contains("<testsuites") && !xml.contains("<failure"),
        "{xml}"
    );

    // Plant a regression: every `wrap` grasp 5 mm deeper.
    let worse = dir.path().join("worse");
    std::fs::create_dir_all(&worse).unwrap();
    for f in ["run.json", "summary.json", "grasps.csv"] {
        std::fs::copy(base.join(f), worse.join(f)).unwrap();
    }
    let mut lines = Vec::new();
    for l in std::fs::read_to_string(base.join("grasps.jsonl"))
        .unwrap()
        .lines()
    {
        let mut r: serde_json::Value = serde_json::from_str(l).unwrap();
        if r["method"] == "wrap" {
            let d = r["max_depth_cm"].as_f64().unwrap();
            r["max_depth_cm"] = serde_json::json!(d + 0.5);
        }
        lines.push(serde_json::to_string(&r).unwrap());
    }
    std::fs::write(worse.join("grasps.jsonl"), lines.join("\n") + "\n").unwrap();
    let (o, xml) = regress(&worse);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let md = String::from_utf8_lossy(&o.stdout);
    assert!(md.contains("FAIL"), "{md}");
    let row = md
        .lines()
        .find(|l| l.contains("wrap") && l.contains("max depth"))
        .unwrap();
    assert!(row.contains("worse"), "{row}");
    assert_eq!(xml.matches("<failure").count(), 1, "{xml}");

    // Within a tolerance of 0.6 cm it is not a regression.
    let tol = dir.path().join("tol.toml");
    std::fs::write(&tol, "[tolerance]\nmax_depth_cm = 0.6\n").unwrap();
    let o = graspbench(&[
        "regress",
        "--baseline",
        p(&base),
        "--current",
        p(&worse),
        "--tolerance",
        p(&tol),
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
}

/// Rewrites a results folder as graspbench wrote it before protocols had versions:
/// no `protocol_version` in run.json or the records, no `version` in the summary's
/// protocol definition (both read as version 1).
fn as_unversioned(dir: &Path) {
    let edit = |name: &str, f: &dyn Fn(&mut serde_json::Value)| {
        let path = dir.join(name);
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        f(&mut v);
        std::fs::write(&path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    };
    edit("run.json", &|v| {
        v.as_object_mut().unwrap().remove("protocol_version");
    });
    if dir.join("summary.json").exists() {
        edit("summary.json", &|v| {
            v["protocol"].as_object_mut().unwrap().remove("version");
        });
    }
    let lines: Vec<String> = std::fs::read_to_string(dir.join("grasps.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let mut r: serde_json::Value = serde_json::from_str(l).unwrap();
            r.as_object_mut().unwrap().remove("protocol_version");
            serde_json::to_string(&r).unwrap()
        })
        .collect();
    std::fs::write(dir.join("grasps.jsonl"), lines.join("\n") + "\n").unwrap();
}

#[test]
fn results_of_an_older_protocol_version_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = demo_grasps(dir.path());
    let eval = |out: &Path, extra: &[&str]| eval_no_sim(&grasps, "grasptta", out, extra);
    let now = dir.path().join("now");
    ok(&eval(&now, &[]));
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(now.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["protocol_version"], 2, "grasptta is at version 2");
    let old = dir.path().join("old");
    ok(&eval(&old, &[]));
    as_unversioned(&old);

    let refused = |o: &Output, what: &str| {
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{what} accepted an older version");
        assert!(
            err.contains("version 1") && err.contains("version 2"),
            "{what}: {err}"
        );
    };
    let o = graspbench(&["regress", "--baseline", p(&old), "--current", p(&now)]);
    refused(&o, "regress");
    // Resuming into the old folder.
    refused(&eval(&old, &[]), "eval (resume)");
    // Merging an old shard with a new one.
    let (s1, s2) = (dir.path().join("s1"), dir.path().join("s2"));
    ok(&eval(&s1, &["--shard", "1/2"]));
    ok(&eval(&s2, &["--shard", "2/2"]));
    as_unversioned(&s1);
    let o = graspbench(&["merge", p(&s1), p(&s2), "--out", p(&dir.path().join("m"))]);
    refused(&o, "merge");
}

/// `report` may show results of two versions of a protocol, never in one table: each
/// version gets its own, its caption naming it (CSV: a `protocol_version` column).
#[test]
fn report_keeps_protocol_versions_in_separate_tables() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = demo_grasps(dir.path());
    let (now, old) = (dir.path().join("now"), dir.path().join("old"));
    ok(&eval_no_sim(&grasps, "grasptta", &now, &[]));
    ok(&eval_no_sim(&grasps, "grasptta", &old, &[]));
    as_unversioned(&old);
    let version = harness::protocol::by_name("grasptta").unwrap().version;
    assert!(version > 1, "an unversioned record reads as version 1");
    let report = |format: &str| {
        ok(&graspbench(&[
            "report",
            p(&now),
            p(&old),
            "--format",
            format,
        ]))
    };
    let md = report("md");
    for v in [version, 1] {
        let caption = format!("Protocol `grasptta` version {v} (graspbench");
        assert_eq!(md.matches(&caption).count(), 1, "{caption}: {md}");
    }
    // LaTeX: a label per table, so that a paper can cite both.
    let tex = report("latex");
    let labels: Vec<&str> = tex.lines().filter(|l| l.starts_with("\\label{")).collect();
    assert_eq!(labels.len(), 2, "{tex}");
    assert_ne!(labels[0], labels[1], "{tex}");
    let csv = report("csv");
    let mut r = csv::Reader::from_reader(csv.as_bytes());
    let col = r
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == "protocol_version");
    let versions: std::collections::BTreeSet<String> = r
        .records()
        .map(|x| x.unwrap()[col.expect("a protocol_version column")].to_string())
        .collect();
    assert_eq!(
        versions,
        ["1".to_string(), version.to_string()].into_iter().collect()
    );
}

#[test]
fn report_reads_a_folder_of_results_folders() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = demo_grasps(dir.path());
    let runs = dir.path().join("runs");
    for protocol in ["strict", "grasptta"] {
        ok(&eval_no_sim(&grasps, protocol, &runs.join(protocol), &[]));
    }
    let whole = ok(&graspbench(&["report", p(&runs)]));
    // The same tables as naming the folders, in the order of their names.
    let named = ok(&graspbench(&[
        "report",
        p(&runs.join("grasptta")),
        p(&runs.join("strict")),
    ]));
    assert_eq!(whole, named);
    assert!(
        whole.contains("grasptta") && whole.contains("strict"),
        "{whole}"
    );
    // A folder with neither a summary nor results folders inside says what to do.
    let o = graspbench(&["report", p(dir.path())]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("no results folder inside"),
        "{err}"
    );
}
