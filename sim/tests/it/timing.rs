//! Timings (run with `cargo test -p sim --release --test it timing -- --ignored --nocapture`):
//! decompositions of simple meshes, and drops of a 30-hull torus gripped by five finger
//! tips (1600 hand triangles), held, and dropped from far above them.

use std::time::Instant;

use crate::common;
use common::*;
use sim::{decompose, drop_test, DecompositionParams, DropParams, ObjectBody, StaticHand};

fn millis<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let out = f();
    (out, t.elapsed().as_secs_f64() * 1e3)
}

#[test]
#[ignore = "prints timings"]
fn timings() {
    let params = DecompositionParams::default();
    for (name, mesh) in [
        ("box", cuboid([0.0; 3], [0.02, 0.03, 0.04])),
        ("icosphere, 1280 faces", icosphere([0.0; 3], 0.05, 3)),
        ("torus, 2048 faces", torus(0.04, 0.015, 64, 16)),
    ] {
        let (d, ms) = millis(|| decompose(&mesh.0, &mesh.1, &params).unwrap());
        println!("decompose {name}: {} hulls in {ms:.0} ms", d.hulls.len());
    }

    let mesh = torus(0.04, 0.015, 64, 16);
    let finer = DecompositionParams {
        concavity: 0.0025,
        ..params
    };
    let decomp = decompose(&mesh.0, &mesh.1, &finer).unwrap();
    let object = ObjectBody::new(&decomp, vertex_mean(&mesh.0), None).unwrap();
    let tip = 0.012;
    for (scene, sunk) in [
        ("gripped, tips sunk 1.5 mm", 0.0015),
        ("far from the tips", -1.0),
    ] {
        let reach = 0.04 + 0.015 + tip - sunk;
        let tips: Vec<Mesh> = (0..5)
            .map(|k| {
                let a = std::f64::consts::TAU * f64::from(k) / 5.0;
                icosphere([reach * a.cos(), reach * a.sin(), 0.0], tip, 2)
            })
            .collect();
        let (v, f) = merge(&tips);
        let hand = StaticHand::new(&v, &f).unwrap();
        println!(
            "{} hulls, {} hand triangles, {scene}:",
            object.hull_count(),
            f.len()
        );
        for (mode, p) in [
            ("legacy", DropParams::legacy([0.0, 0.0, -9.8])),
            ("strict", DropParams::strict([0.0, 0.0, -9.8])),
        ] {
            let runs = 10;
            let (r, ms) = millis(|| {
                let mut last = None;
                for _ in 0..runs {
                    last = Some(drop_test(&hand, &object, IDENTITY, [0.0; 3], &p).unwrap());
                }
                last.unwrap()
            });
            println!(
                "  {mode}: {:.1} ms per drop; moved {:.4} m, turned {:.4} rad",
                ms / f64::from(runs),
                r.translation_m,
                r.rotation_rad
            );
        }
    }
}
