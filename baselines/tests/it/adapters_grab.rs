//! `--from grab` on a sequence numpy itself wrote in GRAB's layout
//! (`fixtures/grab/make.py`: `np.savez` of dicts, numpy 2.4.6), with a subject template
//! and a contact mesh written here. The expected values come from make.py's formulas,
//! and the hand from GRAB's own construction (smplx MANO with `v_template` = the
//! subject's template, no betas, `flat_hand_mean=True`), not from the adapter's reading.

use std::path::{Path, PathBuf};

use crate::common;
use baselines::adapters::adapter;
use common::mano_fixture;
use common::{octahedron, opts, ply_text, rodrigues, write};
use harness::hand::kinematics::pose_rig;
use harness::hand::{hand_model, HandContext};
use harness::io::pickle::PyValue;
use harness::mesh::Vec3;
use harness::Side;

const FIXTURE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/fixtures/grab/s1/mug_lift.npz"
);

/// make.py's `wave`: `a sin(b (i + 1))` over the flat index `i` of a (rows, width) table.
fn wave(row: usize, width: usize, a: f64, b: f64) -> Vec<f64> {
    (0..width)
        .map(|c| a * (b * ((row * width + c) as f64 + 1.0)).sin())
        .collect()
}

fn write_ply(path: &Path, v: &[Vec3], f: &[[u32; 3]]) {
    write(path, ply_text(v, f, |x| format!("{x:e}")).as_bytes());
}

/// The subject's template: the model's own, moved vertex by vertex (a few mm).
fn subject_template(model: &harness::hand::skinned::SkinnedHand) -> Vec<Vec3> {
    model
        .rig
        .v_template
        .iter()
        .enumerate()
        .map(|(i, p)| [0, 1, 2].map(|c| p[c] + 0.004 * ((i * 3 + c) as f64 * 0.7).sin()))
        .collect()
}

/// A GRAB root with the fixture sequence, the subject's two hand templates and the
/// object mesh; and a MANO folder with MANO-structured models. Returns the right and
/// left templates and the object's vertices.
fn grab_tree(root: &Path, mano_dir: &Path) -> ([Vec<Vec3>; 2], Vec<Vec3>) {
    mano_fixture::write_npz(
        &mano_dir.join("MANO_RIGHT.npz"),
        &mano_fixture::random_model(5),
    );
    mano_fixture::write_npz(
        &mano_dir.join("MANO_LEFT.npz"),
        &mano_fixture::random_model(6),
    );
    let seq = root.join("grab/s1/mug_lift.npz");
    std::fs::create_dir_all(seq.parent().unwrap()).unwrap();
    std::fs::copy(FIXTURE, &seq).unwrap();
    let faces: Vec<[u32; 3]> = (0..700).map(|i| [i, i + 1, i + 2]).collect();
    let templates = [(Side::Right, "r"), (Side::Left, "l")].map(|(side, s)| {
        let model = harness::hand::mano::load(mano_dir, side).unwrap();
        let template = subject_template(&model);
        let path = format!("tools/subject_meshes/male/s1_{s}hand.ply");
        write_ply(&root.join(path), &template, &faces);
        template
    });
    // An octahedron: make.py's object has 6 vertices.
    let (ov, of) = octahedron([0.0; 3], 0.04);
    write_ply(
        &root.join("tools/object_meshes/contact_meshes/mug.ply"),
        &ov,
        &of,
    );
    (templates, ov)
}

#[test]
fn the_npz_reads_as_numpy_wrote_it() {
    let members = harness::io::npz::read(Path::new(FIXTURE)).unwrap();
    let get = |k: &str| &members.iter().find(|(n, _)| n == k).unwrap().1;
    assert_eq!(get("gender"), &PyValue::Str("male".into()));
    assert_eq!(
        get("n_frames"),
        &PyValue::Array(harness::io::pickle::NdArray {
            shape: vec![],
            dtype: "i8".into(),
            values: vec![10.0],
        })
    );
    let fullpose = match get("rhand").get("params").unwrap().get("fullpose").unwrap() {
        PyValue::Array(a) => a.clone(),
        other => panic!("{other:?}"),
    };
    assert_eq!(fullpose.shape, [10, 45]);
    for t in 0..10 {
        assert_eq!(
            &fullpose.values[t * 45..(t + 1) * 45],
            &wave(t, 45, 0.6, 0.23)[..]
        );
    }
    let vtemp = get("rhand").get("vtemp").unwrap().text().unwrap();
    assert_eq!(vtemp, "tools/subject_meshes/male/s1_rhand.ply");
    let contact = match get("contact").get("object").unwrap() {
        PyValue::Array(a) => a.clone(),
        other => panic!("{other:?}"),
    };
    assert_eq!(
        (contact.shape.clone(), contact.dtype.as_str()),
        (vec![10, 6], "i4")
    );
    assert_eq!(contact.values[2 * 6], 53.0);
}

#[test]
fn grasp_runs_are_where_grab_poses_hand_and_object() {
    let (root, mano, out) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    let (templates, object) = grab_tree(root.path(), mano.path());
    let got = adapter("grab")
        .unwrap()
        .import(root.path(), &opts(out.path()))
        .unwrap();
    assert!(got.skipped.is_empty(), "{:?}", got.skipped);
    // make.py: frames 2-4 right thumb + middle, lifted; 5 a left finger too; 6 index
    // only, lifted 5 cm; 7 back down to 3 mm: right runs [2, 4] and [6, 6]. Frames 8-9
    // the left hand alone, lifted: a left run [8, 9].
    let ids: Vec<&str> = got.records.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "grab/s1/mug_lift/right/00003",
            "grab/s1/mug_lift/right/00006",
            "grab/s1/mug_lift/left/00008"
        ]
    );
    assert_eq!(got.objects.len(), 1);
    assert_eq!(got.objects[0].id, "grab/mug");
    assert_eq!(got.objects[0].category.as_deref(), Some("mug"));
    let mesh = harness::io::load_mesh(&got.objects[0].mesh, got.objects[0].scale).unwrap();
    assert_eq!(mesh.vertices, object);

    let ctx = HandContext::new(out.path().to_path_buf(), Some(mano.path().to_path_buf()));
    // make.py's parameters of each hand: (global_orient, fullpose, transl) waves.
    let hands = [
        (Side::Right, [(1.2, 0.37), (0.6, 0.23), (0.2, 0.53)], 0.8),
        (Side::Left, [(1.0, 0.41), (0.6, 0.19), (0.2, 0.29)], 0.0),
    ];
    for ((rec, t), h) in got.records.iter().zip([3usize, 6, 8]).zip([0, 0, 1]) {
        let (side, w, lift) = hands[h];
        assert_eq!(rec.hand.side.as_deref(), Some(["right", "left"][h]));
        let model = harness::hand::mano::load(mano.path(), side).unwrap();
        let mut subject = model.rig.clone();
        subject.v_template = templates[h].clone();
        assert_eq!(rec.object, "grab/mug");
        let meta = rec.meta.as_ref().unwrap();
        assert_eq!(meta["frame_index"], t);
        assert_eq!(meta["motion_intent"], "lift");
        // GRAB: smplx MANO on the subject's template, no betas, flat mean, + transl.
        let mut pose = wave(t, 3, w[0].0, w[0].1);
        pose.extend(wave(t, 45, w[1].0, w[1].1));
        let transl = wave(t, 3, w[2].0, w[2].1);
        let transl = [transl[0], transl[1], transl[2] + lift];
        let grab = pose_rig(&subject, &pose.try_into().unwrap(), &[], transl).vertices;
        let ours = hand_model("mano")
            .unwrap()
            .build(&rec.hand, &ctx)
            .unwrap()
            .vertices;
        let d = grab
            .iter()
            .zip(&ours)
            .flat_map(|(a, b)| (0..3).map(move |c| (a[c] - b[c]).abs()))
            .fold(0.0, f64::max);
        assert!(d < 1e-12, "frame {t}: hand off by {d} m");
        // Not the MANO mean template: the subject's own shape and joints matter.
        let mut mean = rec.hand.clone();
        mean.v_template = None;
        let plain = hand_model("mano")
            .unwrap()
            .build(&mean, &ctx)
            .unwrap()
            .vertices;
        assert!((plain[0][0] - grab[0][0]).abs() + (plain[0][1] - grab[0][1]).abs() > 1e-4);

        // objectmodel.py: v @ rodrigues(global_orient) + transl, row by row.
        let r = rodrigues(&wave(t, 3, 0.9, 0.61));
        let z = [0.80, 0.80, 0.81, 0.82, 0.83, 0.84, 0.85, 0.803, 0.82, 0.83][t];
        let ot = [wave(t, 1, 0.1, 0.7)[0], wave(t, 1, 0.1, 0.3)[0], z];
        let pose = rec.pose().unwrap();
        for v in &object {
            let want: Vec3 =
                std::array::from_fn(|i| (0..3).map(|k| v[k] * r[k][i]).sum::<f64>() + ot[i]);
            let p = pose.apply(*v);
            assert!(
                (0..3).all(|c| (p[c] - want[c]).abs() < 1e-12),
                "{p:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn bad_sequences_are_skipped_and_named() {
    let (root, mano, out) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    grab_tree(root.path(), mano.path());
    let s2 = root.path().join("grab/s2");
    std::fs::create_dir_all(&s2).unwrap();
    // A truncated file, and one whose subject templates are not there (s1's paths, moved).
    let bytes = std::fs::read(FIXTURE).unwrap();
    std::fs::write(s2.join("cut.npz"), &bytes[..bytes.len() / 2]).unwrap();
    let other = tempfile::tempdir().unwrap();
    let lonely: PathBuf = other.path().join("grab/s1/mug_lift.npz");
    std::fs::create_dir_all(lonely.parent().unwrap()).unwrap();
    std::fs::copy(FIXTURE, &lonely).unwrap();
    let (ov, of) = octahedron([0.0; 3], 0.04);
    write_ply(
        &other
            .path()
            .join("tools/object_meshes/contact_meshes/mug.ply"),
        &ov,
        &of,
    );

    let got = adapter("grab")
        .unwrap()
        .import(root.path(), &opts(out.path()))
        .unwrap();
    assert_eq!(got.records.len(), 3, "s1 still imports");
    assert_eq!(got.skipped.len(), 1);
    assert!(got.skipped[0].0.ends_with("cut.npz"));
    assert!(got.skipped[0].1.contains("npz"), "{}", got.skipped[0].1);

    let got = adapter("grab")
        .unwrap()
        .import(&lonely, &opts(out.path()))
        .unwrap();
    assert!(got.records.is_empty());
    assert!(
        got.skipped[0].1.contains("rhand.vtemp") && got.skipped[0].1.contains("s1_rhand.ply"),
        "{}",
        got.skipped[0].1
    );
}
