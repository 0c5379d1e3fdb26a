//! `--from oakink` on a tree written here in OakInk-Shape's layout: `hand_param.pkl` made
//! byte by byte as Python 3's `pickle.dump` (protocol 4) writes Tink's dict of float32
//! numpy arrays, oikit's metaV2 JSONs, small closed meshes under `<name>/align/`, and a
//! MANO-structured random model as MANO_RIGHT.npz. Hands are checked against oikit's
//! formula `MANO(θ, β) − J0(β) + tsl`, with `J0` computed here from the model's arrays.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::common;
use baselines::adapters::oakink::OakInk;
use baselines::adapters::{adapter, Adapter, ImportOptions, Imported};
use common::mano_fixture;
use common::pickle::{Pickler, Py};
use common::{max_diff, opts, ply_text, write};
use harness::hand::kinematics::pose_rig;
use harness::hand::skinned::SkinnedHand;
use harness::mesh::Vec3;
use harness::Side;

/// `hand_param.pkl` as `pickle.dump` (protocol 4) writes Tink's dict of 1-d numpy arrays.
fn pickle(entries: &[(&str, Py)]) -> Vec<u8> {
    Pickler::cpython(4).dict(entries)
}

// ---------------------------------------------------------------- the tree

/// A grasp as Tink stores it: float32 values (so the f64 the adapter reads are these).
struct Grasp {
    pose: Vec<f64>,
    shape: Vec<f64>,
    tsl: Vec<f64>,
}

fn draw(rng: &mut mano_fixture::Rng) -> Grasp {
    let mut f =
        |n: usize, s: f64| -> Vec<f64> { (0..n).map(|_| rng.sym(s) as f32 as f64).collect() };
    Grasp {
        pose: f(48, 0.8),
        shape: f(10, 1.5),
        tsl: f(3, 0.1),
    }
}

fn hand_param(g: &Grasp) -> Vec<u8> {
    pickle(&[
        ("pose", Py::vec("f4", &g.pose)),
        ("shape", Py::vec("f4", &g.shape)),
        ("tsl", Py::vec("f4", &g.tsl)),
    ])
}

/// An off-centre closed box (8 vertices, 12 triangles), as OBJ text, and its vertices.
fn box_mesh(lo: Vec3, hi: Vec3) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let v: Vec<Vec3> = (0..8)
        .map(|i| {
            let pick = |b: usize, k: usize| if i >> b & 1 == 1 { hi[k] } else { lo[k] };
            [pick(0, 0), pick(1, 1), pick(2, 2)]
        })
        .collect();
    let f = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    (v, f)
}

fn obj_text(v: &[Vec3], f: &[[u32; 3]]) -> String {
    let mut s: String = v
        .iter()
        .map(|p| format!("v {:?} {:?} {:?}\n", p[0], p[1], p[2]))
        .collect();
    s.extend(
        f.iter()
            .map(|t| format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1)),
    );
    s
}

/// The mug meshes: real `A16012` (OBJ), virtual `s16101` (PLY, beside a decoy OBJ that
/// oikit's "align" rule drops), and their vertices.
struct Tree {
    shape: PathBuf,
    real_v: Vec<Vec3>,
    virt_v: Vec<Vec3>,
}

const REAL_GRASP: &str = "oakink_shape_v2/mug/A16012/0cc013118e";

fn tree(dir: &Path) -> Tree {
    let shape = dir.join("shape");
    write(
        &shape.join("metaV2/object_id.json"),
        br#"{"A16012": {"name": "mug_a16012", "attr": ["mug"]}, "A16013": {"name": "mug_gone"}}"#,
    );
    write(
        &shape.join("metaV2/virtual_object_id.json"),
        br#"{"s16101": {"name": "mug_s16101"}}"#,
    );
    write(&shape.join("metaV2/yodaobject_cat.json"), b"{}");
    let (real_v, f) = box_mesh([0.01, 0.02, -0.03], [0.09, 0.05, 0.07]);
    write(
        &shape.join("OakInkObjectsV2/mug_a16012/align/mug_a16012.obj"),
        obj_text(&real_v, &f).as_bytes(),
    );
    let (virt_v, f) = box_mesh([-0.2, 0.1, 0.3], [-0.1, 0.16, 0.31]);
    let virt = shape.join("OakInkVirtualObjectsV2/mug_s16101");
    write(
        &virt.join("align/mug_s16101_align.ply"),
        ply_text(&virt_v, &f, |x| format!("{x:?}")).as_bytes(),
    );
    write(&virt.join("align/mug_s16101.obj"), b"not a mesh\n");
    write(
        &virt.join("align_ds/mug_s16101_align.ply"),
        b"downsampled\n",
    );
    Tree {
        shape,
        real_v,
        virt_v,
    }
}

fn mano(seed: u64) -> (Arc<SkinnedHand>, mano_fixture::Arrays, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let arrays = mano_fixture::random_model(seed);
    mano_fixture::write_npz(&dir.path().join("MANO_RIGHT.npz"), &arrays);
    let model = harness::hand::mano::load(dir.path(), Side::Right).unwrap();
    (Arc::new(model), arrays, dir)
}

/// `J0(β) = J_regressor[0] · (v_template + shapedirs · β)`, from the model's arrays.
fn j0(arrays: &mano_fixture::Arrays, betas: &[f64]) -> Vec3 {
    let (_, jreg) = &arrays["J_regressor"];
    let (_, tpl) = &arrays["v_template"];
    let (_, dirs) = &arrays["shapedirs"];
    std::array::from_fn(|d| {
        (0..mano_fixture::V)
            .map(|v| {
                let shaped = tpl[3 * v + d]
                    + (0..10)
                        .map(|k| dirs[(3 * v + d) * 10 + k] * betas[k])
                        .sum::<f64>();
                jreg[v] * shaped
            })
            .sum()
    })
}

fn bbox_centre(v: &[Vec3]) -> Vec3 {
    std::array::from_fn(|k| {
        let lo = v.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
        let hi = v.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max);
        (lo + hi) / 2.0
    })
}

fn import(model: &Arc<SkinnedHand>, path: &Path) -> Imported {
    OakInk::with_mano(model.clone())
        .import(path, &opts(path))
        .unwrap()
}

/// oikit's hand, `MANO(θ, β) − J0(β) + tsl`, against the record's through the harness; and
/// the record's object pose against the bbox-centred mesh (`v − c`).
fn check_grasp(
    model: &SkinnedHand,
    arrays: &mano_fixture::Arrays,
    rec: &harness::grasp::GraspRecord,
    g: &Grasp,
    mesh_v: &[Vec3],
) {
    let pose: [f64; 48] = g.pose.clone().try_into().unwrap();
    let j = j0(arrays, &g.shape);
    let oikit: Vec<Vec3> = pose_rig(&model.rig, &pose, &g.shape, [0.0; 3])
        .vertices
        .into_iter()
        .map(|v| std::array::from_fn(|k| v[k] - j[k] + g.tsl[k]))
        .collect();
    let ours = model.build(&rec.hand).unwrap().vertices;
    let d = max_diff(&oikit, &ours);
    assert!(d < 1e-9, "{}: hand off by {d}", rec.id);
    let c = bbox_centre(mesh_v);
    let centred: Vec<Vec3> = mesh_v
        .iter()
        .map(|v| std::array::from_fn(|k| v[k] - c[k]))
        .collect();
    let pose = rec.pose().unwrap();
    let posed: Vec<Vec3> = mesh_v.iter().map(|&v| pose.apply(v)).collect();
    let d = max_diff(&centred, &posed);
    assert!(d < 1e-12, "{}: object off by {d}", rec.id);
}

// ---------------------------------------------------------------- tests

#[test]
fn registered_by_name() {
    assert_eq!(adapter("oakink").unwrap().name(), "oakink");
}

#[test]
fn real_grasp_hand_and_object_follow_oikit() {
    let dir = tempfile::tempdir().unwrap();
    let t = tree(dir.path());
    let (model, arrays, _mano) = mano(21);
    let mut rng = mano_fixture::Rng(0x5eed);
    let grasps: Vec<Grasp> = (0..2).map(|_| draw(&mut rng)).collect();
    write(
        &t.shape.join(REAL_GRASP).join("hand_param.pkl"),
        &hand_param(&grasps[0]),
    );
    // tsl stored as float64: read too.
    let g1 = &grasps[1];
    let pkl = pickle(&[
        ("pose", Py::vec("f4", &g1.pose)),
        ("shape", Py::vec("f4", &g1.shape)),
        ("tsl", Py::vec("f8", &g1.tsl)),
    ]);
    write(
        &t.shape
            .join("oakink_shape_v2/mug/A16012/1f2e3d4c5b/hand_param.pkl"),
        &pkl,
    );

    let got = import(&model, &t.shape);
    assert!(got.skipped.is_empty(), "{:?}", got.skipped);
    let ids: Vec<&str> = got.records.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "oakink/mug/A16012/0cc013118e",
            "oakink/mug/A16012/1f2e3d4c5b"
        ]
    );
    for (rec, g) in got.records.iter().zip(&grasps) {
        assert_eq!(rec.object, "oakink/A16012");
        assert_eq!(rec.method, "oakink");
        let h = &rec.hand;
        assert_eq!(
            (h.model.as_str(), h.side.as_deref()),
            ("mano", Some("right"))
        );
        assert_eq!(h.flat_hand_mean, Some(true));
        assert_eq!(h.global_orient.as_deref(), Some(&g.pose[..3]));
        assert_eq!(h.hand_pose.as_deref(), Some(&g.pose[3..]));
        assert_eq!(h.betas.as_deref(), Some(&g.shape[..]));
        let meta = rec.meta.as_ref().unwrap();
        assert_eq!(
            meta["frame"],
            "OakInk-Shape object frame (bbox-centred mesh, oikit)"
        );
        assert_eq!(meta["virtual"], false);
        assert!(meta["file"].as_str().unwrap().ends_with("hand_param.pkl"));
        check_grasp(&model, &arrays, rec, g, &t.real_v);
    }
    // One object, read once, named by its real id, with its category folder.
    assert_eq!(got.objects.len(), 1);
    let obj = &got.objects[0];
    assert_eq!(obj.id, "oakink/A16012");
    let mesh = t
        .shape
        .join("OakInkObjectsV2/mug_a16012/align/mug_a16012.obj");
    assert_eq!(obj.mesh, mesh.canonicalize().unwrap());
    assert!(obj.mesh.is_absolute());
    assert_eq!((obj.scale, obj.category.as_deref()), (1.0, Some("mug")));

    // A category folder, an object folder and one file give the same records.
    for sub in ["oakink_shape_v2/mug", "oakink_shape_v2/mug/A16012"] {
        let again = import(&model, &t.shape.join(sub));
        assert_eq!(again.records.len(), 2, "{sub}");
    }
    let one = import(&model, &t.shape.join(REAL_GRASP).join("hand_param.pkl"));
    assert_eq!(one.records.len(), 1);
    assert_eq!(one.records[0].hand.transl, got.records[0].hand.transl);
}

#[test]
fn virtual_grasp_uses_the_virtual_mesh_and_the_real_source() {
    let dir = tempfile::tempdir().unwrap();
    let t = tree(dir.path());
    let (model, arrays, _mano) = mano(22);
    let mut rng = mano_fixture::Rng(77);
    let real = draw(&mut rng);
    let virt = draw(&mut rng);
    let gdir = t.shape.join(REAL_GRASP);
    write(&gdir.join("hand_param.pkl"), &hand_param(&real));
    write(
        &gdir.join("source.txt"),
        b"pass1/A16012_0002_0005/2021-10-03-16-34-40/dom.pkl",
    );
    write(&gdir.join("s16101/hand_param.pkl"), &hand_param(&virt));
    // A handover grasp (subjects giver_receiver, swapped for `_alt`), and one without
    // source.txt.
    let hdir = t.shape.join("oakink_shape_v2/mug/A16012/aaaaaaaaaa");
    write(&hdir.join("hand_param.pkl"), &hand_param(&real));
    write(
        &hdir.join("source.txt"),
        b"no match here\n/mnt/oakink/pass2/A16012_0004_0005_0003/2021-10-04-10-00-00/dom_alt.pkl\n",
    );
    write(
        &t.shape
            .join("oakink_shape_v2/mug/A16012/bbbbbbbbbb/hand_param.pkl"),
        &hand_param(&real),
    );

    let got = import(&model, &t.shape);
    assert!(got.skipped.is_empty(), "{:?}", got.skipped);
    let ids: Vec<&str> = got.records.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "oakink/mug/A16012/0cc013118e",
            "oakink/mug/A16012/0cc013118e/s16101",
            "oakink/mug/A16012/aaaaaaaaaa",
            "oakink/mug/A16012/bbbbbbbbbb",
        ]
    );
    let v = &got.records[1];
    assert_eq!(v.object, "oakink/s16101");
    let meta = v.meta.as_ref().unwrap();
    assert_eq!(meta["virtual"], true);
    // source.txt of the real grasp's folder.
    assert_eq!(meta["intent"], "hold");
    assert_eq!(meta["intent_id"], "0002");
    assert_eq!(meta["subject"], "0005");
    assert_eq!(meta["pass_stage"], "pass1");
    assert_eq!(meta["seq_ts"], "2021-10-03-16-34-40");
    check_grasp(&model, &arrays, v, &virt, &t.virt_v);
    check_grasp(&model, &arrays, &got.records[0], &real, &t.real_v);
    assert_eq!(got.records[0].meta.as_ref().unwrap()["intent"], "hold");

    let h = got.records[2].meta.as_ref().unwrap();
    assert_eq!(
        (&h["intent"], &h["subject"], &h["subject_alt"]),
        (&"handover".into(), &"0003".into(), &"0005".into())
    );
    // oikit's findall(...)[0]: the first matching line, `(.+)` greedy (checked in Python).
    assert_eq!(h["pass_stage"], "/mnt/oakink/pass2");
    assert_eq!(h["seq_ts"], "2021-10-04-10-00-00");
    let none = got.records[3].meta.as_ref().unwrap();
    assert!(
        none.get("intent").is_none() && none.get("subject").is_none(),
        "{none}"
    );

    // The virtual mesh: the `*align*` one of the two in OakInkVirtualObjectsV2/<name>/align.
    let obj = got
        .objects
        .iter()
        .find(|o| o.id == "oakink/s16101")
        .unwrap();
    let want = t
        .shape
        .join("OakInkVirtualObjectsV2/mug_s16101/align/mug_s16101_align.ply");
    assert_eq!(obj.mesh, want.canonicalize().unwrap());
    assert_eq!(obj.category.as_deref(), Some("mug"));
    assert_eq!(got.objects.len(), 2);
}

#[test]
fn bad_files_are_skipped_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let t = tree(dir.path());
    let (model, _, _mano) = mano(23);
    let mut rng = mano_fixture::Rng(9);
    let g = draw(&mut rng);
    let mug = t.shape.join("oakink_shape_v2/mug");
    let at = |oid: &str, gid: &str| mug.join(oid).join(gid).join("hand_param.pkl");
    write(&at("A16012", "0000000000"), &hand_param(&g));
    let full = hand_param(&g);
    write(&at("A16012", "0000000001"), &full[..full.len() / 2]);
    write(
        &at("A16012", "0000000002"),
        &pickle(&[
            ("pose", Py::vec("f4", &g.pose)),
            ("shape", Py::vec("f4", &g.shape)),
        ]),
    );
    let short = pickle(&[
        ("pose", Py::vec("f4", &g.pose[..45])),
        ("shape", Py::vec("f4", &g.shape)),
        ("tsl", Py::vec("f4", &g.tsl)),
    ]);
    write(&at("A16012", "0000000003"), &short);
    let mut nan = g.shape.clone();
    nan[4] = f64::NAN;
    let nan = pickle(&[
        ("pose", Py::vec("f4", &g.pose)),
        ("shape", Py::vec("f4", &nan)),
        ("tsl", Py::vec("f4", &g.tsl)),
    ]);
    write(&at("A16012", "0000000004"), &nan);
    write(&at("Z99999", "0000000005"), &hand_param(&g));
    write(&at("A16013", "0000000006"), &hand_param(&g));
    write(&at("A16013", "0000000007"), &hand_param(&g));
    write(&mug.join("A16012/short/hand_param.pkl"), &hand_param(&g));

    let got = import(&model, &t.shape);
    let ids: Vec<&str> = got.records.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(ids, ["oakink/mug/A16012/0000000000"], "{:?}", got.skipped);
    assert_eq!(got.objects.len(), 1);
    let why = |p: PathBuf| -> String {
        let p = p.canonicalize().unwrap();
        let (_, why) = got
            .skipped
            .iter()
            .find(|(q, _)| *q == p)
            .unwrap_or_else(|| panic!("{p:?} not skipped: {:?}", got.skipped));
        why.clone()
    };
    assert_eq!(got.skipped.len(), 8, "{:?}", got.skipped);
    assert!(why(at("A16012", "0000000001")).contains("truncated or corrupt"));
    assert!(why(at("A16012", "0000000002")).contains("key `tsl` is missing"));
    assert!(why(at("A16012", "0000000003")).contains("key `pose` has 45 values, expected 48"));
    assert!(why(at("A16012", "0000000004")).contains("key `shape` has a NaN"));
    let e = why(at("Z99999", "0000000005"));
    assert!(
        e.contains("metaV2/object_id.json")
            && e.contains("metaV2/virtual_object_id.json")
            && e.contains("Z99999"),
        "{e}"
    );
    for gid in ["0000000006", "0000000007"] {
        let e = why(at("A16013", gid));
        assert!(e.contains("OakInkObjectsV2/mug_gone/align"), "{e}");
    }
    assert!(why(mug.join("A16012/short/hand_param.pkl")).contains("<gid:10>"));

    // Not in an OakInk tree: the error says what is missing.
    let err = OakInk::with_mano(model.clone())
        .import(dir.path(), &ImportOptions::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("metaV2"), "{err}");
    let lone = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(lone.path().join("metaV2")).unwrap();
    let err = OakInk::with_mano(model.clone())
        .import(lone.path(), &ImportOptions::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("oakink_shape_v2"), "{err}");
    if std::env::var_os("GRASPBENCH_MANO_DIR").is_none() {
        let err = OakInk::default()
            .import(&t.shape, &ImportOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("GRASPBENCH_MANO_DIR") && err.contains("center_idx"),
            "{err}"
        );
    }
}
