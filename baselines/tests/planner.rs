//! The native baselines (`heuristic`, `random`): determinism, contact and penetration
//! measured with the harness's own geometry on the posed record, refinement, and that
//! `random` is worse than `heuristic`.

use std::time::Instant;

use baselines::heuristic::{frame, Heuristic, Planner};
use baselines::random::RandomGrasps;
use harness::generate::{grasp_seed, GenerateOptions, GraspGenerator, Target};
use harness::geometry::{SurfaceMesh, WindingMesh};
use harness::grasp::GraspRecord;
use harness::hand::mano::Side;
use harness::hand::open;
use harness::mesh::{add, scale, Mesh};
use harness::objects::{Builtin, ObjectSet, ObjectSpec};

fn spec_of(b: Builtin) -> ObjectSpec {
    ObjectSet::primitives()
        .get(&format!("primitives/{}", b.name()))
        .unwrap()
        .clone()
}

/// `n` grasps of `g` on one object, as `generate_file` makes them (without the file).
fn grasps(g: &dyn GraspGenerator, b: Builtin, n: usize, seed: u64) -> Vec<GraspRecord> {
    let spec = spec_of(b);
    let mesh = spec.load().unwrap();
    let prepared = g
        .prepare(&Target {
            spec: &spec,
            mesh: &mesh,
        })
        .unwrap();
    let opts = GenerateOptions::default();
    (0..n)
        .map(|k| {
            prepared
                .grasp(k, grasp_seed(seed, &spec.id, k), &opts)
                .unwrap()
        })
        .collect()
}

/// (min signed distance, max depth) of the record's posed open hand, by the harness's
/// surface distance and winding-number inside test.
fn contact_and_depth(rec: &GraspRecord, mesh: &Mesh) -> (f64, f64) {
    let surface = SurfaceMesh::new(mesh, "object").unwrap();
    let winding = WindingMesh::new(mesh);
    let hand = open::hand(Side::Right).build(&rec.hand).unwrap();
    let mut min_sd = f64::INFINITY;
    let mut max_depth: f64 = 0.0;
    for &v in &hand.vertices {
        let d = surface.distance(v);
        let sd = if winding.contains(v) { -d } else { d };
        min_sd = min_sd.min(sd);
        max_depth = max_depth.max(-sd);
    }
    (min_sd, max_depth)
}

#[test]
fn same_seed_same_grasps_other_seed_other_grasps() {
    for g in [&Heuristic as &dyn GraspGenerator, &RandomGrasps] {
        let a = grasps(g, Builtin::Sphere, 2, 7);
        let b = grasps(g, Builtin::Sphere, 2, 7);
        let c = grasps(g, Builtin::Sphere, 2, 8);
        let json = |r: &[GraspRecord]| serde_json::to_string(r).unwrap();
        assert_eq!(json(&a), json(&b), "{}", g.name());
        assert_ne!(json(&a), json(&c), "{}", g.name());
        assert_ne!(
            serde_json::to_string(&a[0].hand).unwrap(),
            serde_json::to_string(&a[1].hand).unwrap()
        );
    }
}

#[test]
fn heuristic_grasps_touch_and_barely_penetrate_primitives() {
    for b in [Builtin::Sphere, Builtin::Box, Builtin::Cylinder] {
        let mesh = b.mesh();
        for rec in grasps(&Heuristic, b, 2, 0) {
            let (min_sd, depth) = contact_and_depth(&rec, &mesh);
            assert!(min_sd < 0.005, "{}: min signed distance {min_sd}", b.name());
            assert!(depth < 0.01, "{}: max depth {depth}", b.name());
            let h = &rec.hand;
            assert_eq!(h.model, "open");
            assert_eq!(h.hand_pose.as_ref().unwrap().len(), 45);
            assert_eq!(h.flat_hand_mean, Some(true));
        }
    }
}

#[test]
fn refinement_reduces_penetration_from_a_deep_start() {
    let mesh = Builtin::Sphere.mesh();
    let planner = Planner::new(&mesh, "sphere").unwrap();
    let hand = frame(Side::Right);
    let plan = planner.plan(hand, 3);
    // Push the planned hand 1.5 cm further in along the approach normal.
    let mut deep = plan.config.clone();
    deep.transl = add(deep.transl, scale(plan.approach_normal, -0.015));
    let before = planner.objective(hand, &deep);
    assert!(before.max_depth > 0.01, "{before:?}");
    let after = planner.objective(hand, &planner.refine(hand, &deep, 40));
    assert!(
        after.penetration < 0.5 * before.penetration && after.total() < before.total(),
        "before {before:?}, after {after:?}"
    );
    assert!(after.max_depth < before.max_depth);
}

#[test]
fn random_grasps_touch_less_often_than_heuristic_ones() {
    let mesh = Builtin::Box.mesh();
    let n = 6;
    let ratio = |g: &dyn GraspGenerator| {
        grasps(g, Builtin::Box, n, 1)
            .iter()
            .filter(|r| {
                let (min_sd, depth) = contact_and_depth(r, &mesh);
                min_sd < 0.005 && depth < 0.005
            })
            .count() as f64
            / n as f64
    };
    let (h, r) = (ratio(&Heuristic), ratio(&RandomGrasps));
    assert!(h > r, "heuristic {h} vs random {r}");
    assert_eq!(h, 1.0);
}

/// Quality and speed on the built-in primitives (run in release with `--ignored
/// --nocapture`).
#[test]
#[ignore]
fn measure_heuristic_on_primitives() {
    for b in Builtin::ALL {
        let mesh = b.mesh();
        let t = Instant::now();
        let recs = grasps(&Heuristic, b, 8, 0);
        let dt = t.elapsed().as_secs_f64();
        let stats: Vec<(f64, f64)> = recs.iter().map(|r| contact_and_depth(r, &mesh)).collect();
        let contact = stats.iter().filter(|s| s.0 < 0.005).count();
        let depth = stats.iter().map(|s| s.1).sum::<f64>() / stats.len() as f64;
        println!(
            "{:9} {} grasps {:.3} s/grasp contact {contact}/8 mean max depth {:.2} mm",
            b.name(),
            recs.len(),
            dt / recs.len() as f64,
            depth * 1000.0
        );
    }
}
