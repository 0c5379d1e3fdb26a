//! Calibrates the legacy drop test against pybullet: runs each variant of the scene on
//! the peer's cases (hand mesh and posed object per case, as `scripts/peer_cases.py`
//! writes them) and prints how often held / dropped (2 cm) agrees with the peer's.
//!
//!     cargo run --release -p harness --example legacy_drop_calibration -- \
//!         CASES.json PEER.jsonl [PEER.jsonl ...]
//!
//! Each variant changes one thing from the one before it, so the table says what each
//! change buys. The object is decomposed as it lies in the grasp frame, as the legacy
//! code runs pybullet's V-HACD on the posed vertices (graspbench's `eval` decomposes it
//! once in its own frame; `scripts/calibration_compare.py` measures that).
//!
//! `CALIBRATION_ONLY=a,b` runs only the variants whose names contain `a` or `b`;
//! `PYBULLET_HULLS=DIR` adds one that uses pybullet's own V-HACD hulls of each case, as
//! `scripts/pybullet_hulls.py CASES.json DIR` writes them; `CALIBRATION_LIST=1` lists
//! the cases each variant disagrees on.

use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

use harness::io::mesh_io::load_mesh;
use sim::{DecompositionParams, DropParams, HandSides, HullSource, Inertia};

struct Variant {
    name: &'static str,
    /// `None`: pybullet's own V-HACD output, read from `$PYBULLET_HULLS`.
    decomposition: Option<DecompositionParams>,
    params: DropParams,
}

/// `pybullet_hulls`: whether `$PYBULLET_HULLS` names pybullet's own hulls of the cases.
fn variants(pybullet_hulls: bool) -> Vec<Variant> {
    let g = [0.0, 9.8, 0.0];
    // Before calibration: exact hulls at resolution 64, the hulls' inertia, outward hand
    // triangles, rapier's contact defaults.
    let before = DropParams {
        inertia: Inertia::Hulls,
        hand_sides: HandSides::Outward,
        allowed_penetration_m: 5e-3,
        contact_hz: 60.0,
        contact_damping: 10.0,
        ..DropParams::legacy(g)
    };
    let exact64 = DecompositionParams {
        hulls: HullSource::Exact,
        ..DecompositionParams::default()
    };
    // pybullet's `vhacd` as GraspTTA/ObMan's `run_simulation` calls it: V-HACD 2 at
    // concavity 0.001, alpha 0.05, beta 0, down-sampling 4 / 4, hulls from the surface
    // voxels' corners. Its `resolution` 1000 does not apply: with pca = 0 the grid stays
    // at V-HACD's 64 voxels along the longest side (bullet3 Extras/VHACD, vhacdVHACD.h:
    // `m_dim = 64`, and `AlignMesh` returns before the line that would set it from the
    // resolution).
    let voxel64 = DecompositionParams {
        resolution: 64,
        concavity: 0.001,
        alpha: 0.05,
        beta: 0.0,
        plane_downsampling: 4,
        convex_hull_downsampling: 4,
        hulls: HullSource::Voxels,
        ..DecompositionParams::default()
    };
    let mut v = vec![];
    let mut push = |name: &'static str, d: &DecompositionParams, p: &DropParams| {
        v.push(Variant {
            name,
            decomposition: Some(d.clone()),
            params: p.clone(),
        })
    };
    push(
        "before: exact hulls at resolution 64, hull inertia, outward hand",
        &exact64,
        &before,
    );
    push(
        "voxel hulls at resolution 64 (V-HACD 2 as pybullet runs it)",
        &voxel64,
        &before,
    );
    let two = DropParams {
        hand_sides: HandSides::TwoSided,
        ..before.clone()
    };
    push(
        "two-sided hand triangles (bullet's concave mesh)",
        &exact64,
        &two,
    );
    let boxed = DropParams {
        inertia: Inertia::BoundingBox,
        ..two.clone()
    };
    push(
        "+ bounding-box inertia (bullet's compound)",
        &exact64,
        &boxed,
    );
    let slop = DropParams {
        allowed_penetration_m: 5e-4,
        ..boxed.clone()
    };
    push(
        "+ 0.5 mm allowed penetration (rapier's default 5 mm)",
        &exact64,
        &slop,
    );
    let erp = DropParams {
        contact_hz: 19.1,
        contact_damping: 1.0,
        ..slop.clone()
    };
    push(
        "+ contact spring 19 Hz, damping 1 (bullet's ERP 0.2 at 240 Hz)",
        &exact64,
        &erp,
    );
    let erp0 = DropParams {
        allowed_penetration_m: 0.0,
        ..erp.clone()
    };
    push("  (0 mm allowed penetration)", &exact64, &erp0);
    push(
        "  (50 solver iterations)",
        &exact64,
        &DropParams {
            solver_iterations: 50,
            ..erp.clone()
        },
    );
    push(
        "  (contacts recycled within 0.5 mm)",
        &exact64,
        &DropParams {
            contact_recycle_m: 5e-4,
            ..erp.clone()
        },
    );
    push(
        "  (hull inertia)",
        &exact64,
        &DropParams {
            inertia: Inertia::Hulls,
            ..erp.clone()
        },
    );
    push(
        "  (voxel hulls at resolution 64, as pybullet's V-HACD builds them)",
        &voxel64,
        &erp,
    );
    if pybullet_hulls {
        v.push(Variant {
            name: "pybullet's own V-HACD hulls (`scripts/pybullet_hulls.py`), the legacy drop",
            decomposition: None,
            params: erp.clone(),
        });
    }
    v
}

/// The hulls pybullet's `vhacd` made of a case's object, as `scripts/pybullet_hulls.py`
/// writes them (`DIR/<object file stem>.json`, in the case's frame).
fn pybullet_hulls(dir: &Path, object_file: &Path) -> sim::Decomposition {
    let stem = object_file.file_stem().unwrap().to_str().unwrap();
    let path = dir.join(format!("{stem}.json"));
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}; run scripts/pybullet_hulls.py", path.display()));
    let r: serde_json::Value = serde_json::from_str(&text).unwrap();
    let hulls = r["hulls"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| {
            h.as_array()
                .unwrap()
                .iter()
                .map(|p| std::array::from_fn(|i| p[i].as_f64().unwrap() as f32))
                .collect()
        })
        .collect();
    sim::Decomposition { hulls }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    assert!(
        args.len() >= 2,
        "usage: CASES.json PEER.jsonl [PEER.jsonl ...]"
    );
    let cases_path = Path::new(&args[0]);
    let base = cases_path.parent().unwrap();
    let cases: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(cases_path).unwrap()).unwrap();
    let mut peer: HashMap<String, f64> = HashMap::new();
    for p in &args[1..] {
        for line in std::fs::read_to_string(p).unwrap().lines() {
            let r: serde_json::Value = serde_json::from_str(line).unwrap();
            if let Some(d) = r["displacement_cm"].as_f64() {
                peer.insert(r["id"].as_str().unwrap().to_string(), d);
            }
        }
    }
    let mut loaded = vec![];
    for c in &cases {
        let id = c["id"].as_str().unwrap().to_string();
        let Some(&pd) = peer.get(&id) else { continue };
        let path = |k: &str| base.join(c[k].as_str().unwrap());
        let hand = load_mesh(&path("hand_mesh"), 1.0).unwrap();
        let object = load_mesh(&path("object_mesh"), 1.0).unwrap();
        loaded.push((id, pd, hand, object, path("object_mesh")));
    }
    let peer_held = loaded.iter().filter(|c| c.1 < 2.0).count();
    println!(
        "{} cases with a peer displacement; the peer holds {peer_held}",
        loaded.len()
    );
    println!("| variant | agree | held | decompose ms/grasp | drop ms/grasp |");
    println!("|---|---:|---:|---:|---:|");
    // `CALIBRATION_ONLY=a,b`: only the variants whose names contain one of these.
    let only = std::env::var("CALIBRATION_ONLY").ok();
    let pybullet_dir = std::env::var_os("PYBULLET_HULLS").map(std::path::PathBuf::from);
    let variants: Vec<Variant> = variants(pybullet_dir.is_some())
        .into_iter()
        .filter(|v| {
            only.as_deref()
                .is_none_or(|o| o.split(',').any(|w| v.name.contains(w)))
        })
        .collect();
    // Variants share decompositions: each distinct one is computed once per case.
    let keys: Vec<String> = variants
        .iter()
        .map(|v| serde_json::to_string(&v.decomposition).unwrap())
        .collect();
    let mut stats = vec![(0usize, 0usize, 0.0f64, 0.0f64, Vec::<String>::new()); variants.len()];
    for (id, pd, hand, object, object_file) in &loaded {
        let mut decomps: HashMap<&str, (Result<sim::Decomposition, sim::SimError>, f64)> =
            HashMap::new();
        for (v, (key, st)) in variants.iter().zip(keys.iter().zip(stats.iter_mut())) {
            let (decomp, t_dec) = decomps.entry(key.as_str()).or_insert_with(|| {
                let t0 = Instant::now();
                let d = match &v.decomposition {
                    Some(d) => sim::decompose(&object.vertices, &object.faces, d),
                    None => Ok(pybullet_hulls(
                        pybullet_dir.as_deref().unwrap(),
                        object_file,
                    )),
                };
                (d, t0.elapsed().as_secs_f64())
            });
            let t1 = Instant::now();
            // A failed decomposition or simulation scores 10 cm, as the legacy code does.
            let d = decomp.as_ref().ok().and_then(|decomp| {
                let body = sim::ObjectBody::new(decomp, object.vertex_mean(), None).ok()?;
                let sides = v.params.hand_sides;
                let h = sim::StaticHand::with_sides(&hand.vertices, &hand.faces, sides).ok()?;
                let i = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
                sim::drop_test(&h, &body, i, [0.0; 3], &v.params).ok()
            });
            st.2 += *t_dec;
            st.3 += t1.elapsed().as_secs_f64();
            let ours = d.map(|r| r.translation_m * 100.0).unwrap_or(10.0);
            st.1 += usize::from(ours < 2.0);
            if (ours < 2.0) == (*pd < 2.0) {
                st.0 += 1;
            } else {
                st.4.push(format!("{id} ({ours:.2} vs peer {pd:.2} cm)"));
            }
        }
    }
    let n = loaded.len() as f64;
    for (v, (agree, held, t_dec, t_sim, differ)) in variants.iter().zip(stats) {
        println!(
            "| {} | {agree}/{} ({:.1}%) | {held} | {:.1} | {:.1} |",
            v.name,
            loaded.len(),
            100.0 * agree as f64 / n,
            1e3 * t_dec / n,
            1e3 * t_sim / n
        );
        if std::env::var_os("CALIBRATION_LIST").is_some() {
            for d in differ {
                println!("    differs: {d}");
            }
        }
    }
}
