//! The `grasptta` and `gf` adapters on files made in the layouts the original code
//! writes (GraspTTA's `gen_diverse_grasp_ho3d.py` JSON, Grasping Field's PLY meshes).

use std::path::Path;

use baselines::adapters::gf::GraspingField;
use std::sync::Arc;

use crate::common;
use baselines::adapters::grasptta::{GraspTta, CAM_EXTR};
use baselines::adapters::mano::pca_to_axis_angle;
use baselines::adapters::{adapter, adapters, Adapter, ImportOptions};
use common::mano_fixture;
use common::{mat_vec, max_diff, octahedron, opts, write, M3};
use harness::hand::kinematics::pose_rig;
use harness::hand::skinned::SkinnedHand;
use harness::mesh::Vec3;
use harness::Pose;
use harness::Side;
use serde_json::{json, Value};

// ---------------------------------------------------------------- helpers

/// A small deterministic generator (numbers in [0, 1)), standing in for np.random.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn matmul(a: &M3, b: &M3) -> M3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// A MANO stand-in: the open hand (its skeleton is MANO's mean-shape rest skeleton)
/// with an orthonormal 45x45 "hands_components".
fn test_mano() -> Arc<SkinnedHand> {
    let mut rng = Rng(7);
    let mut rows: Vec<[f64; 45]> = Vec::new();
    while rows.len() < 45 {
        let mut v: [f64; 45] = std::array::from_fn(|_| rng.next() - 0.5);
        for r in &rows {
            let d: f64 = v.iter().zip(r).map(|(a, b)| a * b).sum();
            for (a, b) in v.iter_mut().zip(r) {
                *a -= d * b;
            }
        }
        let n = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        rows.push(v.map(|a| a / n));
    }
    Arc::new(SkinnedHand {
        pca_components: Some(rows.into()),
        ..harness::hand::open::hand(Side::Right).clone()
    })
}

/// One grasp as `gen_diverse_grasp_ho3d.py` draws and stores it.
struct TtaGrasp {
    params: Vec<f64>, // 61
    rot: M3,
    trans: Vec3,
    angles: Vec3,
}

fn draw_grasp(rng: &mut Rng) -> TtaGrasp {
    let pi2 = std::f64::consts::PI * 2.0;
    let (tx, ty, tz) = (rng.next() * pi2, rng.next() * pi2, rng.next() * pi2);
    let rx = [
        [1.0, 0.0, 0.0],
        [0.0, tx.cos(), -tx.sin()],
        [0.0, tx.sin(), tx.cos()],
    ];
    let ry = [
        [ty.cos(), 0.0, ty.sin()],
        [0.0, 1.0, 0.0],
        [-ty.sin(), 0.0, ty.cos()],
    ];
    let rz = [
        [tz.cos(), -tz.sin(), 0.0],
        [tz.sin(), tz.cos(), 0.0],
        [0.0, 0.0, 1.0],
    ];
    let rot = matmul(&matmul(&rx, &ry), &rz);
    let base = [-0.0793, 0.0208, -0.6924];
    let trans = std::array::from_fn(|i| base[i] + rng.next() * 0.2);
    let mut params: Vec<f64> = (0..10).map(|_| (rng.next() - 0.5) * 1e-5).collect();
    params.extend((0..3).map(|_| (rng.next() - 0.5) * 6.0)); // global_orient
    params.extend((0..45).map(|_| (rng.next() - 0.5) * 2.0)); // PCA coefficients
    params.extend((0..3).map(|_| (rng.next() - 0.5) * 0.2)); // transl
    TtaGrasp {
        params,
        rot,
        trans,
        angles: [tx, ty, tz],
    }
}

/// The JSON exactly as the script dumps it (L138-154): `recon_param.tolist()` is
/// `[[61]]`, `R.tolist()` 3x4, `trans.tolist()` 3x1.
fn tta_json(grasps: &[TtaGrasp]) -> Value {
    json!({
        "recon_params": grasps.iter().map(|g| json!([g.params])).collect::<Vec<_>>(),
        "R_list": grasps.iter().map(|g| {
            (0..3).map(|i| json!([g.rot[i][0], g.rot[i][1], g.rot[i][2], g.trans[i]])).collect::<Vec<_>>()
        }).collect::<Vec<_>>(),
        "trans_list": grasps.iter().map(|g| json!([[g.trans[0]], [g.trans[1]], [g.trans[2]]])).collect::<Vec<_>>(),
        "r_list": grasps.iter().map(|g| json!(g.angles)).collect::<Vec<_>>(),
    })
}

fn write_json(dir: &Path, name: &str, v: &Value) {
    std::fs::write(dir.join(name), serde_json::to_string(v).unwrap()).unwrap();
}

/// The open hand posed by a full 48-value pose (the fork's `lbs` with zero betas).
fn hand_verts(pose48: &[f64], transl: &[f64]) -> Vec<Vec3> {
    let rig = &harness::hand::open::hand(Side::Right).rig;
    let pose: [f64; 48] = pose48.try_into().unwrap();
    pose_rig(rig, &pose, &[0.0; 10], [transl[0], transl[1], transl[2]]).vertices
}

// ---------------------------------------------------------------- GraspTTA

#[test]
fn registered_by_name() {
    let names: Vec<&str> = adapters().iter().map(|a| a.name()).collect();
    assert!(
        names.contains(&"grasptta") && names.contains(&"gf"),
        "{names:?}"
    );
    assert_eq!(adapter("grasptta").unwrap().name(), "grasptta");
    assert_eq!(adapter("gf").unwrap().name(), "gf");
}

#[test]
fn grasptta_object_lands_where_the_script_puts_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(1);
    let grasps: Vec<TtaGrasp> = (0..4).map(|_| draw_grasp(&mut rng)).collect();
    write_json(dir.path(), "obj_id_6.json", &tta_json(&grasps));
    let mano = test_mano();
    let got = GraspTta::with_mano(mano.clone())
        .import(&dir.path().join("obj_id_6.json"), &opts(dir.path()))
        .unwrap();
    assert_eq!(got.records.len(), 4);
    assert!(got.objects.is_empty(), "YCB ids need no manifest");
    // Object "mesh" vertices (metres, YCB-sized).
    let obj: Vec<Vec3> = (0..50)
        .map(|_| std::array::from_fn(|_| (rng.next() - 0.5) * 0.2))
        .collect();
    for (k, (g, rec)) in grasps.iter().zip(&got.records).enumerate() {
        // The script: obj_mesh_verts = (R[:3,:3] @ v.T + R[:3,3]).T, then .dot(cam_extr.T).
        let script: Vec<Vec3> = obj
            .iter()
            .map(|&v| {
                let p = mat_vec(&g.rot, v);
                let p = [p[0] + g.trans[0], p[1] + g.trans[1], p[2] + g.trans[2]];
                // p.dot(F.T) = F p for a row vector p.
                std::array::from_fn(|j| (0..3).map(|i| p[i] * CAM_EXTR[j][i]).sum())
            })
            .collect();
        let pose = rec.object_pose.as_ref().unwrap().resolve().unwrap();
        let ours: Vec<Vec3> = obj.iter().map(|&v| pose.apply(v)).collect();
        let d = max_diff(&script, &ours);
        assert!(d < 1e-9, "grasp {k}: object off by {d}");
        assert_eq!(rec.pose().unwrap(), pose);
    }
}

#[test]
fn grasptta_hand_lands_where_the_script_puts_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(2);
    let grasps: Vec<TtaGrasp> = (0..5).map(|_| draw_grasp(&mut rng)).collect();
    write_json(dir.path(), "obj_id_25.json", &tta_json(&grasps));
    let mano = test_mano();
    let got = GraspTta::with_mano(mano.clone())
        .import(&dir.path().join("obj_id_25.json"), &opts(dir.path()))
        .unwrap();
    for (k, (g, rec)) in grasps.iter().zip(&got.records).enumerate() {
        let h = &rec.hand;
        assert_eq!(h.model, "mano");
        assert_eq!(h.side.as_deref(), Some("right"));
        assert_eq!(h.flat_hand_mean, Some(true));
        assert_eq!(h.betas.as_deref(), Some(&[0.0; 10][..]));
        let p = &g.params;
        // The fork: hand_pose = c @ hands_components, + zero mean, lbs with zero betas,
        // + transl; then the evaluation's F v.
        let mut pose48 = p[10..13].to_vec();
        pose48.extend(pca_to_axis_angle(&mano, &p[13..58]).unwrap());
        let script: Vec<Vec3> = hand_verts(&pose48, &p[58..61])
            .into_iter()
            .map(|v| mat_vec(&CAM_EXTR, v))
            .collect();
        let mut ours48 = h.global_orient.clone().unwrap();
        let hp = h.hand_pose.clone().unwrap();
        assert_eq!(hp.len(), 45);
        ours48.extend(hp);
        let ours = hand_verts(&ours48, h.transl.as_ref().unwrap());
        let d = max_diff(&script, &ours);
        assert!(d < 1e-9, "grasp {k}: hand off by {d}");
        // The relative pose is vis_diverse_grasp.py's: inv(rot) (v_mano - trans).
        let pose = rec.pose().unwrap();
        let vis: Vec<Vec3> = hand_verts(&pose48, &p[58..61])
            .into_iter()
            .map(|v| {
                let q = [v[0] - g.trans[0], v[1] - g.trans[1], v[2] - g.trans[2]];
                std::array::from_fn(|j| (0..3).map(|i| g.rot[i][j] * q[i]).sum())
            })
            .collect();
        let back: Vec<Vec3> = ours.iter().map(|&v| pose.apply_inverse(v)).collect();
        let d = max_diff(&vis, &back);
        assert!(d < 1e-9, "grasp {k}: hand in the object frame off by {d}");
    }
}

#[test]
fn grasptta_counts_ids_and_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(3);
    let a: Vec<TtaGrasp> = (0..3).map(|_| draw_grasp(&mut rng)).collect();
    let b: Vec<TtaGrasp> = (0..2).map(|_| draw_grasp(&mut rng)).collect();
    write_json(dir.path(), "obj_id_25.json", &tta_json(&a));
    write_json(dir.path(), "obj_id_6.json", &tta_json(&b));
    std::fs::write(dir.path().join("notes.json"), "{}").unwrap(); // not GraspTTA's: ignored
    let got = GraspTta::with_mano(test_mano())
        .import(dir.path(), &opts(dir.path()))
        .unwrap();
    assert!(got.skipped.is_empty(), "{:?}", got.skipped);
    let ids: Vec<&str> = got.records.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "006_mustard_bottle/grasptta/0000",
            "006_mustard_bottle/grasptta/0001",
            "025_mug/grasptta/0000",
            "025_mug/grasptta/0001",
            "025_mug/grasptta/0002",
        ]
    );
    assert_eq!(got.records[0].object, "ycb/006_mustard_bottle");
    assert_eq!(got.records[4].object, "ycb/025_mug");
    assert!(got.records.iter().all(|r| r.method == "grasptta"));
    // Every record reads back through the harness's own parser.
    for r in &got.records {
        let line = serde_json::to_string(r).unwrap();
        let back = harness::grasp::parse_line(&line).unwrap();
        assert_eq!(back.id, r.id);
        assert_eq!(back.pose().unwrap(), r.pose().unwrap());
    }
    // The method option renames.
    let mine = GraspTta::with_mano(test_mano())
        .import(
            dir.path(),
            &ImportOptions {
                method: Some("tta-run2".into()),
                out_dir: dir.path().to_path_buf(),
            },
        )
        .unwrap();
    assert_eq!(mine.records[0].id, "006_mustard_bottle/tta-run2/0000");
    assert_eq!(mine.records[0].method, "tta-run2");
}

#[test]
fn grasptta_object_table_is_graspttas() {
    for (n, name) in baselines::adapters::grasptta::HO3D_OBJECTS {
        assert_eq!(name[..3].parse::<u32>().unwrap(), n);
    }
    let ids: Vec<u32> = baselines::adapters::grasptta::HO3D_OBJECTS
        .iter()
        .map(|(n, _)| *n)
        .collect();
    assert_eq!(ids, [3, 4, 6, 10, 11, 19, 21, 25, 35, 37]);
}

#[test]
fn grasptta_bad_files_are_skipped_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(4);
    let good: Vec<TtaGrasp> = (0..3).map(|_| draw_grasp(&mut rng)).collect();
    write_json(dir.path(), "obj_id_6.json", &tta_json(&good));
    // Truncated JSON.
    let text = serde_json::to_string(&tta_json(&good)).unwrap();
    std::fs::write(dir.path().join("obj_id_10.json"), &text[..text.len() / 2]).unwrap();
    // A 44-value hand pose in grasp 1 (60 parameters).
    let mut short: Vec<TtaGrasp> = (0..3).map(|_| draw_grasp(&mut rng)).collect();
    short[1].params.remove(20);
    write_json(dir.path(), "obj_id_11.json", &tta_json(&short));
    // A missing key.
    let mut v = tta_json(&good);
    v.as_object_mut().unwrap().remove("R_list");
    write_json(dir.path(), "obj_id_19.json", &v);
    // An R_list row of 3 values in grasp 2.
    let mut v = tta_json(&good);
    v["R_list"][2][1] = json!([1.0, 0.0, 0.0]);
    write_json(dir.path(), "obj_id_21.json", &v);
    // Lists of different lengths.
    let mut v = tta_json(&good);
    v["r_list"].as_array_mut().unwrap().pop();
    write_json(dir.path(), "obj_id_35.json", &v);
    // An object number GraspTTA does not have.
    write_json(dir.path(), "obj_id_7.json", &tta_json(&good));

    let got = GraspTta::with_mano(test_mano())
        .import(dir.path(), &opts(dir.path()))
        .unwrap();
    assert_eq!(got.records.len(), 3, "the good file still imports");
    assert!(got
        .records
        .iter()
        .all(|r| r.object == "ycb/006_mustard_bottle"));
    let why = |name: &str| -> String {
        got.skipped
            .iter()
            .find(|(p, _)| p.file_name().unwrap() == name)
            .unwrap_or_else(|| panic!("{name} not skipped: {:?}", got.skipped))
            .1
            .clone()
    };
    assert_eq!(got.skipped.len(), 6, "{:?}", got.skipped);
    assert!(
        why("obj_id_10.json").contains("not valid JSON"),
        "{}",
        why("obj_id_10.json")
    );
    let w = why("obj_id_11.json");
    assert!(w.contains("grasp 1") && w.contains("61"), "{w}");
    let w = why("obj_id_19.json");
    assert!(w.contains("R_list") && w.contains("missing"), "{w}");
    let w = why("obj_id_21.json");
    assert!(w.contains("grasp 2") && w.contains("R_list row 1"), "{w}");
    assert!(why("obj_id_35.json").contains("differ in length"));
    assert!(why("obj_id_7.json").contains("number 7"));

    // A single bad file is an error naming the file and the grasp.
    let err = GraspTta::with_mano(test_mano())
        .import(&dir.path().join("obj_id_11.json"), &opts(dir.path()))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("obj_id_11.json") && err.contains("grasp 1"),
        "{err}"
    );
    // A file not named obj_id_N.json cannot say its object.
    write_json(dir.path(), "grasps.json", &tta_json(&good));
    let err = GraspTta::with_mano(test_mano())
        .import(&dir.path().join("grasps.json"), &opts(dir.path()))
        .unwrap_err()
        .to_string();
    assert!(err.contains("obj_id_N.json"), "{err}");
}

#[test]
fn grasptta_needs_manos_components() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(5);
    write_json(
        dir.path(),
        "obj_id_6.json",
        &tta_json(&[draw_grasp(&mut rng)]),
    );
    // A MANO model without `hands_components`: the error says which array is missing.
    let mano = tempfile::tempdir().unwrap();
    let mut arrays = mano_fixture::random_model(3);
    arrays.remove("hands_components");
    mano_fixture::write_npz(&mano.path().join("MANO_RIGHT.npz"), &arrays);
    let model = harness::hand::mano::load(mano.path(), Side::Right).unwrap();
    let err = GraspTta::with_mano(Arc::new(model))
        .import(&dir.path().join("obj_id_6.json"), &opts(dir.path()))
        .unwrap_err()
        .to_string();
    assert!(err.contains("hands_components"), "{err}");
    if std::env::var_os("GRASPBENCH_MANO_DIR").is_none() {
        let err = GraspTta::default()
            .import(dir.path(), &opts(dir.path()))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("GRASPBENCH_MANO_DIR") && err.contains("PCA"),
            "{err}"
        );
    }
}

#[test]
fn grasptta_with_a_mano_npz_scores_the_scripts_hand() {
    // A MANO-structured model (random contents) as MANO_RIGHT.npz, hands_components in
    // Fortran order as numpy may store it.
    let mano_dir = tempfile::tempdir().unwrap();
    let arrays = mano_fixture::random_model(11);
    mano_fixture::write_npz_with(
        &mano_dir.path().join("MANO_RIGHT.npz"),
        &arrays,
        &["hands_components"],
    );
    let model = harness::hand::mano::load(mano_dir.path(), Side::Right).unwrap();
    let (_, c) = &arrays["hands_components"];
    let read = model.pca_components.as_deref().unwrap();
    for i in 0..45 {
        for j in 0..45 {
            assert_eq!(read[i][j], c[i * 45 + j], "component {i}, {j}");
        }
    }

    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(12);
    let grasps: Vec<TtaGrasp> = (0..3).map(|_| draw_grasp(&mut rng)).collect();
    write_json(dir.path(), "obj_id_35.json", &tta_json(&grasps));
    let got = GraspTta::with_mano(Arc::new(model.clone()))
        .import(dir.path(), &opts(dir.path()))
        .unwrap();
    assert_eq!(got.records.len(), 3);
    for (k, (g, rec)) in grasps.iter().zip(&got.records).enumerate() {
        assert_eq!(rec.object, "ycb/035_power_drill");
        let p = &g.params;
        // The fork's forward: c @ hands_components, zero mean, its own zero betas; then F.
        let mut pose: Vec<f64> = p[10..13].to_vec();
        pose.extend((0..45).map(|j| (0..45).map(|i| p[13 + i] * c[i * 45 + j]).sum::<f64>()));
        let pose: [f64; 48] = pose.try_into().unwrap();
        let script: Vec<Vec3> = pose_rig(&model.rig, &pose, &[0.0; 10], [p[58], p[59], p[60]])
            .vertices
            .into_iter()
            .map(|v| mat_vec(&CAM_EXTR, v))
            .collect();
        // The record through the harness's own MANO hand (flat_hand_mean, betas, transl).
        let ours = model.build(&rec.hand).unwrap().vertices;
        let d = max_diff(&script, &ours);
        assert!(d < 1e-9, "grasp {k}: hand off by {d}");
    }
}

#[test]
fn axis_angle_inverts_rodrigues_near_pi() {
    let mut rng = Rng(6);
    for k in 0..200 {
        let aa: Vec3 = std::array::from_fn(|_| (rng.next() - 0.5) * 7.0);
        let r = Pose::rotation_from_axis_angle(aa);
        let r = if k % 2 == 0 { matmul(&CAM_EXTR, &r) } else { r };
        let back = Pose::rotation_from_axis_angle(Pose::axis_angle_from_rotation(&r));
        let d = (0..3)
            .flat_map(|i| (0..3).map(move |j| (i, j)))
            .map(|(i, j)| (r[i][j] - back[i][j]).abs())
            .fold(0.0, f64::max);
        assert!(d < 1e-12, "{k}: {d}");
    }
    // Exactly pi, and the identity.
    let back = Pose::rotation_from_axis_angle(Pose::axis_angle_from_rotation(&CAM_EXTR));
    assert!((0..3).all(|i| (0..3).all(|j| (back[i][j] - CAM_EXTR[i][j]).abs() < 1e-12)));
    assert_eq!(
        Pose::axis_angle_from_rotation(&Pose::IDENTITY.rotation),
        [0.0; 3]
    );
}

// ---------------------------------------------------------------- Grasping Field

/// As trimesh's `export` writes PLY (pcl2mano.py L295): binary little-endian, float32
/// vertices, uchar-count int32 faces.
fn write_trimesh_ply(path: &Path, v: &[Vec3], f: &[[u32; 3]]) {
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\ncomment https://github.com/mikedh/trimesh\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        v.len(),
        f.len()
    )
    .into_bytes();
    for p in v {
        for c in p {
            out.extend((*c as f32).to_le_bytes());
        }
    }
    for t in f {
        out.push(3);
        for i in t {
            out.extend((*i as i32).to_le_bytes());
        }
    }
    write(path, &out);
}

/// As `customized_export_ply` writes the raw hand (utils/customized_export_ply.py):
/// ASCII, float xyz, uchar RGBA colours, `%f`.
fn write_gf_ascii_ply(path: &Path, v: &[Vec3], f: &[[u32; 3]]) {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        v.len(),
        f.len()
    );
    for p in v {
        s.push_str(&format!(
            "{:.6} {:.6} {:.6} 255 0 0 255\n",
            p[0], p[1], p[2]
        ));
    }
    for t in f {
        s.push_str(&format!("3 {} {} {}\n", t[0], t[1], t[2]));
    }
    write(path, s.as_bytes());
}

#[test]
fn gf_sample_grasp_output_with_default_inputs() {
    // GF's repo layout: input.json, input/box.obj, input/power_drill.obj, output/.
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("output");
    std::fs::create_dir_all(root.path().join("input")).unwrap();
    std::fs::write(
        root.path().join("input.json"),
        r#"{"filenames" : ["box.obj", "power_drill.obj"]}"#,
    )
    .unwrap();
    for name in ["box.obj", "power_drill.obj"] {
        std::fs::write(
            root.path().join("input").join(name),
            "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
        )
        .unwrap();
    }
    let mut written = Vec::new();
    for stem in ["box", "power_drill"] {
        for i in 0..5 {
            let (v, f) = octahedron([0.05 * i as f64, 0.02, -0.01], 0.04);
            write_trimesh_ply(
                &out.join("mano").join(format!("{stem}_{i}_hand_mano.ply")),
                &v,
                &f,
            );
            write_gf_ascii_ply(
                &out.join("meshes").join(format!("{stem}_{i}_hand.ply")),
                &v,
                &f,
            );
            written.push(v);
        }
    }
    let results = root.path().join("results");
    std::fs::create_dir_all(&results).unwrap();
    let got = GraspingField::default()
        .import(&out, &opts(&results))
        .unwrap();
    assert!(got.skipped.is_empty(), "{:?}", got.skipped);
    assert_eq!(got.records.len(), 10);
    let ids: Vec<&str> = got.records.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(ids[0], "box/gf/box_0");
    assert_eq!(ids[9], "power_drill/gf/power_drill_4");
    assert_eq!(got.records[7].object, "power_drill");
    assert_eq!(got.records[7].meta.as_ref().unwrap()["sample"], 2);
    // The objects are GF's inputs, at scale 1, in the hand's frame (no object_pose).
    assert_eq!(got.objects.len(), 2);
    assert_eq!(got.objects[0].id, "box");
    assert!(got.objects[0].mesh.ends_with("input/box.obj"));
    assert_eq!(got.objects[0].scale, 1.0);
    for (rec, v) in got.records.iter().zip(&written) {
        assert!(rec.object_pose.is_none());
        assert_eq!(rec.hand.model, "mesh");
        let rel = rec.hand.path.as_deref().unwrap();
        assert!(
            rel.starts_with("../output/mano/") && rel.ends_with("_hand_mano.ply"),
            "{rel}"
        );
        // The harness finds the hand relative to the records' folder, vertices intact.
        let mesh = harness::io::load_mesh(&results.join(rel), 1.0).unwrap();
        let d = max_diff(&mesh.vertices, v);
        assert!(d < 1e-7, "{rel}: off by {d}"); // float32 storage
        let line = serde_json::to_string(rec).unwrap();
        harness::grasp::parse_line(&line).unwrap();
    }
}

#[test]
fn gf_without_inputs_names_objects_by_stem_and_falls_back_to_raw_meshes() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("out");
    let (v, f) = octahedron([0.0, 0.0, 0.0], 0.05);
    write_trimesh_ply(&out.join("mano/bottle_2_0_hand_mano.ply"), &v, &f);
    // No fitted MANO for sample 1 (run without --label): the raw hand is read.
    write_gf_ascii_ply(&out.join("meshes/bottle_2_1_hand.ply"), &v, &f);
    let got = GraspingField::default().import(&out, &opts(&out)).unwrap();
    assert!(
        got.objects.is_empty(),
        "no inputs found: the user's manifest names them"
    );
    let recs: Vec<(&str, &str, &str)> = got
        .records
        .iter()
        .map(|r| {
            (
                r.id.as_str(),
                r.object.as_str(),
                r.hand.path.as_deref().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        recs,
        [
            (
                "bottle_2/gf/bottle_2_0",
                "bottle_2",
                "mano/bottle_2_0_hand_mano.ply"
            ),
            (
                "bottle_2/gf/bottle_2_1",
                "bottle_2",
                "meshes/bottle_2_1_hand.ply"
            ),
        ]
    );
    // Explicit inputs.
    let inputs = root.path().join("objs");
    std::fs::create_dir_all(&inputs).unwrap();
    let split = root.path().join("split.json");
    std::fs::write(&split, r#"{"filenames": ["ycb/bottle_2.obj"]}"#).unwrap();
    let got = GraspingField::with_inputs(&inputs, &split)
        .import(&out, &opts(&out))
        .unwrap();
    assert_eq!(got.objects.len(), 1);
    assert_eq!(got.objects[0].id, "bottle_2");
    assert!(got.objects[0].mesh.ends_with("objs/ycb/bottle_2.obj"));
}

#[test]
fn gf_image_task_lists_its_own_object() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("reconstruction_obman");
    let (v, f) = octahedron([0.0, 0.0, 0.0], 0.05);
    write_trimesh_ply(&out.join("mano/00007658_hand_mano.ply"), &v, &f);
    let (ov, of) = octahedron([0.05, 0.0, 0.0], 0.03);
    write_trimesh_ply(&out.join("meshes/00007658_obj.ply"), &ov, &of);
    let got = GraspingField::default().import(&out, &opts(&out)).unwrap();
    assert_eq!(got.records.len(), 1);
    assert_eq!(got.records[0].object, "gf/00007658");
    assert_eq!(got.objects.len(), 1);
    assert_eq!(got.objects[0].id, "gf/00007658");
    assert!(got.objects[0].mesh.ends_with("meshes/00007658_obj.ply"));
    // One hand file given directly.
    let got = GraspingField::default()
        .import(&out.join("mano/00007658_hand_mano.ply"), &opts(&out))
        .unwrap();
    assert_eq!(got.records.len(), 1);
    assert_eq!(got.objects.len(), 1);
}

#[test]
fn gf_bad_meshes_are_skipped_and_named() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("output");
    let (v, f) = octahedron([0.0, 0.0, 0.0], 0.05);
    write_trimesh_ply(&out.join("mano/box_0_hand_mano.ply"), &v, &f);
    // Truncated binary PLY.
    write_trimesh_ply(&out.join("mano/box_1_hand_mano.ply"), &v, &f);
    let p = out.join("mano/box_1_hand_mano.ply");
    let bytes = std::fs::read(&p).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() - 20]).unwrap();
    // Millimetres.
    let mm: Vec<Vec3> = v.iter().map(|p| p.map(|c| c * 1000.0)).collect();
    write_trimesh_ply(&out.join("mano/box_2_hand_mano.ply"), &mm, &f);
    let got = GraspingField::default().import(&out, &opts(&out)).unwrap();
    assert_eq!(got.records.len(), 1);
    assert_eq!(got.records[0].id, "box/gf/box_0");
    assert_eq!(got.skipped.len(), 2, "{:?}", got.skipped);
    assert!(got.skipped[0].0.ends_with("box_1_hand_mano.ply"));
    assert!(
        got.skipped[0].1.contains("box_1_hand_mano.ply"),
        "{}",
        got.skipped[0].1
    );
    assert!(
        got.skipped[1].1.contains("millimetres"),
        "{}",
        got.skipped[1].1
    );
    // A folder without GF's hands is an error.
    let empty = tempfile::tempdir().unwrap();
    let err = GraspingField::default()
        .import(empty.path(), &opts(empty.path()))
        .unwrap_err()
        .to_string();
    assert!(err.contains("_hand_mano.ply"), "{err}");
}
