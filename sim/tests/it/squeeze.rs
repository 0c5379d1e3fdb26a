//! The squeeze test on a two-jaw gripper built in code: expectations from statics (the
//! jaws' torque against the cube's weight and friction) and from free flight.

use crate::common;
use common::{engines, free_fall, IDENTITY};
use sim::{ArticulatedHand, Decomposition, Engine, JointSpec, LinkSpec, ObjectBody, SqueezeParams};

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

/// The squeeze test of `object` at the origin under `strict`'s parameters, in the six
/// axis directions, on `engine`.
fn hold(engine: &dyn Engine, hand: &ArticulatedHand, object: &ObjectBody) -> sim::SqueezeResult {
    engine
        .squeeze_test(
            hand,
            object,
            IDENTITY,
            [0.0; 3],
            &SqueezeParams::strict(),
            &AXES,
        )
        .unwrap()
}

fn held(r: &sim::SqueezeResult) -> bool {
    r.directions
        .iter()
        .all(|d| d.translation_m < 0.02 && d.rotation_rad.to_degrees() < 15.0)
}

#[test]
fn a_squeezing_gripper_holds_the_cube_in_every_direction() {
    for e in engines() {
        // Each jaw presses with up to 1 N m / 3.5 cm ~ 28 N; friction 0.8 on two faces holds
        // the cube's 0.31 N weight with a margin of ~100.
        let r = hold(e, &gripper(0.0, 0.2, 1.0), &cube());
        assert!(held(&r), "{}: {r:#?}", e.name());
    }
}

#[test]
fn jaws_with_no_torque_let_the_cube_go() {
    for e in engines() {
        let r = hold(e, &gripper(0.0, 0.2, 0.0), &cube());
        // Pushed into the palm (-y) the cube stays; up and sideways nothing holds it.
        assert!(r.directions[3].translation_m < 0.02, "{}: {r:#?}", e.name());
        assert!(r.directions[2].translation_m > 0.02, "{}: {r:#?}", e.name());
        assert!(!held(&r), "{}: {r:#?}", e.name());
    }
}

/// rapier only, as the next test: at exact tangency with no squeeze MuJoCo's soft,
/// elliptic friction cone makes its own normal force (0.1-0.2 N here at 5-15 um of
/// penetration), so the object creeps out at ~2.5 cm/s instead of falling; a hard-
/// contact engine presses with no force. docs/protocols.md (Engines) has the numbers.
fn hard_contact_engines() -> Vec<&'static dyn Engine> {
    vec![&sim::Rapier]
}

#[test]
fn jaws_that_do_not_squeeze_do_not_hold() {
    for e in hard_contact_engines() {
        // Touching with no squeeze, the jaws press with no force: nothing grips the cube.
        let r = hold(e, &gripper(0.0, 0.0, 1.0), &cube());
        assert!(!held(&r), "{}: {r:#?}", e.name());
    }
}

#[test]
fn a_cube_out_of_reach_flies_the_analytic_distance() {
    // The cube 3 m above the gripper never meets it: under a force of m g for the hold
    // it moves g h^2 N (N + 1) / 2 along the force over the N = n x substeps
    // semi-implicit Euler substeps of h = dt / substeps, as the integrator would.
    let p = SqueezeParams::strict();
    let n = (p.hold_s / p.dt).round() as u32 * p.substeps;
    let want = free_fall(p.gravity, p.dt / f64::from(p.substeps), n);
    assert!((p.free_flight_m() - want).abs() < 1e-12);
    for e in engines() {
        let r = e
            .squeeze_test(
                &gripper(0.0, 0.2, 1.0),
                &cube(),
                IDENTITY,
                [0.0, 3.0, 0.0],
                &p,
                &AXES,
            )
            .unwrap();
        for (d, free) in r.directions.iter().zip(&r.free_from_s) {
            assert!(
                (d.translation_m - want).abs() < 1e-3 * want,
                "{}: {d:?} vs {want}",
                e.name()
            );
            assert!(free.is_some(), "{}", e.name());
            assert!(d.rotation_rad < 1e-6, "{}", e.name());
        }
        assert!(r.settle.translation_m < 1e-9, "{}", e.name());
    }
}

#[test]
fn the_same_scene_gives_the_same_bits() {
    for e in engines() {
        let run = || hold(e, &gripper(0.0, 0.2, 1.0), &cube());
        assert_eq!(run(), run(), "{}", e.name());
    }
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

/// A cylinder of radius `R`, 8 cm long along z, as one 32-sided prism hull
/// (500 kg/m^3: 79 g).
const R: f64 = 2.5 * CM;
fn cylinder() -> ObjectBody {
    cylinder_of(R)
}

/// The cylinder with radius `r`.
fn cylinder_of(r: f64) -> ObjectBody {
    let hull = (0..64)
        .map(|i| {
            let a = std::f64::consts::TAU * f64::from(i % 32) / 32.0;
            let z = if i < 32 { -4.0 * CM } else { 4.0 * CM };
            [r * a.cos(), r * a.sin(), z].map(|c| c as f32)
        })
        .collect();
    let volume = std::f64::consts::PI * r * r * 8.0 * CM;
    ObjectBody::new(&Decomposition { hulls: vec![hull] }, [0.0; 3], Some(volume)).unwrap()
}

/// A hand wrapped round [`cylinder`], its links the sides of the regular octagon that
/// circumscribes the cylinder's circle, 1 cm thick: the palm is the bottom side (outward
/// normal at 270 deg); four fingers side by side along z each take the three sides at
/// 225, 180 and 135 deg, and a thumb opposite them the sides at 315, 0 and 45 deg. The
/// top side is open. Hinges sit at the octagon's vertices, about the cylinder's axis,
/// each closing by `squeeze` rad with at most `torque` N m.
fn wrapped_cylinder_hand(squeeze: f64, torque: f64) -> ArticulatedHand {
    let half = R * (std::f64::consts::PI / 8.0).tan(); // half a side
    let vertex = |deg: f64| {
        let a = deg.to_radians();
        let r = R / (std::f64::consts::PI / 8.0).cos();
        [r * a.cos(), r * a.sin()]
    };
    // The box of the octagon side with outward normal at `deg`, over z in [z0, z1]
    // (a little short of the vertices, so that neighbours only meet at their hinge).
    let side = |deg: f64, z0: f64, z1: f64| -> Vec<[f64; 3]> {
        let a = deg.to_radians();
        let (n, t) = ([a.cos(), a.sin()], [-a.sin(), a.cos()]);
        let mut points = vec![];
        for radial in [R, R + CM] {
            for along in [-0.95 * half, 0.95 * half] {
                for z in [z0, z1] {
                    points.push([
                        radial * n[0] + along * t[0],
                        radial * n[1] + along * t[1],
                        z,
                    ]);
                }
            }
        }
        points
    };
    let mut links = vec![LinkSpec {
        name: "palm".into(),
        parent: None,
        points: side(270.0, -4.0 * CM, 4.0 * CM),
        faces: vec![],
        bone: [[0.0, -R, 0.0], [0.0, -R, 0.0]],
        joint: None,
    }];
    // A chain of three sides from the palm: the fingers go clockwise (normals 225, 180,
    // 135 deg) and close about -z, the thumb anticlockwise (315, 0, 45) about +z.
    let mut chain = |name: &str, clockwise: bool, z0: f64, z1: f64| {
        let step = if clockwise { -45.0 } else { 45.0 };
        let flex = [0.0, 0.0, if clockwise { -1.0 } else { 1.0 }];
        let mut parent = 0;
        for k in 1..=3 {
            let normal = 270.0 + step * f64::from(k);
            let [jx, jy] = vertex(normal - step / 2.0);
            let [ex, ey] = vertex(normal + step / 2.0);
            // Spread along the radius at the hinge, twist completing the frame.
            let r = (jx * jx + jy * jy).sqrt();
            let spread = [jx / r, jy / r, 0.0];
            let twist = [
                flex[1] * spread[2] - flex[2] * spread[1],
                flex[2] * spread[0] - flex[0] * spread[2],
                flex[0] * spread[1] - flex[1] * spread[0],
            ];
            let origin = [jx, jy, 0.5 * (z0 + z1)];
            links.push(LinkSpec {
                name: format!("{name}{k}"),
                parent: Some(parent),
                points: side(normal, z0, z1),
                faces: vec![],
                bone: [origin, [ex, ey, origin[2]]],
                joint: Some(JointSpec {
                    origin,
                    axes: [flex, spread, twist],
                    limits: [[-1.0, 1.0]; 3],
                    squeeze: [squeeze, 0.0, 0.0],
                    max_torque: [torque, 0.0, 0.0],
                    hinge: true,
                }),
            });
            parent = links.len() - 1;
        }
    };
    for (i, z) in [-3.0, -1.0, 1.0, 3.0].into_iter().enumerate() {
        chain(&format!("finger{i}_"), true, (z - 0.9) * CM, (z + 0.9) * CM);
    }
    chain("thumb", false, -1.5 * CM, 1.5 * CM);
    ArticulatedHand::new(&links).unwrap()
}

#[test]
fn a_cylinder_wrapped_by_palm_four_fingers_and_an_opposed_thumb_holds() {
    for e in engines() {
        // Across the axis the cylinder is enclosed (palm below, fingers and thumb on either
        // side and over its top corners): no direction frees it. Along the axis only
        // friction holds it: each hinge presses with up to 0.5 N m over a lever of about a
        // side (1 cm) to two, some 25 N per link; friction 1 on the 15 finger links gives
        // hundreds of N against the 0.77 N weight.
        let r = hold(e, &wrapped_cylinder_hand(0.2, 0.5), &cylinder());
        assert!(held(&r), "{}: {r:#?}", e.name());
    }
}

#[test]
fn the_wrapped_cylinder_slides_out_along_its_axis_without_a_squeeze() {
    for e in hard_contact_engines() {
        // The same wrap holding its pose but pressing with no force: enclosed across the
        // axis, nothing stops it along the axis (friction needs a normal force).
        let r = hold(e, &wrapped_cylinder_hand(0.0, 0.5), &cylinder());
        assert!(
            r.directions[4].translation_m > 0.02 || r.directions[5].translation_m > 0.02,
            "{}: {r:#?}",
            e.name()
        );
        assert!(!held(&r), "{}: {r:#?}", e.name());
    }
}

#[test]
fn an_open_wrap_lets_a_thinner_cylinder_go() {
    // The wrap 3 mm clear of a thinner cylinder all round and not squeezing: nothing
    // touches it, so along its axis it flies away on every engine.
    for e in engines() {
        let r = hold(
            e,
            &wrapped_cylinder_hand(0.0, 0.5),
            &cylinder_of(R - 0.3 * CM),
        );
        assert!(
            r.directions[4].translation_m > 0.02 && r.directions[5].translation_m > 0.02,
            "{}: {r:#?}",
            e.name()
        );
        assert!(!held(&r), "{}: {r:#?}", e.name());
    }
}
