//! The squeeze test on a two-jaw gripper built in code: expectations from statics (the
//! jaws' torque against the cube's weight and friction) and from free flight.

mod common;

use common::{free_fall, IDENTITY};
use sim::{
    squeeze_test, ArticulatedHand, Decomposition, JointSpec, LinkSpec, ObjectBody, SqueezeParams,
};

const CM: f64 = 0.01;

fn box_points(lo: [f64; 3], hi: [f64; 3]) -> Vec<[f64; 3]> {
    (0..8)
        .map(|i| [0, 1, 2].map(|k| if i >> k & 1 == 1 { hi[k] } else { lo[k] }))
        .collect()
}

/// A 4 cm cube at the origin, 500 kg/m^3 (32 g).
fn cube() -> ObjectBody {
    let hull = box_points([-2.0 * CM; 3], [2.0 * CM; 3])
        .into_iter()
        .map(|p| p.map(|c| c as f32))
        .collect();
    ObjectBody::new(&Decomposition { hulls: vec![hull] }, [0.0; 3], Some(6.4e-5)).unwrap()
}

/// A palm 1 cm under the cube and two jaws, hinged at the palm, their inner faces `gap`
/// from the cube's sides, closing by `squeeze` rad with `torque` N m at most.
fn gripper(gap: f64, squeeze: f64, torque: f64) -> ArticulatedHand {
    let palm = LinkSpec {
        name: "palm".into(),
        parent: None,
        points: box_points(
            [-5.0 * CM, -4.0 * CM, -3.0 * CM],
            [5.0 * CM, -3.0 * CM, 3.0 * CM],
        ),
        faces: vec![],
        bone: [[0.0, -3.5 * CM, 0.0], [0.0, -3.5 * CM, 0.0]],
        joint: None,
    };
    let jaw = |side: f64| {
        let inner = side * (2.0 * CM + gap);
        let outer = side * (3.0 * CM + gap);
        let origin = [outer, -3.0 * CM, 0.0];
        // Flexion turns the jaw's top towards the cube: about -z on the -x side.
        let flex = [0.0, 0.0, side];
        let spread = [1.0, 0.0, 0.0];
        let twist = [0.0, side, 0.0];
        LinkSpec {
            name: if side < 0.0 { "left" } else { "right" }.into(),
            parent: Some(0),
            points: box_points(
                [inner.min(outer), -3.0 * CM, -1.5 * CM],
                [inner.max(outer), 2.0 * CM, 1.5 * CM],
            ),
            faces: vec![],
            bone: [origin, [outer, 2.0 * CM, 0.0]],
            joint: Some(JointSpec {
                origin,
                axes: [flex, spread, twist],
                limits: [[-1.0, 1.0]; 3],
                squeeze: [squeeze, 0.0, 0.0],
                max_torque: [torque; 3],
                hinge: false,
            }),
        }
    };
    ArticulatedHand::new(&[palm, jaw(-1.0), jaw(1.0)]).unwrap()
}

const AXES: [[f64; 3]; 6] = [
    [1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, -1.0],
];

fn held(r: &sim::SqueezeResult) -> bool {
    r.directions
        .iter()
        .all(|d| d.translation_m < 0.02 && d.rotation_rad.to_degrees() < 15.0)
}

#[test]
fn a_squeezing_gripper_holds_the_cube_in_every_direction() {
    // Each jaw presses with up to 1 N m / 3.5 cm ~ 28 N; friction 0.8 on two faces holds
    // the cube's 0.31 N weight with a margin of ~100.
    let r = squeeze_test(
        &gripper(0.0, 0.2, 1.0),
        &cube(),
        IDENTITY,
        [0.0; 3],
        &SqueezeParams::strict(),
        &AXES,
    )
    .unwrap();
    assert!(held(&r), "{r:#?}");
}

#[test]
fn jaws_with_no_torque_let_the_cube_go() {
    let r = squeeze_test(
        &gripper(0.0, 0.2, 0.0),
        &cube(),
        IDENTITY,
        [0.0; 3],
        &SqueezeParams::strict(),
        &AXES,
    )
    .unwrap();
    // Pushed into the palm (-y) the cube stays; up and sideways nothing holds it.
    assert!(r.directions[3].translation_m < 0.02, "{r:#?}");
    assert!(r.directions[2].translation_m > 0.02, "{r:#?}");
    assert!(!held(&r));
}

#[test]
fn jaws_that_do_not_squeeze_do_not_hold() {
    // Touching with no squeeze, the jaws press with no force: nothing grips the cube.
    let r = squeeze_test(
        &gripper(0.0, 0.0, 1.0),
        &cube(),
        IDENTITY,
        [0.0; 3],
        &SqueezeParams::strict(),
        &AXES,
    )
    .unwrap();
    assert!(!held(&r), "{r:#?}");
}

#[test]
fn a_cube_out_of_reach_flies_the_analytic_distance() {
    // The cube 3 m above the gripper never meets it: under a force of m g for the hold
    // it moves g h^2 N (N + 1) / 2 along the force over the N = n x substeps
    // semi-implicit Euler substeps of h = dt / substeps, as the integrator would.
    let p = SqueezeParams::strict();
    let r = squeeze_test(
        &gripper(0.0, 0.2, 1.0),
        &cube(),
        IDENTITY,
        [0.0, 3.0, 0.0],
        &p,
        &AXES,
    )
    .unwrap();
    let n = (p.hold_s / p.dt).round() as u32 * p.substeps;
    let want = free_fall(p.gravity, p.dt / f64::from(p.substeps), n);
    assert!((p.free_flight_m() - want).abs() < 1e-12);
    for (d, free) in r.directions.iter().zip(&r.free_from_s) {
        assert!(
            (d.translation_m - want).abs() < 1e-3 * want,
            "{d:?} vs {want}"
        );
        assert!(free.is_some());
        assert!(d.rotation_rad < 1e-6);
    }
    assert!(r.settle.translation_m < 1e-9);
}

#[test]
fn the_same_scene_gives_the_same_bits() {
    let run = || {
        squeeze_test(
            &gripper(0.0, 0.2, 1.0),
            &cube(),
            IDENTITY,
            [0.0; 3],
            &SqueezeParams::strict(),
            &AXES,
        )
        .unwrap()
    };
    assert_eq!(run(), run());
}

#[test]
fn a_thin_link_becomes_a_capsule_and_is_named() {
    let mut links = vec![LinkSpec {
        name: "palm".into(),
        parent: None,
        points: box_points([-CM; 3], [CM; 3]),
        faces: vec![],
        bone: [[0.0; 3]; 2],
        joint: None,
    }];
    links.push(LinkSpec {
        name: "flat".into(),
        parent: Some(0),
        points: vec![[0.0, 0.0, 0.0], [CM, 0.0, 0.0], [0.0, CM, 0.0]],
        faces: vec![],
        bone: [[0.0; 3], [0.0, 2.0 * CM, 0.0]],
        joint: Some(JointSpec {
            origin: [0.0; 3],
            axes: IDENTITY,
            limits: [[0.0, 0.0]; 3],
            squeeze: [0.0; 3],
            max_torque: [1.0; 3],
            hinge: false,
        }),
    });
    let hand = ArticulatedHand::new(&links).unwrap();
    assert_eq!(hand.fallback_links(), vec!["flat"]);
}

#[test]
fn a_bad_description_is_an_error_not_a_panic() {
    let mut hand = vec![LinkSpec {
        name: "palm".into(),
        parent: None,
        points: box_points([-CM; 3], [CM; 3]),
        faces: vec![],
        bone: [[0.0; 3]; 2],
        joint: None,
    }];
    hand.push(LinkSpec {
        name: "skew".into(),
        parent: Some(0),
        points: box_points([0.0; 3], [CM; 3]),
        faces: vec![],
        bone: [[0.0; 3]; 2],
        joint: Some(JointSpec {
            origin: [0.0; 3],
            axes: [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            limits: [[-1.0, 1.0]; 3],
            squeeze: [0.0; 3],
            max_torque: [1.0; 3],
            hinge: false,
        }),
    });
    let e = ArticulatedHand::new(&hand).err().unwrap().to_string();
    assert!(e.contains("skew") && e.contains("orthonormal"), "{e}");
}
