//! Far from the hand the object must fall freely: symplectic Euler moves it exactly
//! g dt^2 n (n + 1) / 2, whatever its mass model, placement or rotation.

use crate::common;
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

/// The legacy drop of the 4 x 6 x 8 cm box along +y, beside or above a static slab.
fn legacy_drop_near(
    engine: &dyn sim::Engine,
    slab_centre: [f64; 3],
    slab_half: [f64; 3],
) -> sim::DropResult {
    let object = object(&cuboid([0.0, 0.0, 0.0], [0.02, 0.03, 0.04]));
    let (v, f) = cuboid(slab_centre, slab_half);
    let hand = StaticHand::new(&v, &f).unwrap();
    engine
        .drop_test(
            &hand,
            &object,
            IDENTITY,
            [0.0; 3],
            &DropParams::legacy([0.0, 9.8, 0.0]),
        )
        .unwrap()
}

#[test]
fn a_simulated_fall_past_the_hand_equals_the_shortcut() {
    // A wall 3 mm beside the box, along the whole fall: inside the 5 mm margin of the
    // swept box, so the world is stepped, and the box never touches it: 35 steps of
    // semi-implicit Euler, 10.72 cm, on every engine.
    let expected = free_fall(9.8, 1.0 / 240.0, 35);
    assert!((sim::free_fall_m(&DropParams::legacy([0.0, 9.8, 0.0])) - expected).abs() < 1e-12);
    for e in engines() {
        let r = legacy_drop_near(e, [0.024, 0.05, 0.0], [0.001, 0.15, 0.06]);
        assert!(
            (r.translation_m - expected).abs() < 1e-6,
            "{}: {r:?}",
            e.name()
        );
        assert!(r.rotation_rad < 1e-6, "{}: {r:?}", e.name());
    }
}

#[test]
fn a_hand_in_the_fall_path_is_simulated() {
    // A floor 1 cm below the box: the box lands on it and stops about 1 cm down.
    for e in engines() {
        let r = legacy_drop_near(e, [0.0, 0.041, 0.0], [0.05, 0.001, 0.05]);
        assert!(
            (r.translation_m - 0.01).abs() < 3e-3,
            "{}: {r:?} (free fall would be {})",
            e.name(),
            free_fall(9.8, 1.0 / 240.0, 35)
        );
    }
}
