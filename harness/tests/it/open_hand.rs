//! The built-in `open` hand: its skeleton is MANO's rest joints, posing moves what it
//! should and nothing else, the left hand is the right one mirrored, and the closed mesh
//! stays watertight, outward and unflipped over a sampled set of poses.

use harness::grasp::HandSpec;
use harness::hand::kinematics::N_JOINTS;
use harness::hand::mano::Side;
use harness::hand::skinned::{KEYPOINTS_21, NO_ZONE};
use harness::hand::{hand_model, open, poses, HandContext, HandMesh};
use harness::mesh::{cross, dot, sub, Mesh};
use harness::pose::Pose;

/// MANO's mean-shape rest joints (a copy of shared/reference/mano_rest_joints.json).
const REST_JOINTS: &str = include_str!("../../../scripts/open-hand/mano_rest_joints.json");

/// MANO's parents (mano_indices.json `parents_16`).
const PARENTS: [i64; 16] = [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14];

fn rest_joints() -> Vec<[f64; 3]> {
    let v: serde_json::Value = serde_json::from_str(REST_JOINTS).unwrap();
    serde_json::from_value(v["joints"].clone()).unwrap()
}

fn build(spec: serde_json::Value) -> HandMesh {
    let spec: HandSpec = serde_json::from_value(spec).unwrap();
    hand_model("open")
        .unwrap()
        .build(&spec, &HandContext::default())
        .unwrap()
}

/// The 16 joints of a posed hand, from its 21 keypoints.
fn joints(h: &HandMesh) -> Vec<[f64; 3]> {
    let k = h.keypoints.as_ref().unwrap();
    let mut out = vec![[0.0; 3]; N_JOINTS];
    for (slot, &j) in KEYPOINTS_21.iter().enumerate() {
        if j < N_JOINTS {
            out[j] = k[slot];
        }
    }
    out
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    dot(sub(a, b), sub(a, b)).sqrt()
}

/// Joint `j` and all joints below it.
fn subtree(j: usize) -> Vec<usize> {
    let mut out = vec![j];
    for (c, &parent) in PARENTS.iter().enumerate() {
        if parent >= 0 && out.contains(&(parent as usize)) {
            out.push(c);
        }
    }
    out
}

/// A deterministic pseudo-random stream in [-1, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

#[test]
fn the_zero_pose_is_the_rest_skeleton_and_the_template() {
    let t = [0.01, -0.02, 0.03];
    let h = build(serde_json::json!({"model": "open", "flat_hand_mean": true, "transl": t}));
    let want = rest_joints();
    for (j, (got, want)) in joints(&h).iter().zip(&want).enumerate() {
        let want = [want[0] + t[0], want[1] + t[1], want[2] + t[2]];
        assert!(dist(*got, want) < 1e-12, "joint {j}: {got:?} vs {want:?}");
    }
    let template = &open::hand(Side::Right).rig.v_template;
    for (got, v) in h.vertices.iter().zip(template) {
        assert!(dist(*got, [v[0] + t[0], v[1] + t[1], v[2] + t[2]]) < 1e-12);
    }
    let tips = h.fingertips.unwrap();
    let k = h.keypoints.as_ref().unwrap();
    for (finger, &slot) in [4, 8, 12, 16, 20].iter().enumerate() {
        assert_eq!(k[slot], h.vertices[tips[finger]]);
    }
}

#[test]
fn the_asset_is_a_hand_of_the_asked_size_with_zones_and_tips() {
    let hand = open::hand(Side::Right);
    let n = hand.rig.v_template.len();
    assert!((1000..=3000).contains(&n), "{n} vertices");
    assert_eq!(hand.contact_zones.len(), n);
    for zone in 0..6u8 {
        let count = hand.contact_zones.iter().filter(|&&z| z == zone).count();
        assert!(count >= 5, "zone {zone} has {count} vertices");
    }
    assert!(hand.contact_zones.iter().all(|&z| z < 6 || z == NO_ZONE));
    // Each tip lies beyond its finger's last joint (thumb3, index3, middle3, ring3,
    // pinky3), along the last bone, and touches that finger's zone.
    let j = rest_joints();
    let last = [(15, 14, 5u8), (3, 2, 1), (6, 5, 2), (12, 11, 3), (9, 8, 4)];
    for (tip, (j3, j2, zone)) in hand.fingertips.iter().zip(last) {
        let along = sub(j[j3], j[j2]);
        let beyond = dot(sub(hand.rig.v_template[*tip], j[j3]), along) / dot(along, along);
        assert!(
            beyond > 0.3,
            "tip {tip} lies {beyond} bone lengths past its joint"
        );
        let near_zone = hand.closed_faces.iter().any(|f| {
            f.contains(&(*tip as u32)) && f.iter().any(|&i| hand.contact_zones[i as usize] == zone)
        });
        assert!(near_zone, "tip {tip} touches no vertex of zone {zone}");
    }
    // Skinning weights: each vertex's sum to one.
    for row in hand.rig.weights.chunks_exact(N_JOINTS) {
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-3);
    }
    let closed = Mesh::new(hand.rig.v_template.clone(), hand.closed_faces.to_vec());
    assert!(closed.is_watertight());
    let v = closed.signed_volume() * 1e6;
    assert!((150.0..600.0).contains(&v), "hand volume {v} cm^3");
}

#[test]
fn a_right_angle_at_one_joint_moves_only_what_hangs_from_it() {
    let hand = open::hand(Side::Right);
    for joint in [2, 13, 7] {
        let mut hand_pose = vec![0.0; 45];
        hand_pose[3 * (joint - 1) + 2] = std::f64::consts::FRAC_PI_2;
        let h = build(serde_json::json!({"model": "open", "flat_hand_mean": true,
            "hand_pose": hand_pose}));
        let rest = rest_joints();
        let moved = subtree(joint);
        let r = Pose::rotation_from_axis_angle([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        let about = |p: [f64; 3]| {
            let d = sub(p, rest[joint]);
            [0, 1, 2].map(|a| rest[joint][a] + (0..3).map(|b| r[a][b] * d[b]).sum::<f64>())
        };
        for (j, got) in joints(&h).iter().enumerate() {
            let want = if moved.contains(&j) {
                about(rest[j])
            } else {
                rest[j]
            };
            assert!(dist(*got, want) < 1e-12, "bend {joint}: joint {j}");
        }
        let w = &hand.rig.weights;
        let (mut rigid, mut still) = (0, 0);
        for (i, (got, v)) in h.vertices.iter().zip(&hand.rig.v_template).enumerate() {
            let on: f64 = moved.iter().map(|&j| w[i * N_JOINTS + j]).sum();
            if on == 0.0 {
                assert!(
                    dist(*got, *v) < 1e-12,
                    "bend {joint}: vertex {i} has no weight below it"
                );
                still += 1;
            } else if (on - 1.0).abs() < 1e-12 {
                assert!(dist(*got, about(*v)) < 1e-12, "bend {joint}: vertex {i}");
                rigid += 1;
            }
        }
        assert!(
            rigid > 20 && still > 500,
            "bend {joint}: {rigid} rigid, {still} still"
        );
    }
}

#[test]
fn the_left_hand_is_the_right_one_mirrored() {
    let mut rng = Lcg(7);
    let pose: Vec<f64> = (0..45).map(|_| 0.5 * rng.next()).collect();
    let orient = [0.3, -0.7, 0.2];
    let t = [0.05, 0.01, -0.02];
    let mirror_aa = |a: &[f64]| -> Vec<f64> {
        a.chunks_exact(3)
            .flat_map(|c| [c[0], -c[1], -c[2]])
            .collect()
    };
    for flat in [true, false] {
        let right = build(serde_json::json!({"model": "open", "side": "right",
            "global_orient": orient, "hand_pose": pose, "transl": t, "flat_hand_mean": flat}));
        let left = build(serde_json::json!({"model": "open", "side": "left",
            "global_orient": mirror_aa(&orient), "hand_pose": mirror_aa(&pose),
            "transl": [-t[0], t[1], t[2]], "flat_hand_mean": flat}));
        for (r, l) in right.vertices.iter().zip(&left.vertices) {
            assert!(dist([-r[0], r[1], r[2]], *l) < 1e-12);
        }
        let (kr, kl) = (right.keypoints.unwrap(), left.keypoints.unwrap());
        for (r, l) in kr.iter().zip(&kl) {
            assert!(dist([-r[0], r[1], r[2]], *l) < 1e-12);
        }
        let closed = Mesh::new(left.vertices.clone(), left.closed_faces.clone());
        assert!(closed.is_watertight() && closed.signed_volume() > 0.0);
    }
}

/// Poses to check the mesh in: the named ones, then random articulations within a
/// hand's range (flexion -15..100 degrees, abduction and twist within 15) and random
/// global orientations.
fn sampled_poses() -> Vec<HandSpec> {
    let mut out: Vec<HandSpec> = poses::NAMES
        .iter()
        .map(|n| poses::named(n, "open", Side::Right).unwrap())
        .collect();
    let mut rng = Lcg(42);
    for _ in 0..20 {
        let mut hand_pose = Vec::new();
        for _ in 0..15 {
            let flex = (42.5 + 57.5 * rng.next()).to_radians();
            hand_pose.extend([
                15f64.to_radians() * rng.next(),
                15f64.to_radians() * rng.next(),
                flex,
            ]);
        }
        out.push(HandSpec {
            model: "open".into(),
            global_orient: Some((0..3).map(|_| 2.0 * rng.next()).collect()),
            hand_pose: Some(hand_pose),
            flat_hand_mean: Some(true),
            ..HandSpec::default()
        });
    }
    out
}

#[test]
fn the_closed_mesh_stays_watertight_outward_and_unflipped() {
    assert_eq!(poses::NAMES[..2], ["flat", "mean"]);
    let hand = open::hand(Side::Right);
    let rest = Mesh::new(hand.rig.v_template.clone(), hand.closed_faces.to_vec());
    let w = &hand.rig.weights;
    for (k, spec) in sampled_poses().iter().enumerate() {
        let h = hand_model("open")
            .unwrap()
            .build(spec, &HandContext::default())
            .unwrap();
        let posed = h.closed();
        assert!(posed.is_watertight(), "pose {k}");
        let v = posed.signed_volume();
        assert!(v > 0.7 * rest.signed_volume(), "pose {k}: volume {v}");
        // A face is flipped when its normal turns against its own joint's rotation of
        // its rest normal (the joint most weighted over its three vertices).
        let rotations = joint_rotations(spec);
        let mut flipped = 0;
        for (f, face) in posed.faces.iter().enumerate() {
            let j = (0..N_JOINTS)
                .max_by(|&a, &b| {
                    let s = |j: usize| {
                        face.iter()
                            .map(|&i| w[i as usize * N_JOINTS + j])
                            .sum::<f64>()
                    };
                    s(a).total_cmp(&s(b))
                })
                .unwrap();
            let [a, b, c] = rest.triangle(f);
            let n0 = cross(sub(b, a), sub(c, a));
            let n0 = [0, 1, 2].map(|x| (0..3).map(|y| rotations[j][x][y] * n0[y]).sum::<f64>());
            let [a, b, c] = posed.triangle(f);
            let n1 = cross(sub(b, a), sub(c, a));
            if dot(n1, n0) < 0.0 {
                flipped += 1;
            }
        }
        // Linear blend skinning (MANO's too) folds a few faces inside the deepest
        // flexion creases; the flat and the relaxed hand have none.
        let allowed = if k < 2 { 0 } else { posed.faces.len() / 100 };
        assert!(flipped <= allowed, "pose {k}: {flipped} flipped faces");
    }
}

/// Global rotation of each joint for a pose (the product along the chain).
fn joint_rotations(spec: &HandSpec) -> Vec<[[f64; 3]; 3]> {
    let mut pose = vec![0.0; 48];
    if let Some(g) = &spec.global_orient {
        pose[..3].copy_from_slice(g);
    }
    pose[3..].copy_from_slice(spec.hand_pose.as_ref().unwrap());
    if !spec.flat_hand_mean.unwrap_or(false) {
        for (p, m) in pose[3..].iter_mut().zip(&open::hand(Side::Right).mean_pose) {
            *p += m;
        }
    }
    let mut out: Vec<[[f64; 3]; 3]> = Vec::new();
    for j in 0..N_JOINTS {
        let r = Pose::rotation_from_axis_angle([pose[3 * j], pose[3 * j + 1], pose[3 * j + 2]]);
        out.push(if PARENTS[j] < 0 {
            r
        } else {
            let p = out[PARENTS[j] as usize];
            [0, 1, 2].map(|a| [0, 1, 2].map(|b| (0..3).map(|k| p[a][k] * r[k][b]).sum()))
        });
    }
    out
}

#[test]
fn the_relaxed_mean_pose_flexes_every_joint_toward_the_palm() {
    let hand = open::hand(Side::Right);
    let joints: [[f64; 3]; N_JOINTS] = rest_joints().try_into().unwrap();
    let axes = poses::flexion_axes(&joints, &hand.rig.parents);
    for (k, a) in hand.mean_pose.chunks_exact(3).enumerate() {
        let angle = dot([a[0], a[1], a[2]], [a[0], a[1], a[2]]).sqrt();
        let along = dot([a[0], a[1], a[2]], axes[k]);
        assert!(
            angle > 0.0 && (along - angle).abs() < 1e-6,
            "joint {}: {a:?}",
            k + 1
        );
        assert!(
            angle < 35f64.to_radians(),
            "joint {}: {angle} rad is not relaxed",
            k + 1
        );
    }
    // Flexion curls a fingertip toward the palm (-y).
    let flat = build(serde_json::json!({"model": "open", "flat_hand_mean": true}));
    let mean = build(serde_json::json!({"model": "open"}));
    for slot in [4, 8, 12, 16, 20] {
        let (f, m) = (
            flat.keypoints.as_ref().unwrap()[slot],
            mean.keypoints.as_ref().unwrap()[slot],
        );
        assert!(m[1] < f[1] - 0.005, "keypoint {slot}: {f:?} -> {m:?}");
    }
}

#[test]
fn an_open_hand_grasp_scores_under_every_protocol() {
    use harness::evaluate::{EvalOptions, Evaluator};
    use harness::objects::ObjectSet;
    use harness::protocol::PROTOCOLS;
    let dir = tempfile::tempdir().unwrap();
    let all = ObjectSet::primitives();
    let sphere = ObjectSet::from_meshes(
        "one",
        vec![("primitives/sphere".into(), all.objects[0].load().unwrap())],
    )
    .unwrap();
    let path = harness::demo::write_demo_grasps(&sphere, dir.path()).unwrap();
    let text = std::fs::read_to_string(path).unwrap();
    let wrap = text.lines().find(|l| l.contains("/wrap")).unwrap();
    let record = harness::grasp::parse_line(wrap).unwrap();
    assert_eq!(record.hand.model, "open");
    let warn = |_: String| {};
    for protocol in PROTOCOLS {
        let options = EvalOptions {
            simulate: false,
            ..EvalOptions::default()
        };
        let cache = sim::DecompositionCache::disabled();
        let ev = Evaluator::new(&sphere, protocol, options, cache, &warn);
        let f = ev.evaluate(&record, &HandContext::default()).unwrap();
        // Placed 1.5 mm into the sphere (radius 4 cm) and touching it; a depth to the
        // nearest object vertex (oakink) is at least that.
        // GraspTTA's ray test (f32, determinant offset) also counts some vertices far
        // from the finely tessellated sphere as inside, as the published code does:
        // under it the depth is at least the placement's.
        let depth = f.max_depth_cm;
        let graspttas = protocol.inside == harness::protocol::InsideTest::Parity;
        let ok = match protocol.depth {
            harness::protocol::DepthRule::Surface if graspttas => depth > 0.145,
            harness::protocol::DepthRule::Surface => (depth - 0.15).abs() < 0.005,
            harness::protocol::DepthRule::NearestVertex => depth > 0.145,
        };
        assert!(ok, "{}: {depth} cm", protocol.name);
        assert!(f.contact, "{}", protocol.name);
    }
}

/// The diversity figures through the whole pipeline: 20 grasps that differ only in
/// one finger's bend are 20 clusters (entropy ln 20, cluster size 0), however the hands
/// are turned and placed; 25 copies of one grasp are one cluster (0 and 0).
#[test]
fn diversity_of_open_hand_grasps() {
    use harness::evaluate::EvalOptions;
    use harness::objects::ObjectSet;
    let dir = tempfile::tempdir().unwrap();
    let record = |i: usize, bend: f64| {
        let mut pose = vec![0.0; 45];
        pose[2] = bend;
        serde_json::json!({
            "schema": "graspbench.grasp/v1", "id": format!("g{i}"),
            "object": "primitives/sphere", "method": "m",
            "hand": {"model": "open", "hand_pose": pose, "flat_hand_mean": true,
                     "global_orient": [0.1 * i as f64, 0.0, 0.3],
                     "transl": [0.2 + 0.01 * i as f64, 0.0, 0.0]},
        })
        .to_string()
    };
    let run = |name: &str, lines: Vec<String>| {
        let grasps = dir.path().join(format!("{name}.jsonl"));
        std::fs::write(&grasps, lines.join("\n") + "\n").unwrap();
        let report = harness::pipeline::run(
            &ObjectSet::primitives(),
            &grasps,
            &dir.path().join(name),
            harness::protocol::by_name("grasptta").unwrap(),
            EvalOptions {
                simulate: false,
                ..EvalOptions::default()
            },
            &harness::pipeline::RunOptions {
                threads: 2,
                shard: None,
            },
            &harness::pipeline::Quiet,
        )
        .unwrap();
        let f = &report.summary.methods["m"].figures;
        (
            f["entropy"].mean.unwrap(),
            f["cluster_size_cm"].mean.unwrap(),
            f["entropy"].n,
        )
    };
    let (e, size, n) = run(
        "distinct",
        (0..20).map(|i| record(i, 0.05 * i as f64)).collect(),
    );
    assert_eq!(n, 20);
    assert!((e - 20f64.ln()).abs() < 1e-12, "{e}");
    assert!(size.abs() < 1e-9, "{size}");
    let (e, size, _) = run("same", (0..25).map(|i| record(i, 0.4)).collect());
    assert!(e.abs() < 1e-12 && size.abs() < 1e-6, "{e} {size}");
}
