//! Tests of the regression check. Results folders are written here from hand-made
//! per-grasp values with harness's own record types and `summarize`, so the files have
//! the real layout; expected differences are worked out from those values, not read back
//! from the code under test.

use std::path::Path;

use harness::pipeline::{JSONL_FILE, SUMMARY_FILE};
use harness::results::{Figures, GraspResult, SimOutcome, RESULT_SCHEMA};
use harness::summary::{summarize, SUMMARY_SCHEMA};
use reports::load::{load, Results};
use reports::regress::{
    bootstrap_diff_ci, compare, junit, markdown, verdict, Tolerance, Verdict, Verdicts,
};

/// Per-grasp values of one hand-made grasp.
#[derive(Clone, Copy)]
struct Vals {
    max_depth: f64,
    mean_depth: f64,
    volume: f64,
    contact: bool,
    area: f64,
    displacement: f64,
}

/// 12 grasps of one method, spread deterministically (no two equal).
fn sample(offset: f64) -> Vec<Vals> {
    (0..12)
        .map(|i| {
            let t = i as f64;
            Vals {
                max_depth: offset + 0.2 + 0.037 * ((i * 5) % 12) as f64,
                mean_depth: offset + 0.1 + 0.011 * t,
                volume: 1.0 + 0.3 * ((i * 7) % 12) as f64,
                contact: i % 4 != 0,
                area: 0.05 + 0.004 * ((i * 5) % 12) as f64,
                displacement: 1.0 + 0.25 * ((i * 11) % 12) as f64,
            }
        })
        .collect()
}

fn grasp(protocol: &str, method: &str, i: usize, v: Vals) -> GraspResult {
    GraspResult {
        schema: RESULT_SCHEMA.into(),
        version: harness::VERSION.into(),
        protocol: protocol.into(),
        protocol_version: 1,
        id: format!("primitives/sphere/{method}/{i}"),
        object: "primitives/sphere".into(),
        method: method.into(),
        line: i + 1,
        seed: None,
        score: None,
        status: "ok".into(),
        figures: Some(Figures {
            max_depth_cm: v.max_depth,
            mean_depth_cm: v.mean_depth,
            n_inside: 10,
            volume_cm3: v.volume,
            contact: v.contact,
            n_contact: if v.contact { 20 } else { 0 },
            contact_2mm: None,
            contact_area_frac: v.area,
            displacement_cm: Some(v.displacement),
            sim: Some(SimOutcome {
                mode: "legacy".into(),
                engine: "rapier3d".into(),
                failed: false,
                error: None,
                displacement_cm: Some(v.displacement),
                success: Some(v.displacement < 2.0),
                sim_mode: None,
                sim_status: None,
                directions: Vec::new(),
            }),
            contact_vertices: None,
            keypoints_cm: None,
        }),
    }
}

/// Writes `dir/{grasps.jsonl,summary.json}` for the given methods and reads it back.
fn folder(dir: &Path, protocol: &str, methods: &[(&str, Vec<Vals>)]) -> Results {
    folder_with(dir, protocol, methods, |_| {})
}

fn folder_with(
    dir: &Path,
    protocol: &str,
    methods: &[(&str, Vec<Vals>)],
    edit_protocol: impl FnOnce(&mut serde_json::Value),
) -> Results {
    std::fs::create_dir_all(dir).unwrap();
    let grasps: Vec<GraspResult> = methods
        .iter()
        .flat_map(|(m, vs)| {
            vs.iter()
                .enumerate()
                .map(|(i, v)| grasp(protocol, m, i, *v))
        })
        .collect();
    let mut jsonl = String::new();
    for g in &grasps {
        jsonl.push_str(&serde_json::to_string(g).unwrap());
        jsonl.push('\n');
    }
    std::fs::write(dir.join(JSONL_FILE), jsonl).unwrap();
    let mut protocol_value =
        serde_json::to_value(harness::protocol::by_name(protocol).unwrap()).unwrap();
    edit_protocol(&mut protocol_value);
    // Written as JSON (not a `RunSummary` literal) so that fields harness adds with a
    // default do not break these tests; `load` parses it back into a `RunSummary`.
    let summary = serde_json::json!({
        "schema": SUMMARY_SCHEMA,
        "version": harness::VERSION,
        "protocol": protocol_value,
        "units": {},
        "simulation": "off",
        "hand_model": "per record",
        "inputs": {"object_set": "primitives", "objects": "builtin:primitives"},
        "n_grasps": grasps.len(),
        "n_failed": 0,
        "bootstrap": {},
        "methods": summarize(&grasps),
        "warnings": [],
    });
    std::fs::write(
        dir.join(SUMMARY_FILE),
        serde_json::to_vec_pretty(&summary).unwrap(),
    )
    .unwrap();
    load(dir).unwrap()
}

/// `base` with every grasp's max depth `by` cm deeper: a planted regression.
fn deeper(base: &[(&'static str, Vec<Vals>)], by: f64) -> Vec<(&'static str, Vec<Vals>)> {
    let mut cur = base.to_vec();
    for (_, vs) in &mut cur {
        for v in vs {
            v.max_depth += by;
        }
    }
    cur
}

fn two_methods(offset: f64) -> Vec<(&'static str, Vec<Vals>)> {
    vec![("alpha", sample(offset)), ("beta", sample(offset + 0.05))]
}

fn row<'a>(v: &'a Verdicts, method: &str, figure: &str) -> &'a reports::regress::Row {
    v.rows()
        .find(|r| r.method == method && r.figure == figure)
        .unwrap_or_else(|| panic!("no row {method} {figure}"))
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Figures these folders have: contact_2mm and score are absent (none set); `failed`
/// (the failure rate) every cell has.
const FIGS: &[&str] = &[
    "max_depth_cm",
    "mean_depth_cm",
    "volume_cm3",
    "contact",
    "contact_area_frac",
    "displacement_cm",
    "sim_success",
    "failed",
];

#[test]
fn identical_inputs_are_all_same() {
    let tmp = tempfile::tempdir().unwrap();
    let b = folder(&tmp.path().join("old"), "strict", &two_methods(0.0));
    let c = folder(&tmp.path().join("new"), "strict", &two_methods(0.0));
    let v = compare(&[b], &[c], &Tolerance::default()).unwrap();
    assert_eq!(v.groups.len(), 1);
    assert_eq!(v.groups[0].protocol, "strict");
    assert_eq!(v.groups[0].object_set, "primitives");
    assert_eq!(v.rows().count(), 2 * FIGS.len());
    for r in v.rows() {
        assert_eq!(r.verdict, Verdict::Same, "{} {}", r.method, r.figure);
        assert_eq!(r.difference, Some(0.0));
        let [lo, hi] = r.ci95.unwrap();
        assert!(lo <= 0.0 && hi >= 0.0);
    }
    assert!(!v.regressed());
    let md = markdown(&v);
    assert!(md.lines().next().unwrap().contains("PASS"), "{md}");
    assert!(
        md.contains("0 worse, 0 missing, 0 better, 16 same, 0 new"),
        "{md}"
    );
}

#[test]
fn planted_regression_is_worse() {
    let tmp = tempfile::tempdir().unwrap();
    let base = two_methods(0.0);
    let cur = deeper(&base, 0.5);
    let b = folder(&tmp.path().join("old"), "strict", &base);
    let c = folder(&tmp.path().join("new"), "strict", &cur);
    let v = compare(&[b], &[c], &Tolerance::default()).unwrap();
    for m in ["alpha", "beta"] {
        let r = row(&v, m, "max_depth_cm");
        assert_eq!(r.verdict, Verdict::Worse);
        assert!((r.difference.unwrap() - 0.5).abs() < 1e-9);
        let [lo, hi] = r.ci95.unwrap();
        assert!(lo > 0.0 && lo < 0.5 && hi > 0.5, "{lo} {hi}");
        for f in FIGS.iter().filter(|f| **f != "max_depth_cm") {
            assert_eq!(row(&v, m, f).verdict, Verdict::Same, "{m} {f}");
        }
    }
    assert!(v.regressed());
    assert_eq!(v.counts().worse, 2);
    let md = markdown(&v);
    let first = md.lines().next().unwrap();
    assert!(first.contains("FAIL") && first.contains("2 worse"), "{md}");
    assert!(md.contains("| alpha | max depth (cm) ↓ |"), "{md}");
    assert!(md.contains("+0.500 ["), "{md}");
    assert!(md.contains("✗ worse"), "{md}");
    assert!(md.contains("graspbench 0.1.0") || md.contains(harness::VERSION));
}

#[test]
fn one_more_failed_grasp_is_worse() {
    // A grasp that could not be scored is a bug, not noise: one of 12 failing where none
    // did fails the check (rate 0 -> 1/12), though the interval of a 0/1 sample that
    // small would not; the same rate again is `same`, a lower one `better`.
    let tmp = tempfile::tempdir().unwrap();
    let base = two_methods(0.0);
    let b = folder(&tmp.path().join("old"), "strict", &base);
    let mut c = folder(&tmp.path().join("new"), "strict", &base);
    let g = c.grasps.iter_mut().find(|g| g.method == "beta").unwrap();
    g.status = "error: hand.hand_pose has 44 values".into();
    g.figures = None;
    let v = compare(
        std::slice::from_ref(&b),
        std::slice::from_ref(&c),
        &Tolerance::default(),
    )
    .unwrap();
    let r = row(&v, "beta", "failed");
    assert_eq!(r.verdict, Verdict::Worse);
    assert!((r.difference.unwrap() - 1.0 / 12.0).abs() < 1e-12);
    assert_eq!(row(&v, "alpha", "failed").verdict, Verdict::Same);
    assert!(v.regressed());
    assert!(junit(&v).contains("failed worse: +0.083"), "{}", junit(&v));
    let tol = Tolerance::parse("[tolerance]\nfailed = 0.1\n", "t.toml").unwrap();
    assert_eq!(
        row(
            &compare(std::slice::from_ref(&b), std::slice::from_ref(&c), &tol).unwrap(),
            "beta",
            "failed"
        )
        .verdict,
        Verdict::Same
    );
    let v = compare(&[c], &[b], &Tolerance::default()).unwrap();
    assert_eq!(row(&v, "beta", "failed").verdict, Verdict::Better);
}

#[test]
fn improvement_is_better() {
    let tmp = tempfile::tempdir().unwrap();
    let base = two_methods(0.0);
    let mut cur = base.clone();
    for (_, vs) in &mut cur {
        for v in vs {
            v.displacement -= 2.0; // lower is better (spread ~0.9 cm: needs a clear change)
            v.area += 0.1; // higher is better
        }
    }
    let b = folder(&tmp.path().join("old"), "grasptta", &base);
    let c = folder(&tmp.path().join("new"), "grasptta", &cur);
    let v = compare(&[b], &[c], &Tolerance::default()).unwrap();
    for m in ["alpha", "beta"] {
        let d = row(&v, m, "displacement_cm");
        assert_eq!(d.verdict, Verdict::Better);
        assert!((d.difference.unwrap() + 2.0).abs() < 1e-9);
        let a = row(&v, m, "contact_area_frac");
        assert_eq!(a.verdict, Verdict::Better);
        assert!((a.difference.unwrap() - 0.1).abs() < 1e-9);
        assert_eq!(row(&v, m, "max_depth_cm").verdict, Verdict::Same);
    }
    assert!(!v.regressed());
    assert!(markdown(&v).starts_with("**Regression check: PASS**"));
}

#[test]
fn worse_in_the_higher_direction() {
    let tmp = tempfile::tempdir().unwrap();
    let base = two_methods(0.0);
    let mut cur = base.clone();
    for v in &mut cur[0].1 {
        v.area -= 0.05;
    }
    let b = folder(&tmp.path().join("old"), "strict", &base);
    let c = folder(&tmp.path().join("new"), "strict", &cur);
    let v = compare(&[b], &[c], &Tolerance::default()).unwrap();
    assert_eq!(
        row(&v, "alpha", "contact_area_frac").verdict,
        Verdict::Worse
    );
    assert_eq!(row(&v, "beta", "contact_area_frac").verdict, Verdict::Same);
    assert!(v.regressed());
}

#[test]
fn tolerance_absorbs_a_smaller_change() {
    let tmp = tempfile::tempdir().unwrap();
    let base = two_methods(0.0);
    let cur = deeper(&base, 0.5);
    let b = folder(&tmp.path().join("old"), "strict", &base);
    let c = folder(&tmp.path().join("new"), "strict", &cur);
    let (b, c) = (vec![b], vec![c]);

    let tol_file = tmp.path().join("tol.toml");
    std::fs::write(
        &tol_file,
        "[tolerance]\nmax_depth_cm = 0.6\nvolume_cm3 = 0.5\n",
    )
    .unwrap();
    let tol = Tolerance::load(&tol_file).unwrap();
    let v = compare(&b, &c, &tol).unwrap();
    assert_eq!(row(&v, "alpha", "max_depth_cm").verdict, Verdict::Same);
    assert_eq!(row(&v, "alpha", "max_depth_cm").tolerance, 0.6);
    assert!(!v.regressed());

    // Smaller than the change: still worse.
    let tol = Tolerance::parse("[tolerance]\nmax_depth_cm = 0.4\n", "inline").unwrap();
    assert!(compare(&b, &c, &tol).unwrap().regressed());

    // Relative: alpha's baseline max-depth mean, worked out from `sample(0)`.
    let alpha: Vec<f64> = sample(0.0).iter().map(|v| v.max_depth).collect();
    let m = mean(&alpha);
    // 0.5 / m is the relative change; allow 10% more (same) or 10% less (worse).
    let rel = |f: f64| {
        Tolerance::parse(
            &format!("[relative]\nmax_depth_cm = {}\n", f * 0.5 / m),
            "inline",
        )
        .unwrap()
    };
    let v = compare(&b, &c, &rel(1.1)).unwrap();
    let r = row(&v, "alpha", "max_depth_cm");
    assert!((r.tolerance - 1.1 * 0.5).abs() < 1e-9);
    assert_eq!(r.verdict, Verdict::Same);
    let v = compare(&b, &c, &rel(0.9)).unwrap();
    assert_eq!(row(&v, "alpha", "max_depth_cm").verdict, Verdict::Worse);
    // Both given: the larger allowance applies.
    let tol = Tolerance::parse(
        "[tolerance]\nmax_depth_cm = 0.1\n[relative]\nmax_depth_cm = 10.0\n",
        "inline",
    )
    .unwrap();
    assert!((tol.allowed("max_depth_cm", 0.3) - 3.0).abs() < 1e-12);
    assert!((tol.allowed("max_depth_cm", 0.001) - 0.1).abs() < 1e-12);
    assert_eq!(tol.allowed("volume_cm3", 5.0), 0.0);
}

#[test]
fn tolerance_file_errors_name_file_and_key() {
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("tol.toml");
    std::fs::write(&f, "[tolerance]\nmax_depth_cm = 0.05\nmax_dept_cm = 0.1\n").unwrap();
    let e = format!("{:#}", Tolerance::load(&f).unwrap_err());
    assert!(e.contains("max_dept_cm"), "{e}");
    assert!(e.contains(&f.display().to_string()), "{e}");

    std::fs::write(&f, "[tolerances]\nmax_depth_cm = 0.05\n").unwrap();
    let e = format!("{:#}", Tolerance::load(&f).unwrap_err());
    assert!(
        e.contains("tolerances") && e.contains(&f.display().to_string()),
        "{e}"
    );

    std::fs::write(&f, "[relative]\ndisplacement_cm = -0.1\n").unwrap();
    let e = format!("{:#}", Tolerance::load(&f).unwrap_err());
    assert!(e.contains("displacement_cm"), "{e}");

    std::fs::write(&f, "[tolerance]\nvolume_cm3 = \"big\"\n").unwrap();
    assert!(Tolerance::load(&f).is_err());

    // Integers are numbers too.
    std::fs::write(&f, "[tolerance]\nvolume_cm3 = 1\n").unwrap();
    assert_eq!(Tolerance::load(&f).unwrap().absolute["volume_cm3"], 1.0);
}

#[test]
fn difference_interval_on_a_hand_made_sample() {
    let b = [1.0, 2.0, 3.0, 4.0, 5.0];
    let c = [2.0, 4.0, 6.0, 8.0, 10.0, 12.0];
    let truth = mean(&c) - mean(&b); // 7 - 3 = 4
    assert_eq!(truth, 4.0);
    let [lo, hi] = bootstrap_diff_ci(&b, &c, 1000, 7);
    assert!(lo < truth && truth < hi, "{lo} {hi}");
    // Bounded by the most extreme resamples: all min(c) vs all max(b), and vice versa.
    assert!(lo >= 2.0 - 5.0 && hi <= 12.0 - 1.0, "{lo} {hi}");
    // Deterministic.
    assert_eq!(bootstrap_diff_ci(&b, &c, 1000, 7), [lo, hi]);
    // Constant samples: no spread.
    assert_eq!(bootstrap_diff_ci(&[2.0; 3], &[2.5; 4], 1000, 7), [0.5, 0.5]);

    // Large samples: half-width close to 1.96 * sqrt(var_b / n_b + var_c / n_c).
    let mut x = 12345u64;
    let mut uniform = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    let b: Vec<f64> = (0..800).map(|_| uniform()).collect(); // var 1/12
    let c: Vec<f64> = (0..600).map(|_| 3.0 * uniform() + 0.2).collect(); // var 9/12
    let [lo, hi] = bootstrap_diff_ci(
        &b,
        &c,
        harness::summary::BOOTSTRAP_RESAMPLES,
        harness::summary::BOOTSTRAP_SEED,
    );
    let half = 1.96 * (1.0 / 12.0 / 800.0 + 9.0 / 12.0 / 600.0f64).sqrt();
    assert!(
        ((hi - lo) / 2.0 - half).abs() < 0.15 * half,
        "{lo} {hi} {half}"
    );
    let truth = mean(&c) - mean(&b);
    assert!(lo < truth && truth < hi);
}

#[test]
fn compare_is_deterministic_and_matches_hand_means() {
    let tmp = tempfile::tempdir().unwrap();
    let base = two_methods(0.0);
    let mut cur = base.clone();
    // Uneven change: +0.1 on every other grasp of alpha's volume.
    for (i, v) in cur[0].1.iter_mut().enumerate() {
        if i % 2 == 0 {
            v.volume += 0.1;
        }
    }
    let b = vec![folder(&tmp.path().join("old"), "strict", &base)];
    let c = vec![folder(&tmp.path().join("new"), "strict", &cur)];
    let v1 = compare(&b, &c, &Tolerance::default()).unwrap();
    let v2 = compare(&b, &c, &Tolerance::default()).unwrap();
    assert_eq!(v1, v2);
    assert_eq!(markdown(&v1), markdown(&v2));
    assert_eq!(junit(&v1), junit(&v2));

    let bv: Vec<f64> = base[0].1.iter().map(|v| v.volume).collect();
    let cv: Vec<f64> = cur[0].1.iter().map(|v| v.volume).collect();
    let r = row(&v1, "alpha", "volume_cm3");
    assert!((r.difference.unwrap() - 0.05).abs() < 1e-9);
    assert!((r.baseline.as_ref().unwrap().mean - mean(&bv)).abs() < 1e-12);
    assert!((r.current.as_ref().unwrap().mean - mean(&cv)).abs() < 1e-12);
    assert_eq!(r.baseline.as_ref().unwrap().n, 12);
    // The interval is the bootstrap of those very values with the summary's seed.
    assert_eq!(
        r.ci95.unwrap(),
        bootstrap_diff_ci(
            &bv,
            &cv,
            harness::summary::BOOTSTRAP_RESAMPLES,
            harness::summary::BOOTSTRAP_SEED
        )
    );
    let [lo, hi] = r.ci95.unwrap();
    assert!(lo < 0.05 && 0.05 < hi);
    // A volume spread of 3.3 cm^3 drowns a 0.05 change: same.
    assert_eq!(r.verdict, Verdict::Same);
}

#[test]
fn verdict_rule() {
    use harness::figures::Better::{Higher, Lower};
    assert_eq!(verdict(Lower, 0.3, [0.1, 0.5], 0.0), Verdict::Worse);
    assert_eq!(verdict(Lower, 0.3, [0.1, 0.5], 0.3), Verdict::Same);
    assert_eq!(verdict(Lower, 0.3, [-0.1, 0.5], 0.0), Verdict::Same);
    assert_eq!(verdict(Lower, -0.3, [-0.5, -0.1], 0.0), Verdict::Better);
    assert_eq!(verdict(Higher, -0.3, [-0.5, -0.1], 0.0), Verdict::Worse);
    assert_eq!(verdict(Higher, 0.3, [0.1, 0.5], 0.2), Verdict::Better);
    assert_eq!(verdict(Higher, 0.3, [0.1, 0.5], 0.4), Verdict::Same);
    assert_eq!(verdict(Lower, 0.0, [0.0, 0.0], 0.0), Verdict::Same);
}

#[test]
fn missing_and_new_methods() {
    let tmp = tempfile::tempdir().unwrap();
    let b = folder(
        &tmp.path().join("old"),
        "strict",
        &[("alpha", sample(0.0)), ("beta", sample(0.0))],
    );
    let c = folder(
        &tmp.path().join("new"),
        "strict",
        &[("alpha", sample(0.0)), ("gamma", sample(0.0))],
    );
    let v = compare(&[b], std::slice::from_ref(&c), &Tolerance::default()).unwrap();
    let n = FIGS.len();
    let counts = v.counts();
    assert_eq!((counts.same, counts.missing, counts.new), (n, n, n));
    assert!(row(&v, "beta", "max_depth_cm").method_absent);
    assert_eq!(row(&v, "gamma", "volume_cm3").verdict, Verdict::New);
    assert!(
        v.regressed(),
        "a method missing from the current run is a regression"
    );
    assert!(markdown(&v).contains("method absent"));

    // Only new methods: not a regression.
    let only_alpha = folder(
        &tmp.path().join("old2"),
        "strict",
        &[("alpha", sample(0.0))],
    );
    let v = compare(&[only_alpha], &[c], &Tolerance::default()).unwrap();
    assert_eq!((v.counts().same, v.counts().new), (n, n));
    assert!(!v.regressed());
    assert!(markdown(&v).contains("new method"));
}

#[test]
fn several_folders_per_side_match_by_protocol() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path();
    let mut worse = two_methods(0.0);
    for v in &mut worse[1].1 {
        v.mean_depth += 0.2;
    }
    let b = vec![
        folder(&p.join("old/strict"), "strict", &two_methods(0.0)),
        folder(&p.join("old/grasptta"), "grasptta", &two_methods(0.0)),
    ];
    // Listed in the other order.
    let c = vec![
        folder(&p.join("new/grasptta"), "grasptta", &worse),
        folder(&p.join("new/strict"), "strict", &two_methods(0.0)),
    ];
    let v = compare(&b, &c, &Tolerance::default()).unwrap();
    let protocols: Vec<&str> = v.groups.iter().map(|g| g.protocol.as_str()).collect();
    assert_eq!(protocols, ["grasptta", "strict"]);
    let worse: Vec<(&str, &str, &str)> = v
        .groups
        .iter()
        .flat_map(|g| g.rows.iter().map(move |r| (g, r)))
        .filter(|(_, r)| r.verdict == Verdict::Worse)
        .map(|(g, r)| (g.protocol.as_str(), r.method.as_str(), r.figure.as_str()))
        .collect();
    assert_eq!(worse, [("grasptta", "beta", "mean_depth_cm")]);
    let md = markdown(&v);
    assert!(md.contains("### Protocol `strict`") && md.contains("### Protocol `grasptta`"));

    // The same cell twice on one side is ambiguous.
    let dup = vec![
        folder(&p.join("dup/a"), "strict", &two_methods(0.0)),
        folder(&p.join("dup/b"), "strict", &two_methods(0.0)),
    ];
    let e = format!(
        "{:#}",
        compare(&dup, &c, &Tolerance::default()).unwrap_err()
    );
    assert!(e.contains("dup/a") && e.contains("dup/b"), "{e}");
}

#[test]
fn protocol_mismatch_names_both_folders() {
    let tmp = tempfile::tempdir().unwrap();
    let b = folder(&tmp.path().join("old"), "strict", &two_methods(0.0));
    let c = folder(&tmp.path().join("new"), "grasptta", &two_methods(0.0));
    let e = format!(
        "{:#}",
        compare(std::slice::from_ref(&b), &[c], &Tolerance::default()).unwrap_err()
    );
    assert!(e.contains("mismatch"), "{e}");
    assert!(e.contains(&b.dir.display().to_string()), "{e}");
    assert!(
        e.contains(&tmp.path().join("new").display().to_string()),
        "{e}"
    );

    // Same name, different definition.
    let c = folder_with(&tmp.path().join("new2"), "strict", &two_methods(0.0), |p| {
        p["contact_m"] = serde_json::json!(0.01);
    });
    let e = format!(
        "{:#}",
        compare(std::slice::from_ref(&b), &[c], &Tolerance::default()).unwrap_err()
    );
    assert!(e.contains("contact_m"), "{e}");
    assert!(e.contains(&b.dir.display().to_string()), "{e}");
    assert!(
        e.contains(&tmp.path().join("new2").display().to_string()),
        "{e}"
    );
}

/// Checks that every tag is closed in order and that no raw `<`/`&` sits in text or
/// attributes; returns the names of the opened elements.
fn check_xml(xml: &str) -> Vec<String> {
    let body = xml
        .strip_prefix("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n")
        .expect("XML declaration");
    let mut stack: Vec<String> = Vec::new();
    let mut opened = Vec::new();
    let mut rest = body;
    while let Some(start) = rest.find('<') {
        let text = &rest[..start];
        assert!(!text.contains('>'), "raw > in text {text:?}");
        check_entities(text);
        let end = rest[start..].find('>').expect("unclosed tag") + start;
        let tag = &rest[start + 1..end];
        assert!(!tag.contains('<'), "raw < in tag {tag:?}");
        // Attribute values: no raw quotes possible inside "..." by construction of the split.
        check_entities(tag);
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(stack.pop().as_deref(), Some(name), "mismatched </{name}>");
        } else {
            let name = tag
                .split_whitespace()
                .next()
                .unwrap()
                .trim_end_matches('/')
                .to_string();
            opened.push(name.clone());
            if !tag.ends_with('/') {
                stack.push(name);
            }
            assert_eq!(
                tag.matches('"').count() % 2,
                0,
                "unbalanced quotes in {tag:?}"
            );
        }
        rest = &rest[end + 1..];
    }
    assert!(rest.trim().is_empty());
    assert!(stack.is_empty(), "unclosed {stack:?}");
    opened
}

fn check_entities(s: &str) {
    for (i, _) in s.match_indices('&') {
        let ent = &s[i..s[i..].find(';').map(|j| i + j + 1).expect("bare &")];
        assert!(
            ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;", "&#10;", "&#13;", "&#9;"].contains(&ent),
            "bad entity {ent}"
        );
    }
}

fn attr<'a>(xml: &'a str, element: &str, name: &str) -> &'a str {
    let at = xml.find(&format!("<{element} ")).unwrap();
    let key = format!(" {name}=\"");
    let s = at + xml[at..].find(&key).unwrap() + key.len();
    &xml[s..s + xml[s..].find('"').unwrap()]
}

#[test]
fn junit_counts_and_escaping() {
    let tmp = tempfile::tempdir().unwrap();
    let odd = "a<b>&\"c'";
    let base = vec![
        ("alpha", sample(0.0)),
        ("beta", sample(0.0)),
        (odd, sample(0.0)),
    ];
    let mut cur = vec![("alpha", sample(0.0)), (odd, sample(0.0))];
    for v in &mut cur[0].1 {
        v.max_depth += 0.5;
    }
    for v in &mut cur[1].1 {
        v.volume += 10.0;
    }
    let b = folder(&tmp.path().join("old"), "strict", &base);
    let c = folder(&tmp.path().join("new"), "strict", &cur);
    let v = compare(&[b], &[c], &Tolerance::default()).unwrap();
    let xml = junit(&v);
    let elements = check_xml(&xml);
    let n = |e: &str| elements.iter().filter(|x| *x == e).count();
    // 3 methods x 7 figures; beta missing (7), alpha max depth and odd volume worse (2).
    assert_eq!(n("testsuites"), 1);
    assert_eq!(n("testsuite"), 3);
    assert_eq!(n("testcase"), 3 * FIGS.len());
    assert_eq!(n("failure"), FIGS.len() + 2);
    assert_eq!(
        attr(&xml, "testsuites", "tests"),
        (3 * FIGS.len()).to_string()
    );
    assert_eq!(
        attr(&xml, "testsuites", "failures"),
        (FIGS.len() + 2).to_string()
    );
    assert!(xml.contains("a&lt;b&gt;&amp;&quot;c&apos;"), "{xml}");
    assert!(!xml.contains(odd));
    assert!(xml.contains("testsuite name=\"strict/primitives/alpha\""));
    assert!(xml.contains("method `beta` is missing"));
    assert!(xml.contains("type=\"worse\""));
    // Markdown escapes the table separator only; the odd name still shows.
    assert!(markdown(&v).contains("| a<b>&\"c' | volume (cm^3) ↓ |"));
}
