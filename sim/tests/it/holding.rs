//! Contacts: a pinched box is held, the same box against one slab drops, a ball on a
//! floor stays put.

use crate::common;
use common::*;
use sim::{decompose, DecompositionParams, DropParams, DropResult, ObjectBody, StaticHand};

const HALF: f64 = 0.02; // the object: a 4 cm cube at the origin
const SLAB: [f64; 3] = [0.01, 0.04, 0.04]; // slab half extents: 2 cm thick, wider than the cube
const DOWN: [f64; 3] = [0.0, 0.0, -9.8]; // perpendicular to the squeeze (x)

/// A slab on the +x side (and, when `both`, one on the -x side), each sunk `depth` into
/// the cube.
fn slabs(both: bool, depth: f64) -> StaticHand {
    let x = HALF + SLAB[0] - depth;
    let mut parts = vec![cuboid([x, 0.0, 0.0], SLAB)];
    if both {
        parts.push(cuboid([-x, 0.0, 0.0], SLAB));
    }
    let (v, f) = merge(&parts);
    StaticHand::new(&v, &f).unwrap()
}

fn drop_cube(engine: &dyn sim::Engine, hand: &StaticHand, params: &DropParams) -> DropResult {
    let cube = object(&cuboid([0.0; 3], [HALF; 3]));
    engine
        .drop_test(hand, &cube, IDENTITY, [0.0; 3], params)
        .unwrap()
}

#[test]
fn a_pinched_box_is_held() {
    for depth in [0.001, 0.002] {
        let hand = slabs(true, depth);
        for (e, params) in engines()
            .into_iter()
            .flat_map(|e| [(e, DropParams::legacy(DOWN)), (e, DropParams::strict(DOWN))])
        {
            let r = drop_cube(e, &hand, &params);
            assert!(
                r.translation_m < 0.02,
                "{}: depth {depth}, {} steps: {r:?}",
                e.name(),
                params.steps
            );
        }
    }
}

#[test]
fn a_box_against_one_slab_drops() {
    for depth in [0.001, 0.002] {
        let hand = slabs(false, depth);
        for e in engines() {
            let legacy = drop_cube(e, &hand, &DropParams::legacy(DOWN));
            // Close to the 0.107 m of a free fall, less what the slab's push-out costs.
            let name = e.name();
            assert!(
                legacy.translation_m > 0.05,
                "{name}: depth {depth}: {legacy:?}"
            );
            let strict = drop_cube(e, &hand, &DropParams::strict(DOWN));
            assert!(
                strict.translation_m > 1.0,
                "{name}: depth {depth}: {strict:?}"
            );
            assert!(strict.rotation_rad > 0.0 && strict.rotation_rad <= std::f64::consts::PI);
        }
    }
}

#[test]
fn a_box_on_a_floor_stays_put() {
    // The 4 cm cube resting on a floor (a static mesh) under both drop tests, on every
    // engine: it neither sinks nor slides nor tips.
    let cube = object(&cuboid([0.0; 3], [HALF; 3]));
    let (v, f) = cuboid([0.0, 0.0, -HALF - 0.01], [0.1, 0.1, 0.01]);
    let floor = StaticHand::new(&v, &f).unwrap();
    for e in engines() {
        for params in [DropParams::legacy(DOWN), DropParams::strict(DOWN)] {
            let r = e
                .drop_test(&floor, &cube, IDENTITY, [0.0; 3], &params)
                .unwrap();
            let name = e.name();
            assert!(
                r.translation_m < 1e-3,
                "{name}, {} steps: {r:?}",
                params.steps
            );
            assert!(
                r.rotation_rad < 1e-3,
                "{name}, {} steps: {r:?}",
                params.steps
            );
        }
    }
}

#[test]
fn a_ball_on_a_floor_stays_put() {
    let ball = icosphere([0.0; 3], 0.03, 2);
    // Uncapped hulls: a round ball. (With 64 vertices a hull, some facets are coarse
    // enough that the ball lands on an edge and rolls onto a face, as it should.)
    let round = DecompositionParams {
        max_hull_vertices: 1024,
        ..DecompositionParams::default()
    };
    let decomp = decompose(&ball.0, &ball.1, &round).unwrap();
    let bottom = decomp
        .hulls
        .iter()
        .flatten()
        .map(|p| f64::from(p[2]))
        .fold(f64::INFINITY, f64::min);
    let ball = ObjectBody::new(&decomp, vertex_mean(&ball.0), None).unwrap();
    let (v, f) = cuboid([0.0, 0.0, bottom - 0.01], [0.1, 0.1, 0.01]);
    let floor = StaticHand::new(&v, &f).unwrap();
    // rapier only: this hull rests on a vertex, an unstable balance that rapier's
    // symmetric contact manifold keeps and MuJoCo's single contact point does not
    // (after 1 s it has rolled 1.8 mm, and faster); the sag calibrates rapier's contact
    // spring against bullet's.
    {
        let e: &dyn sim::Engine = &sim::Rapier;
        let name = e.name();
        // strict: rapier's stiff contact settles by a fraction of a millimetre.
        let strict = DropParams::strict(DOWN);
        let r = e
            .drop_test(&floor, &ball, IDENTITY, [0.0; 3], &strict)
            .unwrap();
        assert!(r.translation_m < 5e-4, "{name}: {r:?}");
        assert!(r.rotation_rad < 1e-3, "{name}: {r:?}");
        // legacy: the contact is a critically damped spring of `contact_hz` (bullet's ERP
        // 0.2): the ball sags by its static deflection g / omega^2 (0.68 mm) and stays.
        let legacy = DropParams::legacy(DOWN);
        let r = e
            .drop_test(&floor, &ball, IDENTITY, [0.0; 3], &legacy)
            .unwrap();
        let omega = 2.0 * std::f64::consts::PI * legacy.contact_hz;
        let sag = 9.8 / (omega * omega);
        assert!(
            (r.translation_m - sag).abs() < 1.5e-4,
            "{name}: {r:?} vs a sag of {sag} m"
        );
        assert!(r.rotation_rad < 1e-3, "{name}: {r:?}");
    }
}
