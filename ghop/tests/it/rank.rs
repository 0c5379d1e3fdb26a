//! `ghop::rank`: G-HOP's ranking score for any record, with common random numbers.
//! Expectations: identical hands under shared draws score identically (same input, same
//! noise); per-grasp draws differ; a hand 5 cm behind a touching grasp scores worse
//! than the grasp (on the primitives' 10 planner grasps, `-n 2 --seed 0`, at 10 steps x
//! 2 draws: all 10, by 0.07 to 0.20); a grasp sunk 8 cm into the object scores worse
//! than it (on those 10: sunk 4, 5 or 6 cm, 9 worse; the other, the mug's first, has
//! its palm toward the mug's cavity, so that sunk 4-6 cm the hand sits in the cavity
//! with only the 4 mm wall through it, 0.2 cm deep at most; sunk 8 cm it reaches the
//! far wall and all 10 score worse, by 0.06 to 0.36; docs/ghop.md); a mesh hand with
//! MANO's topology scores as the parametric hand whose joints and tips it carries.

use baselines::heuristic::Heuristic;
use ghop::rank::{noise_seed, Noise, ObjectRanker, RankOptions};
use harness::generate::{grasp_seed, GenerateOptions, GraspGenerator, Target};
use harness::grasp::GraspRecord;
use harness::hand::HandContext;
use harness::objects::{Builtin, ObjectSet};

use crate::common::mano_fixture::{self, write_npz};
use crate::common::prior;

/// Hands read without MANO files.
fn no_mano() -> HandContext {
    HandContext::default()
}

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
        ranker.score(&rec, &no_mano(), &shared).unwrap(),
        ranker.score(&twin, &no_mano(), &shared).unwrap()
    );
    let own = opts(Noise::PerGrasp);
    assert_ne!(
        noise_seed(&own, &spec.id, &rec.id),
        noise_seed(&own, &spec.id, &twin.id)
    );
    assert_ne!(
        ranker.score(&rec, &no_mano(), &own).unwrap(),
        ranker.score(&twin, &no_mano(), &own).unwrap()
    );
}

/// Each primitive's first planner grasp against itself sunk 8 cm, and the sphere's,
/// box's and mug's against themselves backed 5 cm away: each moved hand scores worse.
/// One ranker and one touching score per grasp serve both.
#[test]
fn a_grasp_sunk_8_cm_or_backed_5_cm_scores_worse_than_touching() {
    let shared = opts(Noise::Shared);
    for b in Builtin::ALL {
        let (spec, rec) = planner_grasp(b);
        let ranker = ObjectRanker::new(prior(), &spec, &spec.load().unwrap()).unwrap();
        let score = |r: &GraspRecord| ranker.score(r, &no_mano(), &shared).unwrap();
        let touching = score(&rec);
        let sunk = score(&backed(&rec, -0.08));
        assert!(sunk > touching, "{} sunk: {sunk} vs {touching}", spec.id);
        if matches!(b, Builtin::Sphere | Builtin::Box | Builtin::Mug) {
            let away = score(&backed(&rec, 0.05));
            assert!(away > touching, "{} away: {away} vs {touching}", spec.id);
        }
    }
}

#[test]
fn hands_the_prior_was_not_trained_on_are_refused_with_a_reason() {
    let (spec, rec) = planner_grasp(Builtin::Sphere);
    let ranker = ObjectRanker::new(prior(), &spec, &spec.load().unwrap()).unwrap();
    let mut left = rec.clone();
    left.hand.side = Some("left".into());
    let e = ranker
        .score(&left, &no_mano(), &opts(Noise::Shared))
        .unwrap_err()
        .to_string();
    assert!(e.contains("right `open` hands"), "{e}");
    let mut short = rec;
    short.hand.hand_pose = Some(vec![0.0; 44]);
    let e = ranker
        .score(&short, &no_mano(), &opts(Noise::Shared))
        .unwrap_err()
        .to_string();
    assert!(e.contains("45"), "{e}");
}

/// The planner's sphere grasp as a mesh hand with MANO's topology, and the MANO folder
/// whose model reads it: a MANO-structured model whose J_regressor picks vertex `j` for
/// joint `j`, and a mesh with the open hand's posed joints at those vertices and its
/// fingertips at MANO's tip vertices (the rest scattered about the wrist).
fn as_mano_mesh(dir: &std::path::Path, rec: &GraspRecord) -> GraspRecord {
    use harness::hand::mano::TIPS_RIGHT;
    use harness::hand::skinned::KEYPOINTS_21;
    let (v, j) = (mano_fixture::V, mano_fixture::J);
    let mut model = mano_fixture::random_model(5);
    model.insert(
        "J_regressor",
        mano_fixture::filled(vec![j as u64, v as u64], |k| (k % v == k / v) as u8 as f64),
    );
    // A strip over every vertex, in an order that a reader renumbers.
    let faces: Vec<[usize; 3]> = (0..1538)
        .map(|i| [i % v, (i + 1 + i / v) % v, (i + 3 + i / v) % v])
        .collect();
    let flat: Vec<f64> = faces.iter().flatten().map(|&i| i as f64).collect();
    model.insert("f", (vec![1538, 3], flat));
    write_npz(&dir.join("MANO_RIGHT.npz"), &model);

    let posed = harness::hand::hand_model("open")
        .unwrap()
        .build(&rec.hand, &no_mano())
        .unwrap();
    let keypoints = posed.keypoints.unwrap();
    let mut points = [[0.0; 3]; 21]; // 16 joints, then 5 tips
    for (k, &i) in KEYPOINTS_21.iter().enumerate() {
        points[i] = keypoints[k];
    }
    let mut rng = mano_fixture::Rng(9);
    let mut vertices: Vec<[f64; 3]> = (0..v)
        .map(|_| std::array::from_fn(|c| points[0][c] + rng.sym(0.05)))
        .collect();
    vertices[..16].copy_from_slice(&points[..16]);
    for (t, &i) in TIPS_RIGHT.iter().enumerate() {
        vertices[i] = points[16 + t];
    }
    let mut obj = String::new();
    for p in &vertices {
        obj.push_str(&format!("v {:e} {:e} {:e}\n", p[0], p[1], p[2]));
    }
    for f in &faces {
        obj.push_str(&format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1));
    }
    std::fs::write(dir.join("hand.obj"), obj).unwrap();
    let mut mesh = rec.clone();
    mesh.hand = serde_json::from_value(serde_json::json!({
        "model": "mesh", "side": "right", "path": "hand.obj"
    }))
    .unwrap();
    mesh
}

#[test]
fn a_mesh_hand_with_manos_topology_scores_as_the_hand_it_carries() {
    let (spec, rec) = planner_grasp(Builtin::Sphere);
    let ranker = ObjectRanker::new(prior(), &spec, &spec.load().unwrap()).unwrap();
    let shared = opts(Noise::Shared);
    let dir = tempfile::tempdir().unwrap();
    let mesh = as_mano_mesh(dir.path(), &rec);
    let mano = HandContext::new(dir.path().to_path_buf(), Some(dir.path().to_path_buf()));
    let want = ranker.score(&rec, &no_mano(), &shared).unwrap();
    let got = ranker.score(&mesh, &mano, &shared).unwrap();
    // The same keypoints in the same frame, up to f32 rounding.
    assert!(
        (got - want).abs() <= 1e-5 * want.abs(),
        "mesh {got} vs parametric {want}"
    );
    let away = ranker
        .score(&backed(&rec, 0.05), &no_mano(), &shared)
        .unwrap();
    assert!((away - want).abs() > 100.0 * (got - want).abs());

    // Without the MANO files, or with another topology, the record says why.
    let here = HandContext::new(dir.path().to_path_buf(), None);
    let e = ranker.score(&mesh, &here, &shared).unwrap_err().to_string();
    assert!(e.contains("give --mano-dir"), "{e}");
    let text = std::fs::read_to_string(dir.path().join("hand.obj")).unwrap();
    let fewer: Vec<&str> = text.lines().take(text.lines().count() - 1).collect();
    std::fs::write(dir.path().join("hand.obj"), fewer.join("\n")).unwrap();
    let e = ranker.score(&mesh, &mano, &shared).unwrap_err().to_string();
    assert!(e.contains("MANO's topology"), "{e}");
}
