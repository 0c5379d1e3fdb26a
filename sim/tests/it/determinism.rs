//! Same inputs, same bits: across repeated runs and across threads sharing the bodies.

use crate::common;
use common::*;
use sim::{drop_test, DropParams, DropResult, ObjectBody, StaticHand};

fn bits(r: &DropResult) -> [u64; 5] {
    [
        r.translation_m.to_bits(),
        r.rotation_rad.to_bits(),
        r.final_offset[0].to_bits(),
        r.final_offset[1].to_bits(),
        r.final_offset[2].to_bits(),
    ]
}

/// A contact-rich scene: a torus gripped at its rim by three finger tips.
fn scene() -> (StaticHand, ObjectBody) {
    let mesh = torus(0.04, 0.015, 32, 12);
    let reach = 0.04 + 0.015 + 0.01 - 0.002;
    let tips: Vec<Mesh> = (0..3)
        .map(|k| {
            let a = std::f64::consts::TAU * f64::from(k) / 3.0 + 0.2;
            icosphere([reach * a.cos(), reach * a.sin(), 0.003], 0.01, 2)
        })
        .collect();
    let (v, f) = merge(&tips);
    (StaticHand::new(&v, &f).unwrap(), object(&mesh))
}

#[test]
fn repeated_drops_are_bit_identical() {
    let (hand, object) = scene();
    let params = DropParams::strict([0.0, -9.8, 0.0]);
    let first = drop_test(&hand, &object, IDENTITY, [0.0; 3], &params).unwrap();
    let second = drop_test(&hand, &object, IDENTITY, [0.0; 3], &params).unwrap();
    assert_eq!(bits(&first), bits(&second));
    assert!(
        first.translation_m > 0.0,
        "the scene must move for the test to mean anything"
    );
}

#[test]
fn threads_sharing_the_bodies_get_the_sequential_bits() {
    let (hand, object) = scene();
    let gravities = [
        [9.8, 0.0, 0.0],
        [0.0, -9.8, 0.0],
        [0.0, 0.0, 9.8],
        [0.0, 0.0, -9.8],
    ];
    let run = |g: [f64; 3]| {
        bits(&drop_test(&hand, &object, IDENTITY, [0.0; 3], &DropParams::legacy(g)).unwrap())
    };
    let sequential: Vec<_> = gravities.iter().map(|&g| run(g)).collect();
    let parallel: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = gravities.iter().map(|&g| s.spawn(move || run(g))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(sequential, parallel);
}
