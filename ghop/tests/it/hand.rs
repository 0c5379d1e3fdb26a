//! The hand in tensors against harness's f64 kinematics, its gradients against finite
//! differences, and field -> pose on a field whose pose is known.

use candle_core::{Device, Tensor, Var};
use ghop::fit::{field_of, field_to_pose, frame_centre};
use ghop::hand::{matrix_to_6d, rotation_6d, TensorHand};
use harness::grasp::HandSpec;
use harness::hand::open;
use harness::Side;

/// A deterministic articulation: the mean plus a spread of flexions.
fn articulation(seed: u64, spread: f64) -> Vec<f64> {
    let mean = open::hand(Side::Right).mean_pose;
    let mut s = seed;
    mean.iter()
        .map(|m| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            m + spread * (((s >> 33) as f64 / (1u64 << 31) as f64) - 0.5)
        })
        .collect()
}

#[test]
fn forward_matches_harness_kinematics() {
    let skinned = open::hand(Side::Right);
    let hand = TensorHand::new(skinned, &Device::Cpu).unwrap();
    for seed in 0..3 {
        let a = articulation(seed, 1.2);
        let spec = HandSpec {
            model: "open".into(),
            hand_pose: Some(a.clone()),
            flat_hand_mean: Some(true),
            ..Default::default()
        };
        let want = skinned.build(&spec).unwrap();
        let t =
            Tensor::from_vec(a.iter().map(|&x| x as f32).collect(), (1, 45), &Device::Cpu).unwrap();
        let got = hand.forward(&t).unwrap();
        let v = got.vertices.squeeze(0).unwrap().to_vec2::<f32>().unwrap();
        let mut worst = 0.0f64;
        for (p, q) in v.iter().zip(&want.vertices) {
            for k in 0..3 {
                worst = worst.max((p[k] as f64 - q[k]).abs());
            }
        }
        assert!(worst < 2e-6, "vertices differ by {worst} m");
        let kp = got.keypoints.squeeze(0).unwrap().to_vec2::<f32>().unwrap();
        for (p, q) in kp.iter().zip(want.keypoints.as_ref().unwrap()) {
            for k in 0..3 {
                assert!((p[k] as f64 - q[k]).abs() < 2e-6);
            }
        }
    }
}

#[test]
fn keypoint_gradients_match_finite_differences() {
    let hand = TensorHand::new(open::hand(Side::Right), &Device::Cpu).unwrap();
    let a = articulation(7, 1.0);
    let w: Vec<f32> = (0..63)
        .map(|i| ((i * 37 % 11) as f32 - 5.0) / 5.0)
        .collect();
    let w = Tensor::from_vec(w, (1, 21, 3), &Device::Cpu).unwrap();
    let f = |x: &[f64]| -> f64 {
        let t =
            Tensor::from_vec(x.iter().map(|&v| v as f32).collect(), (1, 45), &Device::Cpu).unwrap();
        let kp = hand.forward(&t).unwrap().keypoints;
        f64::from(
            (kp * &w)
                .unwrap()
                .sum_all()
                .unwrap()
                .to_scalar::<f32>()
                .unwrap(),
        )
    };
    let v = Var::from_tensor(
        &Tensor::from_vec(a.iter().map(|&x| x as f32).collect(), (1, 45), &Device::Cpu).unwrap(),
    )
    .unwrap();
    let loss = (hand.forward(v.as_tensor()).unwrap().keypoints * &w)
        .unwrap()
        .sum_all()
        .unwrap();
    let g = loss.backward().unwrap();
    let g = g
        .get(v.as_tensor())
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1::<f32>()
        .unwrap();
    for i in [0, 4, 9, 17, 26, 33, 40, 44] {
        let h = 1e-2;
        let (mut p, mut m) = (a.clone(), a.clone());
        p[i] += h;
        m[i] -= h;
        let fd = (f(&p) - f(&m)) / (2.0 * h);
        assert!(
            (fd - g[i] as f64).abs() < 2e-3 * (1.0 + fd.abs()),
            "d/dtheta[{i}]: analytic {} vs fd {fd}",
            g[i]
        );
    }
}

#[test]
fn rotation_6d_round_trips() {
    // A rotation about (1, 2, 2)/3 by 0.7 rad.
    let r = harness::pose::Pose::rotation_from_axis_angle([0.7 / 3.0, 1.4 / 3.0, 1.4 / 3.0]);
    let six = matrix_to_6d(&r);
    let t = Tensor::from_vec(six.map(|x| x as f32).to_vec(), (1, 6), &Device::Cpu).unwrap();
    let back = rotation_6d(&t)
        .unwrap()
        .squeeze(0)
        .unwrap()
        .to_vec2::<f32>()
        .unwrap();
    for i in 0..3 {
        for j in 0..3 {
            assert!((back[i][j] as f64 - r[i][j]).abs() < 1e-6);
        }
    }
}

/// G-HOP's L-BFGS settings bring the field of a flexed pose back from the mean pose:
/// the loss drops 5x and the keypoints land within 9 mm (a quarter of a field voxel).
#[test]
fn field_to_pose_recovers_a_known_pose() {
    let hand = TensorHand::new(open::hand(Side::Right), &Device::Cpu).unwrap();
    let a = articulation(3, 0.8);
    let truth =
        Tensor::from_vec(a.iter().map(|&x| x as f32).collect(), (1, 45), &Device::Cpu).unwrap();
    let target = field_of(&hand, &truth).unwrap();
    let (theta, report) = field_to_pose(&hand, &target).unwrap();
    assert!(report.last_loss < report.first_loss / 5.0, "{report:?}");
    let k_true = hand.forward(&truth).unwrap().keypoints;
    let worst = |theta: &Tensor| -> f32 {
        (hand.forward(theta).unwrap().keypoints - &k_true)
            .unwrap()
            .sqr()
            .unwrap()
            .sum(2)
            .unwrap()
            .sqrt()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap()
    };
    let err = worst(&theta);
    let err0 = worst(&hand.mean_pose().unsqueeze(0).unwrap());
    eprintln!("worst keypoint error: start {err0} m, fitted {err} m; {report:?}");
    // Within a quarter of the field's 37.5 mm voxel, from a start 7x further off.
    assert!(
        err < 0.009 && err0 > 0.04,
        "worst keypoint {err} m (start {err0}); {report:?}"
    );
    // The frame centre is the index knuckle moved 8 cm down y.
    let c = frame_centre(&hand);
    let j = open::hand(Side::Right).build(&HandSpec {
        model: "open".into(),
        ..Default::default()
    });
    let j5 = j.unwrap().keypoints.unwrap()[5];
    assert!((c[1] - (j5[1] - 0.08)).abs() < 1e-12 && (c[0] - j5[0]).abs() < 1e-12);
}
