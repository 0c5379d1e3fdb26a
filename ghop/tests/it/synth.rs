//! G-HOP synthesis: the record <-> grid frames, the dynamic noise threshold, one SDS
//! step, gradients to every parameter, ranking with the shipped prior, and refinement.

use candle_core::{DType, Device, Tensor, Var};
use ghop::dataset::record_pose;
use ghop::diffusion::{seeded_noise, Guided};
use ghop::grid::{object_sdf_tensor, SDF_RES};
use ghop::interaction;
use ghop::prior::{max_step, rank_scores, sds_loss, Prior};
use ghop::synth::{grid_of, hand_in_object_frame, sds, SdsResult, SynthOptions};
use harness::grasp::{GraspRecord, HandSpec};
use harness::mesh::Mesh;
use harness::placement::SignedDistance;
use harness::Side;

use crate::common::prior;

fn sphere() -> Mesh {
    harness::primitives::icosphere(0.04, 3)
}

/// The 21 keypoints (template frame) of an articulation `[1, 45]`.
fn keypoints(p: &Prior, art: &Tensor) -> Vec<Vec<f32>> {
    let k = p.hand.forward(art).unwrap().keypoints;
    k.squeeze(0).unwrap().to_vec2::<f32>().unwrap()
}

/// A grasp of the sphere by the heuristic planner (seeded).
fn heuristic_grasp(mesh: &Mesh, seed: u64) -> GraspRecord {
    use baselines::hand_frame::frame;
    use baselines::heuristic::Planner;
    let planner = Planner::new(mesh, "sphere").unwrap();
    let hand = frame(Side::Right);
    let plan = planner.plan(hand, seed);
    GraspRecord {
        schema: None,
        id: format!("sphere/{seed}"),
        object: "sphere".into(),
        method: "heuristic".into(),
        seed: Some(seed),
        hand: hand.spec(&plan.config, "open"),
        object_pose: None,
        score: None,
        meta: None,
    }
}

/// `record_pose`'s transform maps the record's hand (built by harness in the object
/// frame) onto the tensor hand in the template frame: keypoints agree to float precision.
#[test]
fn record_pose_maps_the_record_hand_to_the_template_frame() {
    let mesh = sphere();
    let rec = heuristic_grasp(&mesh, 3);
    let built = harness::hand::open::hand(Side::Right)
        .build(&rec.hand)
        .unwrap();
    let (m, art) = record_pose(&rec, prior()).unwrap();
    let m = m.squeeze(0).unwrap().to_vec2::<f32>().unwrap();
    let kp = prior()
        .hand
        .forward(&art)
        .unwrap()
        .keypoints
        .squeeze(0)
        .unwrap();
    let kp = kp.to_vec2::<f32>().unwrap();
    for (p, q) in built.keypoints.unwrap().iter().zip(&kp) {
        for i in 0..3 {
            let h = (0..3).map(|j| m[i][j] as f64 * p[j]).sum::<f64>() + m[i][3] as f64;
            assert!((h - q[i] as f64).abs() < 2e-5, "{h} vs {}", q[i]);
        }
    }
}

/// A dataset's record (a `mano` hand with flat_hand_mean, the object moved by
/// `object_pose`) gives the grid of the same grasp as an `open` record in the object's
/// frame; a MANO hand without flat_hand_mean is refused by id.
#[test]
fn mano_records_with_an_object_pose_give_the_same_grid() {
    let p = prior();
    let mesh = sphere();
    let (sdf_u, norm) = object_sdf_tensor(&mesh, SDF_RES, &Device::Cpu).unwrap();
    let rec = heuristic_grasp(&mesh, 4);
    let grid = |rec: &GraspRecord| {
        let (m, art) = record_pose(rec, p).unwrap();
        interaction::build(&p.cfg, &p.first_stage(), &p.hand, &sdf_u, &norm, &m, &art).unwrap()
    };
    let want = grid(&rec);
    // Move object and hand together by a rigid motion G: object_pose = G, and the hand's
    // global rotation and translation composed with G (about the wrist joint J0).
    let g_rot = harness::pose::Pose::rotation_from_axis_angle([0.3, -1.1, 0.4]);
    let g_t = [0.2, -0.05, 0.7];
    let go = rec.hand.global_orient.clone().unwrap();
    let r = harness::pose::Pose::rotation_from_axis_angle([go[0], go[1], go[2]]);
    let gr: [[f64; 3]; 3] = std::array::from_fn(|i| {
        std::array::from_fn(|j| (0..3).map(|k| g_rot[i][k] * r[k][j]).sum())
    });
    // x' = G (R (x - J0) + J0 + t) + g_t = (G R)(x - J0) + J0 + t', t' = G (J0 + t) + g_t - J0.
    let j0 = p.hand.rest_joint(0);
    let t = rec.hand.transl.clone().unwrap();
    let t2: Vec<f64> = (0..3)
        .map(|i| (0..3).map(|k| g_rot[i][k] * (j0[k] + t[k])).sum::<f64>() + g_t[i] - j0[i])
        .collect();
    let mut moved = rec.clone();
    moved.hand.model = "mano".into();
    moved.hand.global_orient = Some(harness::pose::Pose::axis_angle_from_rotation(&gr).to_vec());
    moved.hand.transl = Some(t2);
    moved.object_pose = Some(
        serde_json::from_value(serde_json::json!({
            "rotation": g_rot,
            "translation": g_t,
        }))
        .unwrap(),
    );
    let got = grid(&moved);
    let diff = (got - want)
        .unwrap()
        .abs()
        .unwrap()
        .max_all()
        .unwrap()
        .to_scalar::<f32>()
        .unwrap();
    assert!(diff < 1e-3, "grids differ by {diff}");
    let mut bad = moved.clone();
    bad.hand.flat_hand_mean = None;
    let e = record_pose(&bad, p).unwrap_err().to_string();
    assert!(e.contains(&bad.id) && e.contains("flat_hand_mean"), "{e}");
}

#[test]
fn dynamic_threshold_matches_ghop_md() {
    // a = clamp((min + 0.2) / -0.8, 0, 1); max_step = int(100 (0.25 (1 - a) + 0.75 a)).
    assert_eq!(max_step(-1.0), 75);
    // a = 0.4999999999999999 in floating point: int(49.99...) = 49, as Python's int().
    assert_eq!(max_step(-0.6), 49);
    assert_eq!(max_step(-0.2), 25);
    assert_eq!(max_step(0.5), 25);
    assert_eq!(max_step(-0.4), 37); // a = 0.25: 100 * 0.375
}

/// The SDS loss's gradient reaches rotation, translation and articulation, and a small
/// step along it lowers the loss for the same noise draw (x0 held fixed).
#[test]
fn one_sds_step_lowers_the_loss_and_reaches_every_parameter() {
    let p = prior();
    let mesh = sphere();
    let (sdf_u, norm) = object_sdf_tensor(&mesh, SDF_RES, &Device::Cpu).unwrap();
    let rec = heuristic_grasp(&mesh, 5);
    let (m, art) = record_pose(&rec, p).unwrap();
    let m0 = m.squeeze(0).unwrap().to_vec2::<f32>().unwrap();
    // Parameters: a 6D rotation, a translation and the articulation.
    let r6 = Var::from_tensor(
        &Tensor::new(
            &[[m0[0][0], m0[0][1], m0[0][2], m0[1][0], m0[1][1], m0[1][2]]],
            &Device::Cpu,
        )
        .unwrap(),
    )
    .unwrap();
    let tv =
        Var::from_tensor(&Tensor::new(&[[m0[0][3], m0[1][3], m0[2][3]]], &Device::Cpu).unwrap())
            .unwrap();
    let theta = Var::from_tensor(&art).unwrap();
    let build = |r6: &Tensor, t: &Tensor, th: &Tensor| {
        let r = ghop::hand::rotation_6d(r6).unwrap();
        let top = Tensor::cat(&[&r, &t.unsqueeze(2).unwrap()], 2).unwrap();
        let bottom = Tensor::new(&[[[0f32, 0.0, 0.0, 1.0]]], &Device::Cpu).unwrap();
        let m = Tensor::cat(&[&top, &bottom], 1).unwrap();
        interaction::build(&p.cfg, &p.first_stage(), &p.hand, &sdf_u, &norm, &m, th).unwrap()
    };
    let x = build(r6.as_tensor(), tv.as_tensor(), theta.as_tensor());
    let i = 40;
    let noise = seeded_noise(x.dims(), 11, DType::F32, &Device::Cpu).unwrap();
    let x_t = p.respaced.q_sample(&x.detach(), i, &noise).unwrap();
    let cond = p
        .context(&[ghop::text::prompt("ball", false).unwrap()])
        .unwrap();
    let uncond = p.context(&[String::new()]).unwrap();
    let eps = p
        .guided_eps_at(&x_t, i, &cond, &uncond, 4.0, &Guided::All)
        .unwrap();
    let x0 = p
        .respaced
        .x0_from_eps(&x_t, i, &eps)
        .unwrap()
        .clamp(-1.0, 1.0)
        .unwrap();
    let abar = p.respaced.alphas_cumprod[i];
    let oc = p.cfg.object_channels();
    let loss = sds_loss(&x, &x0, abar, oc).unwrap();
    let grads = loss.backward().unwrap();
    let l0 = loss.to_scalar::<f32>().unwrap();
    let mut stepped = Vec::new();
    for v in [&r6, &tv, &theta] {
        let g = grads
            .get(v.as_tensor())
            .expect("gradient reaches the parameter");
        let norm = g
            .sqr()
            .unwrap()
            .sum_all()
            .unwrap()
            .sqrt()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(
            norm > 0.0 && norm.is_finite(),
            "zero or non-finite gradient"
        );
        stepped.push((v.as_tensor() - (g * (1e-3 / norm as f64)).unwrap()).unwrap());
    }
    let x1 = build(&stepped[0], &stepped[1], &stepped[2]);
    let l1 = sds_loss(&x1, &x0, abar, oc)
        .unwrap()
        .to_scalar::<f32>()
        .unwrap();
    assert!(l1 < l0, "SDS loss {l0} -> {l1} after a gradient step");
}

/// Penetration depth (m) of the hand of `spec` in the mesh: the deepest vertex.
fn max_depth(spec: &HandSpec, sdf: &SignedDistance) -> f64 {
    let built = harness::hand::open::hand(Side::Right).build(spec).unwrap();
    built
        .vertices
        .iter()
        .map(|v| -sdf.at(*v))
        .fold(0.0, f64::max)
}

/// A heuristic grasp pushed 1.5 cm into the object: refinement on the mesh pulls the
/// hand out (penetration at least halved).
#[test]
fn refinement_reduces_penetration() {
    let p = prior();
    let mesh = sphere();
    let sdf = SignedDistance::new(&mesh, "sphere")
        .unwrap()
        .with_sign_grid(&mesh, 32);
    let rec = heuristic_grasp(&mesh, 7);
    let (m, art) = record_pose(&rec, p).unwrap();
    let m = m.squeeze(0).unwrap().to_vec2::<f32>().unwrap();
    let rotation: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| m[i][j] as f64));
    // x_h = R x_o + t: moving the object centre (origin) 1.5 cm towards the palm's
    // keypoints pushes the hand in; the object's centre in h is t.
    let kp = keypoints(p, &art);
    let palm: Vec<f64> = (0..3).map(|k| (kp[0][k] + kp[9][k]) as f64 / 2.0).collect();
    let t: Vec<f64> = (0..3).map(|k| m[k][3] as f64).collect();
    let dir: Vec<f64> = (0..3).map(|k| palm[k] - t[k]).collect();
    let n = dir.iter().map(|d| d * d).sum::<f64>().sqrt();
    let pushed = SdsResult {
        rotation,
        translation: [0, 1, 2].map(|k| t[k] + 0.015 * dir[k] / n),
        articulation: art
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap()
            .into_iter()
            .map(f64::from)
            .collect(),
        loss_first: 0.0,
        loss_last: 0.0,
    };
    let (raw, _) = hand_in_object_frame(p, &pushed, &sdf, 0).unwrap();
    let (refined, (first, last)) = hand_in_object_frame(p, &pushed, &sdf, 101).unwrap();
    let (d0, d1) = (max_depth(&raw, &sdf), max_depth(&refined, &sdf));
    eprintln!(
        "penetration {:.2} cm -> {:.2} cm; refinement loss {first:.1} -> {last:.1}",
        d0 * 100.0,
        d1 * 100.0
    );
    assert!(d0 > 0.01, "the pushed hand penetrates ({d0} m)");
    assert!(d1 < 0.5 * d0, "refinement: {d0} -> {d1} m");
    assert!(last < first);
}

/// With the shipped prior, a hand sunk into the object's centre ranks worse (higher
/// score) than the heuristic planner's grasps, on the same noise draws.
#[test]
fn ranking_puts_a_penetrating_grasp_below_good_ones() {
    let p = prior();
    let mesh = sphere();
    let (sdf_u, norm) = object_sdf_tensor(&mesh, SDF_RES, &Device::Cpu).unwrap();
    let cond = p
        .context(&[ghop::text::prompt("ball", false).unwrap()])
        .unwrap();
    let steps: Vec<usize> = (0..100).step_by(10).collect();
    let mut good = Vec::new();
    for seed in [1, 2, 3] {
        let (m, art) = record_pose(&heuristic_grasp(&mesh, seed), p).unwrap();
        let x =
            interaction::build(&p.cfg, &p.first_stage(), &p.hand, &sdf_u, &norm, &m, &art).unwrap();
        good.push(rank_scores(p, &x, &cond, &steps, 2, &[9]).unwrap()[0]);
    }
    // The same hand with the object moved onto its palm centre: deep penetration.
    let (m, art) = record_pose(&heuristic_grasp(&mesh, 1), p).unwrap();
    let kp = keypoints(p, &art);
    let mut mv = m.squeeze(0).unwrap().to_vec2::<f32>().unwrap();
    for k in 0..3 {
        mv[k][3] = (kp[0][k] + kp[9][k]) / 2.0;
    }
    let m_bad = Tensor::new(mv, &Device::Cpu).unwrap().unsqueeze(0).unwrap();
    let x_bad = interaction::build(
        &p.cfg,
        &p.first_stage(),
        &p.hand,
        &sdf_u,
        &norm,
        &m_bad,
        &art,
    )
    .unwrap();
    let bad = rank_scores(p, &x_bad, &cond, &steps, 2, &[9]).unwrap()[0];
    eprintln!("scores: good {good:?}, penetrating {bad}");
    assert!(
        good.iter().all(|g| *g < bad),
        "good {good:?} vs penetrating {bad}"
    );
}

#[test]
fn dataset_grids_leave_out_records_they_cannot_use() {
    let p = prior();
    let objects = harness::objects::ObjectSet::open("builtin:primitives").unwrap();
    let mut good = heuristic_grasp(&sphere(), 2);
    good.object = "primitives/sphere".into();
    let mut left = good.clone();
    left.id = "left".into();
    left.hand.side = Some("left".into());
    let mut elsewhere = good.clone();
    elsewhere.id = "elsewhere".into();
    elsewhere.object = "ycb/025_mug".into();
    let records = [left, good.clone(), elsewhere];
    let (set, skipped) = ghop::dataset::build(&p.cfg, p, &records, &objects, |_, _| {}).unwrap();
    assert_eq!(set.ids, [good.id.clone()]);
    assert_eq!(set.x.dims()[0], 1);
    let ids: Vec<&str> = skipped.iter().map(|(id, _)| id.as_str()).collect();
    assert_eq!(ids, ["left", "elsewhere"]);
    assert!(skipped[0].1.contains("right"), "{}", skipped[0].1);
    assert!(skipped[1].1.contains("ycb/025_mug"), "{}", skipped[1].1);
    // Nothing usable: an error that says why.
    let Err(err) = ghop::dataset::build(&p.cfg, p, &records[..1], &objects, |_, _| {}) else {
        panic!("a left hand alone made grids");
    };
    let err = err.to_string();
    assert!(
        err.contains("all 1 left out") && err.contains("`left`"),
        "{err}"
    );
}

/// Several grasps in one batch: each is the grasp its seed makes alone (its own start,
/// respaced steps and noise in SDS, its own ranking draws), up to the float rounding of
/// the batched network; and the seeds do give different grasps.
#[test]
fn a_batch_gives_each_grasp_its_lone_result() {
    let p = prior();
    let mesh = sphere();
    let (sdf_u, norm) = object_sdf_tensor(&mesh, SDF_RES, &Device::Cpu).unwrap();
    let cond = p
        .context(&["an image of a hand grasping a ball".to_string()])
        .unwrap();
    let uncond = p.context(&[String::new()]).unwrap();
    let o = SynthOptions {
        iterations: 5,
        ..SynthOptions::default()
    };
    let seeds = [11u64, 12, 13];
    let run = |seeds: &[u64]| sds(p, &sdf_u, &norm, &cond, &uncond, &o, seeds).unwrap();
    let together = run(&seeds);
    assert_eq!(together.len(), 3);
    let close = |a: &[f64], b: &[f64], what: &str| {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-4, "{what}: {a:?} vs {b:?}");
        }
    };
    let grid = |s: &SdsResult| grid_of(p, &sdf_u, &norm, s).unwrap();
    let steps = [10usize, 60];
    let batch_scores = rank_scores(
        p,
        &Tensor::cat(&together.iter().map(grid).collect::<Vec<_>>(), 0).unwrap(),
        &cond.repeat((3, 1, 1)).unwrap(),
        &steps,
        2,
        &seeds,
    )
    .unwrap();
    for (k, &seed) in seeds.iter().enumerate() {
        let alone = run(&[seed]).pop().unwrap();
        let b = &together[k];
        close(&b.translation, &alone.translation, "translation");
        close(
            b.rotation.as_flattened(),
            alone.rotation.as_flattened(),
            "rotation",
        );
        close(&b.articulation, &alone.articulation, "articulation");
        close(
            &[b.loss_first, b.loss_last],
            &[alone.loss_first, alone.loss_last],
            "loss",
        );
        let score = rank_scores(p, &grid(&alone), &cond, &steps, 2, &[seed]).unwrap()[0];
        assert!(
            (batch_scores[k] - score).abs() < 1e-4 * score.abs(),
            "score {} vs {score}",
            batch_scores[k]
        );
    }
    let moved = (0..3)
        .map(|i| (together[0].translation[i] - together[1].translation[i]).abs())
        .fold(0.0, f64::max);
    assert!(moved > 1e-3, "seeds 11 and 12 start apart: {moved} m");
}
