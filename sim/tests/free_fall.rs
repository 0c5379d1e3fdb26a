//! Far from the hand the object must fall freely: symplectic Euler moves it exactly
//! g dt^2 n (n + 1) / 2, whatever its mass model, placement or rotation.

mod common;

use common::*;
use sim::{drop_test, DropParams, StaticHand};

fn far_hand() -> StaticHand {
    let (v, f) = cuboid([10.0, 10.0, 10.0], [0.05, 0.05, 0.01]);
    StaticHand::new(&v, &f).unwrap()
}

#[test]
fn legacy_free_fall_moves_the_vertex_mean_by_the_analytic_distance() {
    let object = object(&cuboid([0.0, 0.0, 0.0], [0.02, 0.03, 0.04]));
    let r = drop_test(
        &far_hand(),
        &object,
        IDENTITY,
        [0.0; 3],
        &DropParams::legacy([0.0, 9.8, 0.0]),
    )
    .unwrap();
    let expected = free_fall(9.8, 1.0 / 240.0, 35);
    assert!((expected - 0.107188).abs() < 1e-6);
    assert!((r.translation_m - expected).abs() < 1e-6, "{r:?}");
    assert!((r.final_offset[1] - expected).abs() < 1e-6, "{r:?}");
    assert!(
        r.final_offset[0].abs() < 1e-9 && r.final_offset[2].abs() < 1e-9,
        "{r:?}"
    );
    assert_eq!(r.rotation_rad, 0.0);
}

#[test]
fn strict_free_fall_moves_the_centroid_by_the_analytic_distance() {
    let object = object(&icosphere([0.01, -0.02, 0.03], 0.03, 2));
    let r = drop_test(
        &far_hand(),
        &object,
        IDENTITY,
        [0.0; 3],
        &DropParams::strict([0.0, 0.0, -9.8]),
    )
    .unwrap();
    let expected = free_fall(9.8, 1.0 / 240.0, 240);
    assert!(
        (r.translation_m - expected).abs() < 1e-6 * expected,
        "{r:?} vs {expected}"
    );
    assert!(
        (r.final_offset[2] + expected).abs() < 1e-6 * expected,
        "{r:?}"
    );
    assert_eq!(r.rotation_rad, 0.0);
}

#[test]
fn free_fall_does_not_depend_on_the_placement() {
    // An off-centre object (vertex mean far from its mesh origin), turned and moved.
    let object = object(&cuboid([0.3, -0.1, 0.6], [0.02, 0.01, 0.04]));
    let (c, s) = (0.6f64.cos(), 0.6f64.sin());
    let rotation = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]];
    let r = drop_test(
        &far_hand(),
        &object,
        rotation,
        [0.1, 0.2, -0.5],
        &DropParams::legacy([-9.8, 0.0, 0.0]),
    )
    .unwrap();
    let expected = free_fall(9.8, 1.0 / 240.0, 35);
    assert!((r.translation_m - expected).abs() < 1e-6, "{r:?}");
    assert!((r.final_offset[0] + expected).abs() < 1e-6, "{r:?}");
    assert!(r.rotation_rad < 1e-6, "{r:?}");
}
