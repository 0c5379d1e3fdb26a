//! The dataset adapters (`ho3d`, `obman`, `ghop-official`) on files written here in the
//! sources' layouts: pickles made byte by byte as Python 2's cPickle (protocol 2) and
//! Python 3's pickle (protocol 4) write dicts of numpy arrays, with the keys the real
//! files have. Frames are checked against the sources' own formulas, computed here.

use crate::common;
use baselines::adapters::adapter;
use common::pickle::{Pickler, Py};
use common::{mat_vec, opts, rodrigues, write};

fn arr(values: &[f64]) -> Py {
    Py::vec("f8", values)
}

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() < tol)
}

fn ho3d_meta(proto: u8, pose_len: usize, with_trans: bool) -> Vec<u8> {
    let pose: Vec<f64> = (0..pose_len).map(|i| 0.01 * i as f64).collect();
    let mut e = vec![
        ("handPose", arr(&pose)),
        ("handTrans", arr(&[0.02, -0.05, -0.6])),
        ("handBeta", arr(&[0.1; 10])),
        ("objRot", Py::Arr("f8", vec![3, 1], vec![0.3, -1.2, 0.5])),
        ("objName", Py::Str("006_mustard_bottle")),
        ("objLabel", Py::Int(5)),
        (
            "camMat",
            arr(&[614.0, 0.0, 320.0, 0.0, 614.0, 240.0, 0.0, 0.0, 1.0]),
        ),
        ("handJoints3D", Py::Arr("f4", vec![21, 3], vec![0.0; 63])),
    ];
    if with_trans {
        e.push(("objTrans", arr(&[0.05, 0.01, -0.55])));
    }
    Pickler::new(proto).dict(&e)
}

#[test]
fn ho3d_frames_records_and_skips() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("HO3D_v3");
    let train = root.join("train/ABF10/meta");
    write(&train.join("0000.pkl"), &ho3d_meta(2, 48, true));
    write(&train.join("0001.pkl"), &ho3d_meta(4, 48, true));
    let full = ho3d_meta(2, 48, true);
    write(&train.join("0002.pkl"), &full[..full.len() / 2]);
    write(&train.join("0003.pkl"), &ho3d_meta(2, 48, false));
    write(&train.join("0004.pkl"), &ho3d_meta(4, 45, true));
    let eval = Pickler::new(2).dict(&[
        ("handJoints3D", arr(&[0.0, 0.0, -0.5])),
        ("handPose", Py::None),
        ("handBoundingBox", arr(&[1.0, 2.0, 3.0, 4.0])),
        ("objRot", arr(&[0.0, 0.0, 0.1])),
        ("objTrans", arr(&[0.0, 0.0, -0.5])),
        ("objName", Py::Str("019_pitcher_base")),
    ]);
    write(&root.join("evaluation/SM1/meta/0000.pkl"), &eval);

    let got = adapter("ho3d")
        .unwrap()
        .import(&root, &opts(dir.path()))
        .unwrap();
    let ids: Vec<&str> = got.records.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(ids, ["ho3d/train/ABF10/0000", "ho3d/train/ABF10/0001"]);
    assert!(got.objects.is_empty());
    for rec in &got.records {
        assert_eq!(rec.object, "ycb/006_mustard_bottle");
        assert_eq!(rec.method, "ho3d");
        let h = &rec.hand;
        assert_eq!(h.model, "mano");
        assert_eq!(h.flat_hand_mean, Some(true));
        assert_eq!(h.global_orient.as_deref(), Some(&[0.0, 0.01, 0.02][..]));
        assert_eq!(h.hand_pose.as_ref().unwrap().len(), 45);
        assert!((h.hand_pose.as_ref().unwrap()[0] - 0.03).abs() < 1e-15);
        assert_eq!(h.transl.as_deref(), Some(&[0.02, -0.05, -0.6][..]));
        assert_eq!(h.betas.as_deref(), Some(&[0.1; 10][..]));
        // vis_HO3D.py: v @ cv2.Rodrigues(objRot)[0].T + objTrans.
        let v = [0.03, -0.07, 0.11];
        let want = mat_vec(&rodrigues(&[0.3, -1.2, 0.5]), v);
        let want = [want[0] + 0.05, want[1] + 0.01, want[2] - 0.55];
        let pose = rec.pose().unwrap();
        assert!(
            close(pose.apply(v), want, 1e-12),
            "{:?} {want:?}",
            pose.apply(v)
        );
    }
    let reason = |name: &str| -> String {
        let (_, why) = got
            .skipped
            .iter()
            .find(|(p, _)| p.ends_with(name))
            .unwrap_or_else(|| panic!("{name} not skipped: {:?}", got.skipped));
        why.clone()
    };
    assert_eq!(got.skipped.len(), 4, "{:?}", got.skipped);
    assert!(reason("train/ABF10/meta/0002.pkl").contains("truncated or corrupt"));
    assert!(reason("0003.pkl").contains("key `objTrans` is missing"));
    assert!(reason("0004.pkl").contains("key `handPose` has 45 values, expected 48"));
    let e = reason("evaluation/SM1/meta/0000.pkl");
    assert!(e.contains("handPose") && e.contains("evaluation"), "{e}");
    // The file is named in the error the command prints.
    assert!(got.skipped.iter().any(|(p, _)| p.ends_with("0002.pkl")));
}

/// A rigid transform times diag(s): ObMan's `affine_transform`.
fn obman_affine(s: f64) -> ([[f64; 3]; 3], [f64; 3], Vec<f64>) {
    let r = rodrigues(&[0.4, 0.9, -0.2]);
    let t = [0.01, 0.05, 0.6];
    let mut a = vec![];
    for i in 0..3 {
        a.extend([r[i][0] * s, r[i][1] * s, r[i][2] * s, t[i]]);
    }
    a.extend([0.0, 0.0, 0.0, 1.0]);
    (r, t, a)
}

fn obman_meta(affine: &[f64], scale: f64, with_pose: bool) -> Vec<u8> {
    let pose: Vec<f64> = (0..48).map(|i| 0.02 * (i as f64 - 3.0)).collect();
    let mut e = vec![
        ("side", Py::Str("right")),
        ("verts_3d", Py::Arr("f4", vec![778, 3], vec![0.0; 778 * 3])),
        ("coords_3d", Py::Arr("f4", vec![21, 3], vec![0.0; 63])),
        ("affine_transform", Py::Arr("f4", vec![4, 4], affine.to_vec())),
        ("obj_path", Py::Str("/sequoia/data2/dataset/shapenet/ShapeNetCore.v2/02876657/abc123/models/model_normalized.pkl")),
        ("obj_scale", Py::Float(scale)),
        ("sample_id", Py::Str("abc123")),
        ("class_id", Py::Str("02876657")),
        ("pca_pose", arr(&[0.0; 45])),
        ("grasp_quality", Py::Float(0.4)),
        ("hand_trans", arr(&[0.03, -0.02, 0.08])),
        ("hand_global_rot", arr(&pose[..3])),
        ("trans", arr(&[1.0, 2.0, 3.0])),
        ("shape", arr(&[0.5; 10])),
    ];
    if with_pose {
        e.push(("hand_pose", arr(&pose)));
    }
    Pickler::new(2).dict(&e)
}

#[test]
fn obman_frames_follow_its_loader() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("obman");
    let s = 0.15;
    let (r, t, a) = obman_affine(s);
    write(
        &root.join("test/meta/00000000.pkl"),
        &obman_meta(&a, s, true),
    );
    write(
        &root.join("test/meta/00000001.pkl"),
        &obman_meta(&a, 0.2, true),
    );
    write(
        &root.join("test/meta/00000002.pkl"),
        &obman_meta(&a, s, false),
    );
    let shapenet = dir.path().join("ShapeNetCore.v2");
    let obman = baselines::adapters::obman::ObMan {
        shapenet_root: Some(shapenet.clone()),
    };
    use baselines::adapters::Adapter;
    let got = obman.import(&root, &opts(dir.path())).unwrap();
    assert_eq!(got.records.len(), 1, "{:?}", got.skipped);
    let rec = &got.records[0];
    assert_eq!(rec.id, "obman/test/00000000");
    assert_eq!(rec.object, "shapenet/02876657/abc123@0.15");
    assert_eq!(got.objects.len(), 1);
    let obj = &got.objects[0];
    assert_eq!(obj.id, rec.object);
    assert_eq!(obj.scale, s);
    assert_eq!(
        obj.mesh,
        shapenet.join("02876657/abc123/models/model_normalized.obj")
    );

    // obman.py: cam_extr[:3, :3] @ (affine_transform @ [v, 1]); the record: pose(scale v).
    let af = |v: [f64; 3]| -> [f64; 3] {
        let a32: Vec<f64> = a.iter().map(|&x| x as f32 as f64).collect();
        let w = [0, 1, 2].map(|i| {
            a32[4 * i] * v[0] + a32[4 * i + 1] * v[1] + a32[4 * i + 2] * v[2] + a32[4 * i + 3]
        });
        [w[0], -w[1], -w[2]]
    };
    let v = [0.2, -0.4, 0.3];
    let pose = rec.pose().unwrap();
    let got_v = pose.apply([v[0] * s, v[1] * s, v[2] * s]);
    assert!(close(got_v, af(v), 1e-6), "{got_v:?} vs {:?}", af(v));

    // The hand moved by the same rigid transform: MANO's root J0 + transl lands where
    // the GraspIt root (J0 + hand_trans) goes, and the global rotation is composed.
    let j0 = baselines::adapters::obman::J0_RIGHT;
    let h = &rec.hand;
    assert_eq!(h.flat_hand_mean, Some(true));
    assert_eq!(h.betas.as_deref(), Some(&[0.0; 10][..]));
    let tr = h.transl.as_ref().unwrap();
    let root_rec = [j0[0] + tr[0], j0[1] + tr[1], j0[2] + tr[2]];
    let ht = [0.03, -0.02, 0.08];
    let root_src = af([
        (j0[0] + ht[0]) / s,
        (j0[1] + ht[1]) / s,
        (j0[2] + ht[2]) / s,
    ]);
    assert!(
        close(root_rec, root_src, 1e-6),
        "{root_rec:?} vs {root_src:?}"
    );
    let g = h.global_orient.as_ref().unwrap();
    let rg_rec = rodrigues(g);
    let rg_src = rodrigues(&[-0.06, -0.04, -0.02]);
    let cam = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];
    for (j, _) in rg_src.iter().enumerate() {
        let col = [rg_src[0][j], rg_src[1][j], rg_src[2][j]];
        let want = mat_vec(&cam, mat_vec(&r, col));
        let have = [rg_rec[0][j], rg_rec[1][j], rg_rec[2][j]];
        assert!(close(have, want, 1e-6), "{have:?} vs {want:?}");
    }
    let _ = t;
    assert_eq!(h.hand_pose.as_ref().unwrap().len(), 45);

    assert_eq!(got.skipped.len(), 2, "{:?}", got.skipped);
    let why = |n: &str| {
        got.skipped
            .iter()
            .find(|(p, _)| p.ends_with(n))
            .unwrap()
            .1
            .clone()
    };
    assert!(
        why("00000001.pkl").contains("key `obj_scale`"),
        "{}",
        why("00000001.pkl")
    );
    assert!(why("00000002.pkl").contains("key `hand_pose` is missing"));
}

fn para(loss: Py) -> Vec<u8> {
    let mut ntu = vec![0.0; 16];
    for i in 0..4 {
        ntu[5 * i] = 5.0;
    }
    Pickler::new(4).dict(&[
        ("nTu", Py::Arr("f4", vec![4, 4], ntu)),
        ("hA", Py::Arr("f4", vec![45], vec![0.25; 45])),
        ("loss", loss),
    ])
}

#[test]
fn ghop_official_samples_and_scores() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("save");
    let obj = "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\n";
    for s in ["00", "01", "02"] {
        write(&out.join(format!("025_mug_s{s}_oHand.obj")), obj.as_bytes());
        write(&out.join(format!("025_mug_s{s}_oObj.obj")), obj.as_bytes());
        write(&out.join(format!("025_mug_s{s}_hHand.obj")), obj.as_bytes());
    }
    write(&out.join("025_mug_s00_para.pkl"), &para(Py::Scalar(0.75)));
    let bad = para(Py::Scalar(0.5));
    write(&out.join("025_mug_s01_para.pkl"), &bad[..bad.len() - 30]);
    write(&out.join("025_mug_s02_para.pkl"), &para(Py::Float(0.1)));
    std::fs::remove_file(out.join("025_mug_s02_oObj.obj")).unwrap();
    write(&out.join("025_mug_metric.json"), b"[0.75, 0.5, 0.1]");

    let got = adapter("ghop-official")
        .unwrap()
        .import(&out, &opts(dir.path()))
        .unwrap();
    let ids: Vec<&str> = got.records.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(ids, ["ghop/025_mug_s00", "ghop/025_mug_s01"]);
    let r0 = &got.records[0];
    assert_eq!(r0.hand.model, "mesh");
    assert_eq!(r0.hand.path.as_deref(), Some("save/025_mug_s00_oHand.obj"));
    assert_eq!(r0.score, Some(0.75));
    assert_eq!(r0.seed, Some(0));
    assert!(r0.object_pose.is_none());
    let meta = r0.meta.as_ref().unwrap();
    assert_eq!(meta["hA"].as_array().unwrap().len(), 45);
    assert_eq!(meta["loss"], 0.75);
    assert_eq!(meta["nTu"][0], 5.0);
    assert_eq!(got.records[1].score, Some(0.5));
    assert_eq!(got.objects.len(), 2);
    assert_eq!(got.objects[0].mesh, out.join("025_mug_s00_oObj.obj"));
    assert_eq!(got.objects[0].id, r0.object);
    let why = |n: &str| {
        got.skipped
            .iter()
            .find(|(p, _)| p.ends_with(n))
            .map(|x| x.1.clone())
    };
    assert!(why("025_mug_s01_para.pkl")
        .unwrap()
        .contains("truncated or corrupt"));
    assert!(why("025_mug_s02_oHand.obj").unwrap().contains("_oObj.obj"));
}

#[test]
fn the_adapters_are_listed() {
    for name in ["ho3d", "obman", "ghop-official"] {
        assert_eq!(adapter(name).unwrap().name(), name);
    }
}
