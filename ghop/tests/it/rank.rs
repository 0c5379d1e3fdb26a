//! `ghop::rank`: G-HOP's ranking score for any record, with common random numbers.
//! Expectations: identical hands under shared draws score identically (same input, same
//! noise); per-grasp draws differ; a hand 5 cm behind a touching grasp scores worse
//! than the grasp (measured on the primitives' planner grasps at 10 steps x 2 draws: on
//! all 10, by 0.06 to 0.22).

use baselines::heuristic::Heuristic;
use ghop::rank::{noise_seed, Noise, ObjectRanker, RankOptions};
use harness::generate::{grasp_seed, GenerateOptions, GraspGenerator, Target};
use harness::grasp::GraspRecord;
use harness::objects::{Builtin, ObjectSet};

use crate::common::prior;

fn opts(noise: Noise) -> RankOptions {
    RankOptions {
        steps: (0..10).map(|i| i * 10).collect(),
        draws: 2,
        seed: 0,
        noise,
    }
}

/// The planner's first grasp of a primitive, as `generate` writes it.
fn planner_grasp(b: Builtin) -> (harness::objects::ObjectSpec, GraspRecord) {
    let set = ObjectSet::primitives();
    let spec = set
        .get(&format!("primitives/{}", b.name()))
        .unwrap()
        .clone();
    let mesh = spec.load().unwrap();
    let prepared = Heuristic
        .prepare(&Target {
            spec: &spec,
            mesh: &mesh,
        })
        .unwrap();
    let mut rec = prepared
        .grasp(0, grasp_seed(0, &spec.id, 0), &GenerateOptions::default())
        .unwrap();
    rec.id = format!("{}/heuristic/0000", spec.id);
    rec.object = spec.id.clone();
    (spec, rec)
}

/// The record moved `d` metres back along its palm normal (+y of the open hand).
fn backed(rec: &GraspRecord, d: f64) -> GraspRecord {
    let mut r = rec.clone();
    let rot = harness::Pose::rotation_from_axis_angle(
        r.hand.global_orient.as_deref().unwrap().try_into().unwrap(),
    );
    let t = r.hand.transl.as_mut().unwrap();
    for i in 0..3 {
        t[i] += d * rot[i][1];
    }
    r.id = format!("{}/back{d}", rec.id);
    r
}

#[test]
fn identical_hands_score_identically_under_shared_draws_only() {
    let (spec, rec) = planner_grasp(Builtin::Sphere);
    let ranker = ObjectRanker::new(prior(), &spec, &spec.load().unwrap()).unwrap();
    let mut twin = rec.clone();
    twin.id = "another id".into();
    let shared = opts(Noise::Shared);
    assert_eq!(
        ranker.score(&rec, &shared).unwrap(),
        ranker.score(&twin, &shared).unwrap()
    );
    let own = opts(Noise::PerGrasp);
    assert_ne!(
        noise_seed(&own, &spec.id, &rec.id),
        noise_seed(&own, &spec.id, &twin.id)
    );
    assert_ne!(
        ranker.score(&rec, &own).unwrap(),
        ranker.score(&twin, &own).unwrap()
    );
}

#[test]
fn a_hand_5_cm_behind_the_grasp_scores_worse() {
    let shared = opts(Noise::Shared);
    for b in [Builtin::Sphere, Builtin::Box, Builtin::Mug] {
        let (spec, rec) = planner_grasp(b);
        let ranker = ObjectRanker::new(prior(), &spec, &spec.load().unwrap()).unwrap();
        let touching = ranker.score(&rec, &shared).unwrap();
        let away = ranker.score(&backed(&rec, 0.05), &shared).unwrap();
        assert!(away > touching, "{}: {away} vs {touching}", spec.id);
    }
}

#[test]
fn hands_the_prior_was_not_trained_on_are_refused_with_a_reason() {
    let (spec, rec) = planner_grasp(Builtin::Sphere);
    let ranker = ObjectRanker::new(prior(), &spec, &spec.load().unwrap()).unwrap();
    let mut left = rec.clone();
    left.hand.side = Some("left".into());
    let e = ranker
        .score(&left, &opts(Noise::Shared))
        .unwrap_err()
        .to_string();
    assert!(e.contains("right `open` hands"), "{e}");
    let mut short = rec;
    short.hand.hand_pose = Some(vec![0.0; 44]);
    let e = ranker
        .score(&short, &opts(Noise::Shared))
        .unwrap_err()
        .to_string();
    assert!(e.contains("45"), "{e}");
}
