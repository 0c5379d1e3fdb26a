//! Timings (run with `cargo test -p sim --release --test timing -- --ignored --nocapture`):
//! decomposition of simple meshes, and drops of a concave object held by a hand-sized
//! triangle mesh.

mod common;

use std::time::Instant;

use common::*;
use sim::{decompose, drop_test, DecompositionParams, DropParams, ObjectBody, StaticHand};

fn time<T>(f: impl FnOnce() -> T) -> (T, f64) {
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
        ("icosphere 1280 faces", icosphere([0.0; 3], 0.05, 3)),
        ("torus 2048 faces", torus(0.04, 0.015, 64, 16)),
    ] {
        let (d, ms) = time(|| decompose(&mesh.0, &mesh.1, &params).unwrap());
        println!("decompose {name}: {} hulls in {ms:.0} ms", d.hulls.len());
    }

    // A torus gripped at its rim by four finger tips and resting against a fifth
    // (icospheres, 320 faces each: 1600 hand triangles), each sunk 1.5 mm.
    let mesh = torus(0.04, 0.015, 64, 16);
    let decomp = decompose(
        &mesh.0,
        &mesh.1,
        &DecompositionParams {
            concavity: 0.0025,
            ..params
        },
    )
    .unwrap();
    let object = ObjectBody::new(&decomp, vertex_mean(&mesh.0), None).unwrap();
    let tip = 0.012;
    let reach = 0.04 + 0.015 + tip - 0.0015;
    let fingers: Vec<Mesh> = (0..5)
        .map(|k| {
            let a = std::f64::consts::TAU * f64::from(k) / 5.0;
            icosphere([reach * a.cos(), reach * a.sin(), 0.0], tip, 2)
        })
        .collect();
    let hand = merge(&fingers);
    let hand = StaticHand::new(&hand.0, &hand.1).unwrap();
    println!(
        "hand: {} triangles; object: {} hulls",
        5 * 320,
        object.hull_count()
    );
    for (name, p) in [
        ("legacy", DropParams::legacy([0.0, 0.0, -9.8])),
        ("strict", DropParams::strict([0.0, 0.0, -9.8])),
    ] {
        let runs = 10;
        let (r, ms) = time(|| {
            (0..runs)
                .map(|_| drop_test(&hand, &object, IDENTITY, [0.0; 3], &p).unwrap())
                .last()
                .unwrap()
        });
        println!(
            "{name}: {:.1} ms per drop; moved {:.4} m, turned {:.4} rad",
            ms / f64::from(runs),
            r.translation_m,
            r.rotation_rad
        );
    }
}
