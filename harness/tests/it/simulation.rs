//! Drop tests through the protocols, against free-fall kinematics and a pinch.

use crate::common;
use common::{score, translated};
use harness::mesh::Mesh;
use harness::primitives::{cuboid, icosphere, tessellated_box};

/// Symplectic Euler (rapier, bullet): after n steps of dt from rest, g dt^2 n(n+1)/2.
fn free_fall_cm(steps: f64) -> f64 {
    9.8 * (1.0f64 / 240.0).powi(2) * steps * (steps + 1.0) / 2.0 * 100.0
}

fn far_slab() -> Mesh {
    // Off every axis through the object, so no axis-aligned fall reaches it.
    translated(tessellated_box([0.02, 0.08, 0.08], 0.004), [1.0, 1.0, 1.0])
}

#[test]
fn a_grasp_that_misses_falls_freely() {
    let legacy = score("grasptta", icosphere(0.04, 3), far_slab(), true);
    let d = legacy.displacement_cm.unwrap();
    assert!(
        (d - free_fall_cm(35.0)).abs() < 1e-3,
        "{d} vs {}",
        free_fall_cm(35.0)
    ); // 10.72 cm
    let sim = legacy.sim.unwrap();
    assert_eq!(
        (sim.mode.as_str(), sim.failed, sim.success),
        ("legacy", false, Some(false))
    );
    assert_eq!(sim.directions[0].gravity, "+y");

    let strict = score("strict", icosphere(0.04, 3), far_slab(), true);
    let sim = strict.sim.unwrap();
    assert_eq!(sim.directions.len(), 6);
    for dir in &sim.directions {
        assert!(
            (dir.translation_cm - free_fall_cm(240.0)).abs() < 1e-2,
            "{dir:?}"
        );
        assert!(dir.rotation_deg.abs() < 1e-3);
    }
    assert_eq!(sim.success, Some(false));
}

/// Two tessellated slabs squeezing a 6 cm box 1.5 mm deep from either side in x hold it
/// under the legacy drop; one slab alone does not. Over strict's full second the box
/// slips (a static squeeze gives friction only through penetration recovery) but stays
/// far from a free fall, which one slab alone gives in some direction.
/// Two 2 cm slabs (5 cm square, tessellated every 5 mm), one on either side of a
/// 6 x 5 x 10 cm box, each `depth` (m) into it along x; the right one alone too.
fn pinch(depth: f64) -> (Mesh, Mesh, Mesh) {
    let pad = |x: f64| translated(tessellated_box([0.02, 0.05, 0.05], 0.005), [x, 0.0, 0.0]);
    let (left, right) = (pad(-0.03 - 0.01 + depth), pad(0.03 + 0.01 - depth));
    let mut both = left.clone();
    let base = both.vertices.len() as u32;
    both.vertices.extend(right.vertices.iter().copied());
    both.faces
        .extend(right.faces.iter().map(|f| f.map(|i| i + base)));
    (cuboid([0.06, 0.05, 0.10]), both, right)
}

#[test]
fn a_pinch_holds_and_one_finger_does_not() {
    let (object, both, right) = pinch(0.0015);
    let held = score("grasptta", object.clone(), both.clone(), true);
    assert_eq!(
        held.sim.as_ref().unwrap().success,
        Some(true),
        "{:?}",
        held.sim
    );
    // One pad alone pressing 1.5 mm from the side: pybullet pushes the box off it
    // (2.3 cm in 35 steps, the peer's scene); the calibrated legacy drop holds it
    // (0.08 cm), one of the disagreements docs/calibration.md reports, so the legacy
    // single pad is not asserted here.
    let squeezed = score("strict", object.clone(), both, true);
    assert!(
        squeezed.displacement_cm.unwrap() < 10.0,
        "{:?}",
        squeezed.sim
    );
    let one = score("strict", object, right, true);
    assert!(
        one.displacement_cm.unwrap() > 0.9 * free_fall_cm(240.0),
        "{:?}",
        one.sim
    );
}

/// A mesh hand cannot squeeze, so `strict` drops the object on it held still, where only
/// interpenetration grips: the pinch pushed 12 mm into the box (its slabs' centre vertex
/// then lies 12 mm from the nearest face, the box's side) is gated as a parametric hand
/// is, never simulated, and scored as dropped with the free fall of the whole drop.
#[test]
fn strict_gates_a_deep_mesh_hand_before_its_static_drop() {
    let (object, both, _) = pinch(0.012);
    let f = score("strict", object, both, true);
    assert!((f.max_depth_cm - 1.2).abs() < 1e-6, "{f:?}");
    let sim = f.sim.unwrap();
    assert_eq!(sim.sim_mode.as_deref(), Some("static"));
    assert_eq!(sim.success, Some(false));
    assert!(sim.directions.is_empty(), "{sim:?}");
    assert!(
        sim.sim_status.as_deref().unwrap().starts_with("gated"),
        "{sim:?}"
    );
    assert!((f.displacement_cm.unwrap() - free_fall_cm(240.0)).abs() < 1e-9);
    // The same pinch 8 mm in is not gated: it runs the six drops.
    let (object, both, _) = pinch(0.008);
    let sim = score("strict", object, both, true).sim.unwrap();
    assert_eq!(
        (sim.sim_mode.as_deref(), sim.directions.len()),
        (Some("static"), 6)
    );
}

/// A wall thinner than the hand's vertex spacing can pass through the hand with no hand
/// vertex in it, and a hand locked onto a wall holds it: `strict`'s gate also reads how
/// deep the object reaches into the hand. A 4 mm plate through the middle of a 3 cm cube
/// (the hand: its 8 corners, all 15 mm from the plate) has no max depth, and the plate's
/// deepest point of the 1 mm lattice inside the cube, (0.5, 0.5, 0.5) mm, is 14.5 mm
/// from the cube's faces: gated. The cube raised until its bottom face is 1 mm into the
/// plate is not (the deepest lattice point, at z = 1.5 mm, is 0.5 mm in): it runs the
/// six drops.
#[test]
fn strict_gates_a_hand_that_a_thin_wall_passes_through() {
    let plate = cuboid([0.10, 0.10, 0.004]);
    let f = score("strict", plate.clone(), cuboid([0.03; 3]), true);
    assert_eq!(f.max_depth_cm, 0.0, "{f:?}");
    let sim = f.sim.unwrap();
    assert_eq!(sim.success, Some(false));
    assert!(sim.directions.is_empty(), "{sim:?}");
    let status = sim.sim_status.unwrap();
    assert!(
        status.starts_with("gated: the object reaches 1.45 cm into the hand (max depth 0.00 cm)"),
        "{status}"
    );
    let touching = translated(cuboid([0.03; 3]), [0.0, 0.0, 0.016]);
    let sim = score("strict", plate, touching, true).sim.unwrap();
    assert_eq!(sim.directions.len(), 6, "{sim:?}");
    // And the protocols that reproduce published code do not gate: their drop runs.
    let legacy = score(
        "grasptta",
        cuboid([0.10, 0.10, 0.004]),
        cuboid([0.03; 3]),
        true,
    );
    assert_eq!(legacy.sim.unwrap().directions.len(), 1);
}

/// `oakink` reports the final centre's distance from the origin (its
/// `norm(pos_end)`): an object 10 cm off the origin that falls freely is
/// sqrt(10^2 + fall^2) cm away; at the origin it is the fall alone.
#[test]
fn oakink_displacement_counts_the_initial_offset() {
    let off = score(
        "oakink",
        translated(icosphere(0.04, 3), [0.1, 0.0, 0.0]),
        far_slab(),
        true,
    );
    let want = (10.0f64.powi(2) + free_fall_cm(35.0).powi(2)).sqrt();
    let d = off.displacement_cm.unwrap();
    assert!((d - want).abs() < 1e-3, "{d} vs {want}");
    let at_origin = score("oakink", icosphere(0.04, 3), far_slab(), true);
    assert!((at_origin.displacement_cm.unwrap() - free_fall_cm(35.0)).abs() < 1e-3);
    assert_eq!(off.sim.unwrap().mode, "legacy-from-origin");
}

/// The demo's records on the primitives, scored under `strict` with the articulated hand.
fn actuated_demo(
    engine: &'static dyn sim::Engine,
    edit: impl Fn(&mut harness::grasp::GraspRecord),
) -> Vec<(String, harness::results::Figures)> {
    use harness::evaluate::{EvalOptions, Evaluator};
    let dir = tempfile::tempdir().unwrap();
    let set = harness::objects::ObjectSet::primitives();
    let path = harness::demo::write_demo_grasps(&set, dir.path()).unwrap();
    let opts = EvalOptions {
        engine,
        ..EvalOptions::default()
    };
    let warn = |_: String| {};
    let strict = harness::protocol::by_name("strict").unwrap();
    let ev = Evaluator::new(
        &set,
        strict,
        opts,
        sim::DecompositionCache::disabled(),
        &warn,
    );
    let ctx = harness::hand::HandContext::new(dir.path().into(), None);
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| harness::grasp::parse_line(l).unwrap())
        .filter(|r| r.object == "primitives/cylinder" || r.object == "primitives/box")
        .map(|mut r| {
            edit(&mut r);
            let f = ev.evaluate(&r, &ctx).unwrap();
            (r.method.clone(), f)
        })
        .collect()
}

#[test]
fn the_articulated_hand_gates_deep_grasps_and_drops_hands_that_do_not_grip() {
    // Pushed 16 mm further along the palm normal (+y), every wrap is more than 12 mm in
    // (the box's 12.2 mm: its palm lies across the box's 6 cm top, whose sides are
    // near, so a 12 mm push leaves it 8.2 mm in), deeper than the 1 cm gate; touching
    // (a flat hand 1 mm short, which cannot squeeze) and missing (2 cm short) hands
    // never hold.
    for engine in sim::built_engines() {
        for (method, f) in actuated_demo(engine, |r| {
            if r.method == "wrap" {
                r.hand.transl.as_mut().unwrap()[1] += 0.016;
            }
        }) {
            let sim = f.sim.as_ref().unwrap();
            assert_eq!(sim.sim_mode.as_deref(), Some("actuated"));
            assert_eq!(sim.engine, engine.label());
            match method.as_str() {
                "wrap" => {
                    assert!(f.max_depth_cm > 1.2, "{f:?}");
                    assert_eq!(sim.success, Some(false));
                    assert!(sim.directions.is_empty());
                    assert!(
                        sim.sim_status.as_deref().unwrap().starts_with("gated"),
                        "{sim:?}"
                    );
                    // Counted as dropped: the free flight of a 0.5 s hold, 120 steps of
                    // 1/240 s in two substeps each (semi-implicit Euler: g h^2 N (N + 1) / 2).
                    let flight = 9.8 * (1.0f64 / 480.0).powi(2) * 240.0 * 241.0 / 2.0 * 100.0;
                    assert!((f.displacement_cm.unwrap() - flight).abs() < 1e-9, "{f:?}");
                }
                "touch" | "miss" => {
                    assert!(f.max_depth_cm < 1.0);
                    assert_eq!(sim.success, Some(false), "{method}: {sim:?}");
                    assert_eq!(sim.directions.len(), 6);
                }
                _ => {}
            }
        }
    }
}

#[test]
fn the_articulated_hand_gives_the_same_bits_twice() {
    for engine in sim::built_engines() {
        assert_eq!(actuated_demo(engine, |_| {}), actuated_demo(engine, |_| {}));
    }
}
