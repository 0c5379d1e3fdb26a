//! The `mano` hand model on MANO-structured files made here with small random contents
//! (MANO's 778-vertex, 16-joint layout, so the real tip and wrist indices apply): the
//! posed hand against closed forms computed in the test with explicit matrices.

use std::path::Path;

use harness::evaluate::{EvalOptions, Evaluator};
use harness::grasp::{parse_line, HandSpec};
use harness::hand::mano::{self, Side, WRIST_CAP_RIGHT};
use harness::hand::{hand_model, HandContext, HandMesh};
use harness::objects::ObjectSet;
use harness::protocol::by_name;

use crate::common::mano_fixture::*;

/// A MANO folder with both hands (the left one from another seed).
fn mano_dir() -> (tempfile::TempDir, Arrays, Arrays) {
    let dir = tempfile::tempdir().unwrap();
    let (right, left) = (random_model(0x9e37_79b9), random_model(0x51ed_2701));
    write_npz(&dir.path().join("MANO_RIGHT.npz"), &right);
    write_npz(&dir.path().join("MANO_LEFT.npz"), &left);
    (dir, right, left)
}

fn build(ctx: &HandContext, spec: serde_json::Value) -> Result<HandMesh, String> {
    let spec: HandSpec = serde_json::from_value(spec).unwrap();
    hand_model("mano")
        .and_then(|m| m.build(&spec, ctx))
        .map_err(|e| e.to_string())
}

fn ctx(dir: &Path) -> HandContext {
    HandContext::new(dir.to_path_buf(), Some(dir.to_path_buf()))
}

fn vertex(a: &Arrays, name: &str, i: usize) -> [f64; 3] {
    let v = &a[name].1;
    [v[3 * i], v[3 * i + 1], v[3 * i + 2]]
}

fn assert_close(got: [f64; 3], want: [f64; 3], what: &str) {
    let d = (0..3).map(|c| (got[c] - want[c]).abs()).fold(0.0, f64::max);
    assert!(d < 1e-12, "{what}: {got:?} vs {want:?}");
}

/// The rest joints J_regressor . v, computed here.
fn rest_joints(a: &Arrays, v: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let r = &a["J_regressor"].1;
    (0..J)
        .map(|j| {
            let mut p = [0.0; 3];
            for (i, q) in v.iter().enumerate() {
                for c in 0..3 {
                    p[c] += r[j * V + i] * q[c];
                }
            }
            p
        })
        .collect()
}

type M3 = [[f64; 3]; 3];

fn rot_z(t: f64) -> M3 {
    [
        [t.cos(), -t.sin(), 0.0],
        [t.sin(), t.cos(), 0.0],
        [0.0, 0.0, 1.0],
    ]
}

fn rot_x(t: f64) -> M3 {
    [
        [1.0, 0.0, 0.0],
        [0.0, t.cos(), -t.sin()],
        [0.0, t.sin(), t.cos()],
    ]
}

fn mul(m: &M3, p: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|a| (0..3).map(|b| m[a][b] * p[b]).sum())
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[test]
fn zero_pose_gives_the_template_plus_transl() {
    let (dir, right, _) = mano_dir();
    let t = [0.1, -0.2, 0.3];
    let h = build(
        &ctx(dir.path()),
        serde_json::json!({"model": "mano", "flat_hand_mean": true, "transl": t}),
    )
    .unwrap();
    assert_eq!(h.vertices.len(), V);
    for (i, p) in h.vertices.iter().enumerate() {
        assert_close(*p, add(vertex(&right, "v_template", i), t), "vertex");
    }
    let tmpl: Vec<_> = (0..V).map(|i| vertex(&right, "v_template", i)).collect();
    let joints = rest_joints(&right, &tmpl);
    let k = h.keypoints.as_ref().unwrap();
    assert_eq!(k.len(), 21);
    assert_close(k[0], add(joints[0], t), "wrist keypoint");
    assert_close(k[1], add(joints[13], t), "thumb1 keypoint");
    assert_close(k[4], h.vertices[745], "thumb tip keypoint");
    assert_close(k[20], h.vertices[673], "pinky tip keypoint");
    assert_eq!(h.open_faces.len(), 1538);
    assert_eq!(&h.closed_faces[..1538], &h.open_faces[..]);
    assert_eq!(&h.closed_faces[1538..], &WRIST_CAP_RIGHT[..]);
}

#[test]
fn a_bent_joint_matches_the_hand_computation() {
    let (dir, right, _) = mano_dir();
    let (alpha, theta) = (0.4, 0.9);
    let t = [0.01, 0.02, -0.03];
    let mut hand_pose = vec![0.0; 45];
    hand_pose[3..6].copy_from_slice(&[0.0, 0.0, theta]); // joint 2 (index2) about z
    let h = build(
        &ctx(dir.path()),
        serde_json::json!({"model": "mano", "flat_hand_mean": true, "transl": t,
            "global_orient": [alpha, 0.0, 0.0], "hand_pose": hand_pose}),
    )
    .unwrap();
    let (rg, r) = (rot_x(alpha), rot_z(theta));
    let tmpl: Vec<_> = (0..V).map(|i| vertex(&right, "v_template", i)).collect();
    let jt = rest_joints(&right, &tmpl);
    // Chain: G_3 * translate(-J_3) p = J_0 + Rg (J_2 - J_0 + R (p - J_2)).
    let chain = |p: [f64; 3]| {
        add(
            add(
                jt[0],
                mul(&rg, add(sub(jt[2], jt[0]), mul(&r, sub(p, jt[2])))),
            ),
            t,
        )
    };
    let k = h.keypoints.as_ref().unwrap();
    assert_close(k[7], chain(jt[3]), "index3 joint");
    assert_close(
        k[6],
        add(add(jt[0], mul(&rg, sub(jt[2], jt[0]))), t),
        "index2 joint",
    );
    assert_close(
        k[9],
        add(add(jt[0], mul(&rg, sub(jt[4], jt[0]))), t),
        "middle1 joint",
    );
    // The rigid vertex: template plus posedirs . (R - I) of joint 2 (features 9..18).
    let pd = &right["posedirs"].1;
    let mut rest = tmpl[RIGID_VERTEX];
    for (c, rc) in rest.iter_mut().enumerate() {
        for a in 0..3 {
            for b in 0..3 {
                let f = r[a][b] - (a == b) as u8 as f64;
                *rc += pd[(RIGID_VERTEX * 3 + c) * 135 + 9 + 3 * a + b] * f;
            }
        }
    }
    assert_close(
        h.vertices[RIGID_VERTEX],
        chain(rest),
        "vertex skinned to index3",
    );
}

#[test]
fn betas_shift_the_vertices_by_the_shape_blend_shapes() {
    let (dir, right, _) = mano_dir();
    let betas = [0.5, -1.0, 2.0];
    let h = build(
        &ctx(dir.path()),
        serde_json::json!({"model": "mano", "flat_hand_mean": true, "betas": betas}),
    )
    .unwrap();
    let sd = &right["shapedirs"].1;
    for (i, p) in h.vertices.iter().enumerate() {
        let want = [0, 1, 2].map(|c| {
            vertex(&right, "v_template", i)[c]
                + (0..3)
                    .map(|k| sd[(i * 3 + c) * 10 + k] * betas[k])
                    .sum::<f64>()
        });
        assert_close(*p, want, "shaped vertex");
    }
    let err = build(
        &ctx(dir.path()),
        serde_json::json!({"model": "mano", "betas": vec![0.0; 11]}),
    )
    .unwrap_err();
    assert!(err.contains("betas has 11 values"), "{err}");
}

/// An ASCII PLY of `v` (doubles) with a fan of faces, as a template file.
fn write_template(path: &Path, v: &[[f64; 3]]) {
    let faces = v.len() - 2;
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\nelement face {faces}\nproperty list uchar int vertex_indices\nend_header\n",
        v.len()
    );
    for p in v {
        s += &format!("{:e} {:e} {:e}\n", p[0], p[1], p[2]);
    }
    for i in 0..faces {
        s += &format!("3 {} {} {}\n", i, i + 1, i + 2);
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn a_subject_template_replaces_manos() {
    // Skinning is translation-equivariant in the rest shape (each joint regressor row
    // sums to 1): the template moved by d poses to the same hand moved by d, whatever
    // the pose and betas. The model's own template gives the plain hand.
    let (dir, right, _) = mano_dir();
    let template: Vec<[f64; 3]> = (0..V).map(|i| vertex(&right, "v_template", i)).collect();
    let d = [0.013, -0.021, 0.008];
    let moved: Vec<[f64; 3]> = template.iter().map(|p| add(*p, d)).collect();
    write_template(&dir.path().join("own.ply"), &template);
    write_template(&dir.path().join("moved.ply"), &moved);
    let mut rng = Rng(77);
    let mut v = |n: usize, s: f64| -> Vec<f64> { (0..n).map(|_| rng.sym(s)).collect() };
    let spec = serde_json::json!({"model": "mano", "global_orient": v(3, 1.0),
        "hand_pose": v(45, 0.7), "betas": v(10, 1.0), "transl": v(3, 0.1)});
    let with = |file: &str| {
        let mut s = spec.clone();
        s["v_template"] = serde_json::json!(file);
        build(&ctx(dir.path()), s)
    };
    let plain = build(&ctx(dir.path()), spec.clone()).unwrap();
    assert_eq!(with("own.ply").unwrap().vertices, plain.vertices);
    let shifted = with("moved.ply").unwrap();
    for (p, q) in shifted.vertices.iter().zip(&plain.vertices) {
        assert!(
            (0..3).all(|c| (p[c] - q[c] - d[c]).abs() < 1e-12),
            "{p:?} vs {q:?}"
        );
    }
    let keypoints = |h: &HandMesh| h.keypoints.clone().unwrap();
    for (p, q) in keypoints(&shifted).iter().zip(&keypoints(&plain)) {
        assert!(
            (0..3).all(|c| (p[c] - q[c] - d[c]).abs() < 1e-12),
            "joint {p:?} vs {q:?}"
        );
    }

    // A context reads each template once (records share a few subjects' templates): a
    // later change to the file reaches only a new context.
    let c = ctx(dir.path());
    let mut s = spec.clone();
    s["v_template"] = serde_json::json!("moved.ply");
    let first = build(&c, s.clone()).unwrap();
    write_template(&dir.path().join("moved.ply"), &template);
    assert_eq!(build(&c, s.clone()).unwrap().vertices, first.vertices);
    assert_eq!(build(&ctx(dir.path()), s).unwrap().vertices, plain.vertices);

    // Wrong files and wrong models say so.
    write_template(&dir.path().join("short.ply"), &template[..700]);
    let err = with("short.ply").unwrap_err();
    assert!(
        err.contains("short.ply") && err.contains("700 vertices"),
        "{err}"
    );
    assert!(with("absent.ply").unwrap_err().contains("absent.ply"));
    std::fs::write(dir.path().join("own.obj"), "v 0 0 0\n").unwrap();
    let err = with("own.obj").unwrap_err();
    assert!(
        err.contains("own.obj") && err.contains("give the template as PLY"),
        "{err}"
    );
    for model in ["open", "mesh"] {
        let spec: HandSpec = serde_json::from_value(serde_json::json!({
            "model": model, "path": "own.ply", "v_template": "own.ply"}))
        .unwrap();
        let err = hand_model(model)
            .unwrap()
            .build(&spec, &ctx(dir.path()))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("v_template") && err.contains(model),
            "{model}: {err}"
        );
    }
}

#[test]
fn pose_inputs_and_the_mean_agree() {
    let (dir, right, _) = mano_dir();
    let c = ctx(dir.path());
    let mut rng = Rng(7);
    let g: Vec<f64> = (0..3).map(|_| rng.sym(1.0)).collect();
    let p: Vec<f64> = (0..45).map(|_| rng.sym(0.5)).collect();
    let full: Vec<f64> = g.iter().chain(&p).copied().collect();
    let split = build(
        &c,
        serde_json::json!({"model": "mano", "global_orient": g, "hand_pose": p}),
    );
    let one = build(&c, serde_json::json!({"model": "mano", "hand_pose": full}));
    assert_eq!(split.unwrap().vertices, one.unwrap().vertices);
    // flat_hand_mean false (the default) adds hands_mean.
    let mean = &right["hands_mean"].1;
    let with_mean: Vec<f64> = p.iter().zip(mean).map(|(a, b)| a + b).collect();
    let default = build(
        &c,
        serde_json::json!({"model": "mano", "global_orient": g, "hand_pose": p}),
    );
    let flat = build(
        &c,
        serde_json::json!({"model": "mano", "global_orient": g, "hand_pose": with_mean, "flat_hand_mean": true}),
    );
    assert_eq!(default.unwrap().vertices, flat.unwrap().vertices);
    let err = build(
        &c,
        serde_json::json!({"model": "mano", "hand_pose": vec![0.0; 12]}),
    )
    .unwrap_err();
    assert!(err.contains("PCA poses are not accepted"), "{err}");
}

#[test]
fn the_left_hand_has_its_own_model_and_a_reversed_cap() {
    let (dir, _, left) = mano_dir();
    let h = build(
        &ctx(dir.path()),
        serde_json::json!({"model": "mano", "side": "left", "flat_hand_mean": true}),
    )
    .unwrap();
    assert_close(
        h.vertices[3],
        vertex(&left, "v_template", 3),
        "left template",
    );
    let cap: Vec<[u32; 3]> = WRIST_CAP_RIGHT.iter().map(|&[a, b, c]| [c, b, a]).collect();
    assert_eq!(&h.closed_faces[1538..], &cap[..]);
    assert_close(h.keypoints.unwrap()[12], h.vertices[445], "left middle tip");
}

#[test]
fn fortran_ordered_arrays_are_read_in_c_order() {
    let dir = tempfile::tempdir().unwrap();
    let a = random_model(3);
    write_npz_with(
        &dir.path().join("MANO_RIGHT.npz"),
        &a,
        &["v_template", "weights"],
    );
    let h = build(
        &ctx(dir.path()),
        serde_json::json!({"model": "mano", "flat_hand_mean": true}),
    )
    .unwrap();
    for (i, p) in h.vertices.iter().enumerate() {
        assert_close(*p, vertex(&a, "v_template", i), "vertex");
    }
}

fn load_error(arrays: &Arrays) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("MANO_RIGHT.npz");
    write_npz(&path, arrays);
    mano::read(&path, Side::Right).unwrap_err().to_string()
}

#[test]
fn bad_arrays_are_named() {
    let good = random_model(5);
    let mut a = good.clone();
    a.insert("weights", (vec![V as u64, 15], vec![0.0; V * 15]));
    let err = load_error(&a);
    assert!(
        err.contains("MANO_RIGHT.npz") && err.contains("array `weights` has shape [778, 15]"),
        "{err}"
    );
    let mut a = good.clone();
    a.remove("f");
    assert!(load_error(&a).contains("array `f` is missing"));
    let mut a = good.clone();
    a.get_mut("f").unwrap().1[7] = 900.0;
    assert!(load_error(&a).contains("array `f` has a face"));
    let mut a = good.clone();
    a.get_mut("kintree_table").unwrap().1[5] = 2.0;
    assert!(load_error(&a).contains("array `kintree_table` has parents"));
    let mut a = good;
    a.get_mut("posedirs").unwrap().1[11] = f64::NAN;
    assert!(load_error(&a).contains("array `posedirs` has a NaN"));
}

#[test]
fn missing_files_say_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let spec = serde_json::json!({"model": "mano"});
    let err = build(&HandContext::new(dir.path().into(), None), spec.clone()).unwrap_err();
    assert!(
        err.contains("--mano-dir") && err.contains("GRASPBENCH_MANO_DIR"),
        "{err}"
    );
    let err = build(&ctx(&dir.path().join("nowhere")), spec.clone()).unwrap_err();
    assert!(err.contains("MANO folder not found"), "{err}");
    let err = build(&ctx(dir.path()), spec.clone()).unwrap_err();
    assert!(
        err.contains("MANO_RIGHT.npz") && err.contains("not found"),
        "{err}"
    );
    std::fs::write(dir.path().join("MANO_RIGHT.pkl"), b"not read").unwrap();
    let err = build(&ctx(dir.path()), spec).unwrap_err();
    assert!(
        err.contains("MANO_RIGHT.pkl") && err.contains("not a readable MANO pickle"),
        "{err}"
    );
}

#[test]
fn a_mano_grasp_is_scored_end_to_end() {
    let (dir, _, _) = mano_dir();
    let objects = ObjectSet::open("builtin:primitives").unwrap();
    let warn = |_: String| {};
    let ev = Evaluator::new(
        &objects,
        by_name("grasptta").unwrap(),
        EvalOptions {
            simulate: false,
            ..EvalOptions::default()
        },
        sim::DecompositionCache::disabled(),
        &warn,
    );
    let line = r#"{"schema":"graspbench.grasp/v1","id":"g1","object":"primitives/sphere","hand":{"model":"mano","side":"right","global_orient":[0.1,0.2,0.3],"hand_pose":[0.05,0,0,0,0.1,0,0,0,0.2,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0],"betas":[0.1,0.2],"transl":[0.0,0.0,0.02]}}"#;
    let rec = parse_line(line).unwrap();
    let ctx = ctx(dir.path());
    let f = ev.evaluate(&rec, &ctx).unwrap();
    assert!(f.max_depth_cm.is_finite() && f.volume_cm3 >= 0.0);
    // The model is read once per context: a second grasp reuses it.
    assert!(ev.evaluate(&rec, &ctx).is_ok());
}
