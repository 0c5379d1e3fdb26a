//! Tests of the plots. Expected values are worked out by hand (quartiles), by a sort done
//! here (thumbnail order) or from the construction of the input (contact maps).

use std::path::{Path, PathBuf};

use harness::hand::{hand_model, poses, HandContext, HandMesh};
use harness::ObjectSet;
use harness::Side;
use reports::load::{load, Results};
use reports::plot::{
    self, box_stats, contact_colours, contact_probability, displacement_bin, displacement_counts,
    quantile_sorted, ramp, Format, ThumbnailOptions,
};
use serde_json::json;

/// A grasp result line with the given figures (others fixed), status ok.
fn line(
    protocol: &str,
    id: &str,
    method: &str,
    depth: f64,
    disp: Option<f64>,
    contact: Option<&[u32]>,
) -> String {
    let mut v = json!({
        "schema": "graspbench.result/v1",
        "version": "0.1.0",
        "protocol": protocol,
        "id": id,
        "object": "primitives/sphere",
        "method": method,
        "line": 1,
        "status": "ok",
        "max_depth_cm": depth,
        "mean_depth_cm": depth / 2.0,
        "n_inside": 1,
        "volume_cm3": 1.0,
        "contact": true,
        "n_contact": 1,
        "contact_area_frac": 0.1,
        "displacement_cm": disp,
    });
    if let Some(c) = contact {
        v["contact_vertices"] = json!(c);
    }
    v.to_string()
}

/// Writes a results folder (`grasps.jsonl` + `summary.json`) and loads it.
fn folder(dir: &Path, protocol: &str, lines: &[String], grasps: &str) -> Results {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("grasps.jsonl"), lines.join("\n") + "\n").unwrap();
    let summary = json!({
        "schema": "graspbench.summary/v1",
        "version": "0.1.0",
        "protocol": {"name": protocol},
        "units": {},
        "simulation": "off",
        "hand_model": "per record",
        "inputs": {"grasps": grasps, "objects": "builtin:primitives", "object_set": "primitives"},
        "n_grasps": lines.len(),
        "n_failed": 0,
        "bootstrap": {},
        "methods": {},
        "warnings": [],
    });
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
    load(dir).unwrap()
}

/// Two methods with known depths and displacements.
fn sample(dir: &Path, protocol: &str) -> Results {
    let a: Vec<String> = (0..10)
        .map(|i| {
            let d = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 100.0][i];
            line(protocol, &format!("a{i}"), "alpha", d, Some(d * 0.3), None)
        })
        .collect();
    let b: Vec<String> = (0..4)
        .map(|i| {
            line(
                protocol,
                &format!("b{i}"),
                "beta",
                0.5 * i as f64,
                Some(150.0),
                None,
            )
        })
        .collect();
    folder(dir, protocol, &[a, b].concat(), "grasps.jsonl")
}

#[test]
fn quartiles_match_hand_computed_values() {
    // numpy.percentile(x, [25, 50, 75]) with linear interpolation: h = (n-1) p.
    let s = box_stats(&[9.0, 2.0, 100.0, 4.0, 5.0, 6.0, 7.0, 8.0, 1.0, 3.0]).unwrap();
    // n = 10: h = 2.25 -> 3 + 0.25 = 3.25; h = 4.5 -> 5.5; h = 6.75 -> 7.75.
    assert_eq!((s.q1, s.median, s.q3), (3.25, 5.5, 7.75));
    // IQR 4.5, fences -3.5 and 14.5: whiskers at 1 and 9, 100 is an outlier.
    assert_eq!((s.whisker_low, s.whisker_high), (1.0, 9.0));
    assert_eq!(s.outliers, vec![100.0]);
    assert_eq!(s.n, 10);

    let s = box_stats(&[4.0, 1.0, 3.0, 2.0]).unwrap();
    assert_eq!((s.q1, s.median, s.q3), (1.75, 2.5, 3.25));
    assert!(s.outliers.is_empty());

    let s = box_stats(&[5.0, f64::NAN]).unwrap();
    assert_eq!((s.q1, s.median, s.q3, s.n), (5.0, 5.0, 5.0, 1));
    assert!(box_stats(&[]).is_none());
    assert_eq!(quantile_sorted(&[0.0, 10.0], 0.3), 3.0);
}

#[test]
fn displacement_bins_are_fixed() {
    assert_eq!(displacement_bin(0.0), 0);
    assert_eq!(displacement_bin(0.49), 0);
    assert_eq!(displacement_bin(0.5), 1);
    assert_eq!(displacement_bin(4.99), 3);
    assert_eq!(displacement_bin(5.0), 4);
    assert_eq!(displacement_bin(100.0), 8);
    assert_eq!(displacement_bin(1e6), 8);
    assert_eq!(displacement_bin(-1.0), 0);
    assert_eq!(
        displacement_counts(&[0.1, 0.2, 1.5, 300.0, f64::NAN]),
        vec![2, 0, 1, 0, 0, 0, 0, 0, 1]
    );
}

#[test]
fn format_from_extension() {
    assert_eq!(
        Format::from_path(Path::new("a/b.PNG")).unwrap(),
        Format::Png
    );
    assert_eq!(Format::from_path(Path::new("b.svg")).unwrap(), Format::Svg);
    assert!(Format::from_path(Path::new("b.pdf")).is_err());
}

#[test]
fn groups_label_by_set_when_protocols_mix() {
    let t = tempfile::tempdir().unwrap();
    let s = sample(&t.path().join("s"), "strict");
    let g = sample(&t.path().join("g"), "grasptta");
    let one = plot::groups(std::slice::from_ref(&s), "max_depth_cm");
    let labels: Vec<&str> = one.iter().map(|g| g.label.as_str()).collect();
    assert_eq!(labels, ["alpha", "beta"]);
    assert_eq!(one[1].values, vec![0.0, 0.5, 1.0, 1.5]);
    let both = plot::groups(&[s, g], "max_depth_cm");
    let labels: Vec<&str> = both.iter().map(|g| g.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "grasptta/alpha",
            "grasptta/beta",
            "strict/alpha",
            "strict/beta"
        ]
    );
}

/// Checks that every opened tag is closed in order (a small well-formedness check).
fn assert_well_formed(svg: &str) {
    let body = svg.trim_start();
    let body = match body.strip_prefix("<?xml") {
        Some(rest) => &rest[rest.find("?>").unwrap() + 2..],
        None => body,
    };
    let mut stack: Vec<String> = vec![];
    let mut rest = body;
    while let Some(i) = rest.find('<') {
        let j = rest[i..].find('>').expect("unclosed tag") + i;
        let tag = &rest[i + 1..j];
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.trim()),
                "mismatched </{name}>"
            );
        } else if !tag.ends_with('/') && !tag.starts_with('!') {
            let name = tag.split_whitespace().next().unwrap().to_string();
            stack.push(name);
        }
        rest = &rest[j + 1..];
    }
    assert!(stack.is_empty(), "unclosed: {stack:?}");
    assert!(body.trim_start().starts_with("<svg"));
}

#[test]
fn distribution_png_and_svg() {
    let t = tempfile::tempdir().unwrap();
    let s = sample(&t.path().join("s"), "strict");
    let sets = [s];
    let png = plot::distribution(&sets, "max_depth_cm", Format::Png).unwrap();
    let img = image::load_from_memory(&png).unwrap();
    assert_eq!((img.width(), img.height()), (640, 480));
    assert_eq!(
        png,
        plot::distribution(&sets, "max_depth_cm", Format::Png).unwrap()
    );

    let svg = plot::distribution(&sets, "max_depth_cm", Format::Svg).unwrap();
    assert_eq!(
        svg,
        plot::distribution(&sets, "max_depth_cm", Format::Svg).unwrap()
    );
    let svg = String::from_utf8(svg).unwrap();
    assert_well_formed(&svg);
    assert!(svg.contains("max depth (cm)"), "axis label missing");
    assert!(svg.contains("protocol strict"), "protocol missing");
    assert!(svg.contains("graspbench 0.1.0"), "version missing");
    assert!(svg.contains("alpha (n=10)") && svg.contains("beta (n=4)"));

    assert!(plot::distribution(&sets, "no_such", Format::Png).is_err());
}

/// Two versions of one protocol are never pooled into one box: each gets its own,
/// named with its version, and the title lists both, with the engine.
#[test]
fn two_versions_of_a_protocol_are_plotted_apart() {
    let t = tempfile::tempdir().unwrap();
    let mut new = sample(&t.path().join("new"), "strict");
    new.summary.protocol["version"] = json!(3);
    new.summary.simulation = json!({"engine": "rapier3d 0.36.1"});
    let old = sample(&t.path().join("old"), "strict");
    let sets = [new, old];
    let svg = plot::distribution(&sets, "max_depth_cm", Format::Svg).unwrap();
    let svg = String::from_utf8(svg).unwrap();
    for label in ["strict v3/alpha (n=10)", "strict v1/alpha (n=10)"] {
        assert!(svg.contains(label), "{label} missing: {svg}");
    }
    assert!(
        svg.contains("protocols strict v1, strict v3 · rapier3d 0.36.1 · graspbench 0.1.0"),
        "{svg}"
    );
    // One version alone: no prefix, the methods pooled by name as before.
    let one = plot::distribution(&sets[..1], "max_depth_cm", Format::Svg).unwrap();
    assert!(String::from_utf8(one).unwrap().contains("alpha (n=10)"));
}

#[test]
fn histogram_png_and_svg() {
    let t = tempfile::tempdir().unwrap();
    let sets = [
        sample(&t.path().join("s"), "strict"),
        sample(&t.path().join("g"), "grasptta"),
    ];
    let png = plot::displacement_histogram(&sets, Format::Png).unwrap();
    let img = image::load_from_memory(&png).unwrap();
    assert_eq!((img.width(), img.height()), (800, 480));
    assert_eq!(
        png,
        plot::displacement_histogram(&sets, Format::Png).unwrap()
    );
    let svg = String::from_utf8(plot::displacement_histogram(&sets, Format::Svg).unwrap()).unwrap();
    assert_well_formed(&svg);
    assert!(svg.contains("protocols grasptta v1, strict v1"), "{svg}");
    assert!(svg.contains("strict/beta (n=4)"));
    assert!(svg.contains("displacement (cm)"));

    // No displacement at all: an error naming the folder.
    let d = t.path().join("nosim");
    let r = folder(
        &d,
        "strict",
        &[line("strict", "x", "m", 1.0, None, None)],
        "g.jsonl",
    );
    let e = plot::displacement_histogram(&[r], Format::Png).unwrap_err();
    assert!(e.to_string().contains("nosim"), "{e}");
}

fn flat_hand() -> HandMesh {
    let spec = poses::named("flat", "open", Side::Right).unwrap();
    hand_model("open")
        .unwrap()
        .build(&spec, &HandContext::default())
        .unwrap()
}

#[test]
fn contact_map_paints_the_touched_vertices() {
    let hand = flat_hand();
    let n = hand.vertices.len();
    // Every vertex of the first finger-ish block of indices, in every grasp.
    let s: Vec<u32> = (0..n as u32).filter(|v| v % 7 == 0).collect();
    let half: Vec<u32> = vec![1, 1, 2];
    let t = tempfile::tempdir().unwrap();
    let lines = vec![
        line("strict", "g1", "m", 0.1, None, Some(&s)),
        line(
            "strict",
            "g2",
            "m",
            0.1,
            None,
            Some(&[s.clone(), half.clone()].concat()),
        ),
        line("strict", "g3", "m", 0.1, None, Some(&s)),
        line("strict", "g4", "m", 0.1, None, Some(&s)),
        line("strict", "o1", "other", 0.1, None, Some(&[3])),
    ];
    let r = folder(&t.path().join("cm"), "strict", &lines, "g.jsonl");
    let cp = contact_probability(&r, "m", n).unwrap();
    assert_eq!(cp.n_grasps, 4);
    for v in 0..n {
        let expected = if v % 7 == 0 {
            1.0
        } else if v == 1 || v == 2 {
            0.25 // one grasp of four (vertex 1 listed twice there counts once)
        } else {
            0.0
        };
        assert_eq!(cp.probability[v], expected, "vertex {v}");
    }
    let colours = contact_colours(&cp.probability);
    let one = ramp(1.0);
    for (v, c) in colours.iter().enumerate() {
        assert_eq!(*c == one, v % 7 == 0, "vertex {v}");
    }
    assert_eq!(ramp(0.0), [225, 225, 225]);
    assert_eq!(ramp(1.0), [128, 0, 38]);
    assert_eq!(ramp(2.0), ramp(1.0));
    assert_eq!(ramp(f64::NAN), ramp(0.0));

    let img = plot::contact_map(&r, "m", &hand).unwrap();
    assert_eq!(img, plot::contact_map(&r, "m", &hand).unwrap());
    // The two 320 px views with 8 px between them; title and colour bar strips.
    assert_eq!(img.dimensions(), (648, 30 + 320 + 64));
    // Shaded "probability 1" pixels: red dominant, as the ramp's end.
    let reds = img
        .pixels()
        .filter(|p| p[0] > 60 && p[1] < 20 && p[2] < 40 && p[0] > 2 * p[2])
        .count();
    assert!(reds > 200, "{reds} dark-red pixels");
    let png = plot::encode_image(&img, Format::Png).unwrap();
    assert_eq!(image::load_from_memory(&png).unwrap().width(), 648);
    let svg = String::from_utf8(plot::encode_image(&img, Format::Svg).unwrap()).unwrap();
    assert_well_formed(&svg);
    assert!(svg.contains("data:image/png;base64,iVBORw0KGgo"));

    // A protocol that keeps no contact vertices: an error naming the folder.
    let g = folder(
        &t.path().join("legacy"),
        "grasptta",
        &[line("grasptta", "g1", "m", 0.1, None, None)],
        "g.jsonl",
    );
    let e = plot::contact_map(&g, "m", &hand).unwrap_err().to_string();
    assert!(e.contains("legacy") && e.contains("no contact map"), "{e}");
    // An index past the hand's vertices.
    let bad = folder(
        &t.path().join("bad"),
        "strict",
        &[line("strict", "g1", "m", 0.1, None, Some(&[n as u32]))],
        "g.jsonl",
    );
    let e = plot::contact_map(&bad, "m", &hand).unwrap_err().to_string();
    assert!(
        e.contains("bad") && e.contains(&format!("{n} vertices")),
        "{e}"
    );
    // An unknown method.
    assert!(plot::contact_map(&r, "nope", &hand).is_err());
}

#[test]
fn base64_matches_rfc4648_vectors() {
    for (i, o) in [
        ("", ""),
        ("f", "Zg=="),
        ("fo", "Zm8="),
        ("foo", "Zm9v"),
        ("foobar", "Zm9vYmFy"),
    ] {
        assert_eq!(plot::base64(i.as_bytes()), o);
    }
}

/// Demo grasp records on the built-in primitives, and a results folder over them with
/// chosen depths (ties included).
fn thumbnail_inputs(dir: &Path) -> (PathBuf, Results) {
    let objects = ObjectSet::primitives();
    let grasps = harness::demo::write_demo_grasps(&objects, &dir.join("in")).unwrap();
    let text = std::fs::read_to_string(&grasps).unwrap();
    let ids: Vec<String> = text
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["id"]
                .as_str()
                .unwrap()
                .to_string()
        })
        .collect();
    let depths = [0.3, 0.1, 0.1, 0.9, 0.5, 0.0, 0.7, 0.1, 0.2, 0.8];
    let lines: Vec<String> = ids
        .iter()
        .take(depths.len())
        .zip(depths)
        .map(|(id, d)| line("strict", id, "demo", d, None, None))
        .collect();
    let r = folder(&dir.join("res"), "strict", &lines, grasps.to_str().unwrap());
    (grasps, r)
}

#[test]
fn thumbnails_rank_and_tile() {
    let t = tempfile::tempdir().unwrap();
    let (_, r) = thumbnail_inputs(t.path());
    // Our own sort: ascending depth (lower is better), ties by id.
    let mut expected: Vec<(String, f64)> = r
        .grasps
        .iter()
        .map(|g| (g.id.clone(), g.figures.as_ref().unwrap().max_depth_cm))
        .collect();
    expected.sort_by(|a, b| a.1.partial_cmp(&b.1).unwrap().then(a.0.cmp(&b.0)));
    let ranked = plot::rank(&r, "max_depth_cm", 3).unwrap();
    let got: Vec<(String, f64)> = ranked
        .order
        .iter()
        .map(|(g, v)| (g.id.clone(), *v))
        .collect();
    assert_eq!(got, expected);
    assert_eq!(ranked.top().len(), 3);
    assert_eq!(ranked.bottom()[2].0.id, expected[9].0);
    // Higher is better for contact area: all equal here, so the order is by id.
    let by_area = plot::rank(&r, "contact_area_frac", 20).unwrap();
    let mut ids: Vec<&str> = r.grasps.iter().map(|g| g.id.as_str()).collect();
    ids.sort();
    assert_eq!(
        by_area
            .order
            .iter()
            .map(|(g, _)| g.id.as_str())
            .collect::<Vec<_>>(),
        ids
    );
    assert_eq!((by_area.n_top, by_area.n_bottom), (10, 0));

    let mut opts = ThumbnailOptions::new("max_depth_cm", 3);
    opts.size = 96;
    let img = plot::thumbnails(&r, &opts).unwrap();
    // 3 columns of 96 px (+8 px padding), 2 rows of 96 + 36 caption; 28 px header;
    // at least 480 px wide.
    let grid_w = 3 * 96 + 2 * 8;
    assert_eq!(
        img.dimensions(),
        ((grid_w as u32).max(480), 28 + 2 * (96 + 36) + 8)
    );
    let again = plot::thumbnails(&r, &opts).unwrap();
    assert_eq!(
        plot::encode_image(&img, Format::Png).unwrap(),
        plot::encode_image(&again, Format::Png).unwrap()
    );

    // A grasp file without the ranked grasps: an error naming the grasp.
    let empty = t.path().join("empty.jsonl");
    std::fs::write(&empty, "").unwrap();
    opts.grasps = Some(empty);
    let e = plot::thumbnails(&r, &opts).unwrap_err().to_string();
    assert!(e.contains(&expected[0].0), "{e}");
}

/// Writes every plot of a demo run for looking at: `PLOT_DEMO=/tmp/plotdemo cargo test
/// -p reports --test it plot -- --ignored` (after `graspbench demo --out /tmp/plotdemo`).
#[test]
#[ignore]
fn write_demo_plots() {
    let Ok(dir) = std::env::var("PLOT_DEMO") else {
        return;
    };
    let dir = PathBuf::from(dir);
    let sets = [
        load(&dir.join("strict")).unwrap(),
        load(&dir.join("grasptta")).unwrap(),
    ];
    let out = dir.join("plots");
    std::fs::create_dir_all(&out).unwrap();
    for f in [Format::Png, Format::Svg] {
        let e = f.extension();
        std::fs::write(
            out.join(format!("depth.{e}")),
            plot::distribution(&sets, "max_depth_cm", f).unwrap(),
        )
        .unwrap();
        std::fs::write(
            out.join(format!("depth_strict.{e}")),
            plot::distribution(&sets[..1], "max_depth_cm", f).unwrap(),
        )
        .unwrap();
        std::fs::write(
            out.join(format!("disp.{e}")),
            plot::displacement_histogram(&sets, f).unwrap(),
        )
        .unwrap();
    }
    let map = plot::contact_map(&sets[0], "wrap", &flat_hand()).unwrap();
    std::fs::write(
        out.join("contact.png"),
        plot::encode_image(&map, Format::Png).unwrap(),
    )
    .unwrap();
    let th = plot::thumbnails(&sets[0], &ThumbnailOptions::new("max_depth_cm", 3)).unwrap();
    std::fs::write(
        out.join("thumbs.png"),
        plot::encode_image(&th, Format::Png).unwrap(),
    )
    .unwrap();
}

#[test]
fn long_captions_are_shortened_from_the_front() {
    let t = tempfile::tempdir().unwrap();
    let (_, r) = thumbnail_inputs(t.path());
    let mut opts = ThumbnailOptions::new("max_depth_cm", 1);
    opts.size = 40; // far too narrow for the ids: they are cut, never overflow a tile
    let img = plot::thumbnails(&r, &opts).unwrap();
    assert_eq!(img.width(), 480);
}
