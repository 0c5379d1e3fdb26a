//! The `dexycb` adapter on files written here in DexYCB's layout (`meta.yml`,
//! `calibration/{mano_*,extrinsics_*}/*.yml` as PyYAML dumps them, `pose.npz` as numpy
//! saves float32 arrays), with a MANO-structured random model. Hands and objects are
//! checked against the toolkit's formulas, computed here: manopth's
//! `pca @ hands_components + hands_mean` pose in the world frame, then the AprilTag
//! frame `R_tag^T (p - t_tag)`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::common;
use baselines::adapters::dexycb::{DexYcb, FRAME, YCB_CLASSES};
use baselines::adapters::{adapter, Adapter, Imported};
use common::mano_fixture::{self, Arrays, Rng};
use common::{mat_vec, max_diff, opts, M3};
use harness::hand::kinematics::pose_rig;
use harness::hand::skinned::SkinnedHand;
use harness::mesh::Vec3;
use harness::Side;
use npyz::WriterBuilder;

const SUBJECT: &str = "20200709-subject-01";
const SERIALS: [&str; 2] = ["836212060125", "839512060362"];

// ---------------------------------------------------------------- helpers

/// The two MANO models (random, different per side) as files and as loaded.
struct Mano {
    _dir: tempfile::TempDir,
    arrays: [Arrays; 2],
    models: [Arc<SkinnedHand>; 2],
}

fn mano() -> Mano {
    let dir = tempfile::tempdir().unwrap();
    let arrays = [
        mano_fixture::random_model(11),
        mano_fixture::random_model(12),
    ];
    mano_fixture::write_npz(&dir.path().join("MANO_RIGHT.npz"), &arrays[0]);
    mano_fixture::write_npz(&dir.path().join("MANO_LEFT.npz"), &arrays[1]);
    let load = |s| Arc::new(harness::hand::mano::load(dir.path(), s).unwrap());
    let models = [load(Side::Right), load(Side::Left)];
    Mano {
        _dir: dir,
        arrays,
        models,
    }
}

impl Mano {
    fn adapter(&self) -> DexYcb {
        DexYcb::with_mano(Some(self.models[0].clone()), Some(self.models[1].clone()))
    }
}

fn f32r(x: f64) -> f64 {
    x as f32 as f64
}

fn rot(aa: Vec3) -> M3 {
    harness::pose::Pose::rotation_from_axis_angle(aa)
}

/// `R^T (p - t)`: world to the AprilTag frame (`sequence_loader.py` L103-106, L325).
fn to_tag(tag: &[f64; 12], p: Vec3) -> Vec3 {
    let d = [p[0] - tag[3], p[1] - tag[7], p[2] - tag[11]];
    std::array::from_fn(|j| (0..3).map(|i| tag[4 * i + j] * d[i]).sum())
}

/// scipy's `Rotation.from_quat([x, y, z, w]).as_matrix()` (normalising).
fn from_quat(q: &[f64]) -> M3 {
    let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    let [x, y, z, w] = [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

fn yaml_list(xs: &[f64]) -> String {
    let items: Vec<String> = xs.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// One sequence's contents.
struct Seq {
    name: &'static str,
    side: &'static str,
    ycb_ids: Vec<usize>,
    grasp: usize,
    calib: &'static str,
    extrinsics: &'static str,
    /// [F][O][7], float32-rounded.
    pose_y: Vec<Vec<[f64; 7]>>,
    /// [F][51], float32-rounded.
    pose_m: Vec<[f64; 51]>,
}

fn draw_seq(
    rng: &mut Rng,
    name: &'static str,
    side: &'static str,
    frames: usize,
    calib: &'static str,
) -> Seq {
    let ycb_ids = vec![2, 10, 15];
    let pose_y = (0..frames)
        .map(|_| {
            (0..ycb_ids.len())
                .map(|_| {
                    let mut o = [0.0; 7];
                    o.iter_mut().take(4).for_each(|c| *c = rng.sym(1.0));
                    o.iter_mut().skip(4).for_each(|c| *c = rng.sym(0.4));
                    o.map(f32r)
                })
                .collect()
        })
        .collect();
    let pose_m = (0..frames)
        .map(|_| {
            let mut m = [0.0; 51];
            m[..3].iter_mut().for_each(|c| *c = rng.sym(2.5));
            m[3..48].iter_mut().for_each(|c| *c = rng.sym(0.4));
            m[48..].iter_mut().for_each(|c| *c = rng.sym(0.4));
            m.map(f32r)
        })
        .collect();
    Seq {
        name,
        side,
        ycb_ids,
        grasp: 1,
        calib,
        extrinsics: "20200702_151821",
        pose_y,
        pose_m,
    }
}

/// The DexYCB root: calibration for `calibs` (name, betas) and the extrinsics.
fn write_calibration(root: &Path, calibs: &[(&str, [f64; 10])], tag: &[f64; 12]) {
    for (name, betas) in calibs {
        let dir = root.join(format!("calibration/mano_{name}"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("mano.yml"),
            format!("betas: {}\n", yaml_list(betas)),
        )
        .unwrap();
    }
    let dir = root.join("calibration/extrinsics_20200702_151821");
    std::fs::create_dir_all(&dir).unwrap();
    let cam = [1.0, 0.0, 0.0, 0.1, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    let text = format!(
        "extrinsics:\n  '{}': {}\n  '{}': {}\n  apriltag: {}\nmaster: '{}'\n",
        SERIALS[0],
        yaml_list(&[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
        SERIALS[1],
        yaml_list(&cam),
        yaml_list(tag),
        SERIALS[0]
    );
    std::fs::write(dir.join("extrinsics.yml"), text).unwrap();
}

/// A random AprilTag pose in the world (master camera) frame, as a row-major 3x4.
fn draw_tag(rng: &mut Rng) -> [f64; 12] {
    let r = rot([rng.sym(2.0), rng.sym(2.0), rng.sym(2.0)]);
    let t = [rng.sym(0.5), rng.sym(0.5), 0.8 + rng.sym(0.2)];
    std::array::from_fn(|k| {
        if k % 4 == 3 {
            t[k / 4]
        } else {
            r[k / 4][k % 4]
        }
    })
}

fn write_npz(path: &Path, arrays: &[(&str, Vec<u64>, Vec<f64>)]) {
    let mut npz = npyz::npz::NpzWriter::create(path).unwrap();
    for (name, shape, values) in arrays {
        let w = npz.array::<f32>(name, Default::default()).unwrap();
        let mut w = w.default_dtype().shape(shape).begin_nd().unwrap();
        w.extend(values.iter().map(|&x| x as f32)).unwrap();
        w.finish().unwrap();
    }
}

/// Writes the sequence folder (meta.yml in DexYCB's mix of block and flow lists, pose.npz)
/// and returns it.
fn write_seq(root: &Path, s: &Seq) -> PathBuf {
    let dir = root.join(SUBJECT).join(s.name);
    for serial in SERIALS {
        std::fs::create_dir_all(dir.join(serial)).unwrap(); // camera folders, not read
    }
    let list = |xs: &[String]| xs.iter().map(|x| format!("- {x}\n")).collect::<String>();
    let meta = format!(
        "extrinsics: '{}'\nmano_calib:\n{}mano_sides:\n{}num_frames: {}\nserials:\n{}\
         ycb_grasp_ind: {}\nycb_ids: {:?}\n",
        s.extrinsics,
        list(&[s.calib.to_string()]),
        list(&[format!("'{}'", s.side)]),
        s.pose_m.len(),
        list(&SERIALS.map(|x| format!("'{x}'"))),
        s.grasp,
        s.ycb_ids,
    );
    std::fs::write(dir.join("meta.yml"), meta).unwrap();
    let f = s.pose_m.len() as u64;
    let y: Vec<f64> = s.pose_y.iter().flatten().flatten().copied().collect();
    let m: Vec<f64> = s.pose_m.iter().flatten().copied().collect();
    write_npz(
        &dir.join("pose.npz"),
        &[
            ("pose_y", vec![f, s.ycb_ids.len() as u64, 7], y),
            ("pose_m", vec![f, 1, 51], m),
        ],
    );
    dir
}

fn betas(rng: &mut Rng) -> [f64; 10] {
    std::array::from_fn(|_| rng.sym(2.0))
}

/// DexYCB's hand (manopth, `flat_hand_mean=False`, no centering) in the tag frame.
fn dexycb_hand(
    arrays: &Arrays,
    model: &SkinnedHand,
    pm: &[f64; 51],
    betas: &[f64],
    tag: &[f64; 12],
) -> Vec<Vec3> {
    let (_, hc) = &arrays["hands_components"];
    let (_, hm) = &arrays["hands_mean"];
    let mut pose = [0.0; 48];
    pose[..3].copy_from_slice(&pm[..3]);
    for j in 0..45 {
        pose[3 + j] = hm[j] + (0..45).map(|i| pm[3 + i] * hc[i * 45 + j]).sum::<f64>();
    }
    pose_rig(&model.rig, &pose, betas, [pm[48], pm[49], pm[50]])
        .vertices
        .into_iter()
        .map(|v| to_tag(tag, v))
        .collect()
}

fn check_sequence(m: &Mano, got: &Imported, s: &Seq, betas: &[f64], tag: &[f64; 12], side: usize) {
    let frames: Vec<usize> = (0..s.pose_m.len()).collect();
    let recs: Vec<_> = got
        .records
        .iter()
        .filter(|r| r.id.contains(s.name))
        .collect();
    assert_eq!(recs.len(), frames.len());
    let model = &m.models[side];
    let mut rng = Rng(99);
    let obj: Vec<Vec3> = (0..40)
        .map(|_| std::array::from_fn(|_| rng.sym(0.1)))
        .collect();
    for (f, rec) in frames.iter().zip(recs) {
        assert_eq!(rec.id, format!("dexycb/{SUBJECT}/{}/{f:06}", s.name));
        assert_eq!(
            rec.object,
            format!("ycb/{}", YCB_CLASSES[s.ycb_ids[s.grasp] - 1])
        );
        assert_eq!(rec.method, "dexycb");
        let h = &rec.hand;
        assert_eq!(h.model, "mano");
        assert_eq!(h.side.as_deref(), Some(s.side));
        assert_eq!(h.flat_hand_mean, Some(true));
        assert_eq!(h.betas.as_deref(), Some(betas));
        let ours = model.build(h).unwrap().vertices;
        let theirs = dexycb_hand(&m.arrays[side], model, &s.pose_m[*f], betas, tag);
        let d = max_diff(&ours, &theirs);
        assert!(d < 1e-6, "{}: hand off by {d} m", rec.id);
        // The object: R_tag^T (R_q p + t - t_tag).
        let o = &s.pose_y[*f][s.grasp];
        let rq = from_quat(&o[..4]);
        let theirs: Vec<Vec3> = obj
            .iter()
            .map(|&p| {
                let q = mat_vec(&rq, p);
                to_tag(tag, [q[0] + o[4], q[1] + o[5], q[2] + o[6]])
            })
            .collect();
        let pose = rec.pose().unwrap();
        let ours: Vec<Vec3> = obj.iter().map(|&p| pose.apply(p)).collect();
        let d = max_diff(&ours, &theirs);
        assert!(d < 1e-9, "{}: object off by {d} m", rec.id);
        let meta = rec.meta.as_ref().unwrap();
        assert_eq!(meta["frame"], FRAME);
        assert_eq!(meta["frame_index"], *f);
        assert_eq!(meta["sequence"], format!("{SUBJECT}/{}", s.name));
        let pm: Vec<f64> = serde_json::from_value(meta["pose_m"].clone()).unwrap();
        assert_eq!(pm, s.pose_m[*f]);
        assert!(meta["source"].as_str().unwrap().ends_with("pose.npz"));
        // Reads back through the harness's parser.
        let back = harness::grasp::parse_line(&serde_json::to_string(rec).unwrap()).unwrap();
        assert_eq!(back.pose().unwrap(), pose);
    }
}

// ---------------------------------------------------------------- tests

#[test]
fn dexycb_is_registered() {
    assert_eq!(adapter("dexycb").unwrap().name(), "dexycb");
    assert_eq!(YCB_CLASSES[0], "002_master_chef_can");
    assert_eq!(YCB_CLASSES[20], "061_foam_brick");
}

#[test]
fn dexycb_right_hand_and_object_follow_the_toolkit() {
    let m = mano();
    let root = tempfile::tempdir().unwrap();
    let mut rng = Rng(1);
    let (b, tag) = (betas(&mut rng), draw_tag(&mut rng));
    let calib = "20200709_140042_subject-01_right";
    write_calibration(root.path(), &[(calib, b)], &tag);
    let s = draw_seq(&mut rng, "20200709_141754", "right", 5, calib);
    let seq = write_seq(root.path(), &s);
    std::fs::create_dir_all(root.path().join("models/025_mug")).unwrap(); // not a sequence
    let got = m.adapter().import(root.path(), &opts(root.path())).unwrap();
    assert!(got.skipped.is_empty(), "{:?}", got.skipped);
    assert!(got.objects.is_empty(), "YCB objects need no manifest");
    assert_eq!(got.records[0].object, "ycb/011_banana");
    check_sequence(&m, &got, &s, &b, &tag, 0);
    // The subject folder, the sequence folder and its meta.yml give the same records.
    for path in [root.path().join(SUBJECT), seq.clone(), seq.join("meta.yml")] {
        let again = m.adapter().import(&path, &opts(root.path())).unwrap();
        let ids: Vec<_> = again.records.iter().map(|r| &r.id).collect();
        let want: Vec<_> = got.records.iter().map(|r| &r.id).collect();
        assert_eq!(ids, want, "from {}", path.display());
        assert_eq!(again.records[2].hand.transl, got.records[2].hand.transl);
    }
}

#[test]
fn dexycb_left_hand_uses_mano_left() {
    let m = mano();
    let root = tempfile::tempdir().unwrap();
    let mut rng = Rng(2);
    let (b, tag) = (betas(&mut rng), draw_tag(&mut rng));
    let calib = "20200709_140042_subject-01_left";
    write_calibration(root.path(), &[(calib, b)], &tag);
    let s = draw_seq(&mut rng, "20200709_153948", "left", 4, calib);
    write_seq(root.path(), &s);
    let got = m.adapter().import(root.path(), &opts(root.path())).unwrap();
    assert!(got.skipped.is_empty(), "{:?}", got.skipped);
    check_sequence(&m, &got, &s, &b, &tag, 1);
    // Not the right model's components: the right-hand formula lands elsewhere.
    let rec = &got.records[0];
    let wrong = dexycb_hand(&m.arrays[0], &m.models[1], &s.pose_m[0], &b, &tag);
    let d = max_diff(&m.models[1].build(&rec.hand).unwrap().vertices, &wrong);
    assert!(d > 1e-3, "left hand matches the right components ({d})");
    // Without a left model, the sequence is skipped naming it.
    let right_only = DexYcb::with_mano(Some(m.models[0].clone()), None);
    let got = right_only.import(root.path(), &opts(root.path())).unwrap();
    assert!(got.records.is_empty());
    assert_eq!(got.skipped.len(), 1);
    assert!(got.skipped[0].1.contains("MANO_LEFT"), "{:?}", got.skipped);
}

#[test]
fn dexycb_skips_frames_and_bad_sequences() {
    let m = mano();
    let root = tempfile::tempdir().unwrap();
    let mut rng = Rng(3);
    let (b, tag) = (betas(&mut rng), draw_tag(&mut rng));
    let calib = "20200709_140042_subject-01_right";
    write_calibration(root.path(), &[(calib, b)], &tag);
    // Frame 1 has no hand, frame 3 no pose of the grasped object (index 1); frame 4
    // misses another object only, which does not matter.
    let mut s = draw_seq(&mut rng, "20200709_141754", "right", 6, calib);
    s.pose_m[1] = [0.0; 51];
    s.pose_y[3][1] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    s.pose_y[4][0] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    write_seq(root.path(), &s);
    // No mano.yml for its calibration.
    let missing = draw_seq(
        &mut rng,
        "20200709_142000",
        "right",
        2,
        "20200709_999999_subject-01_right",
    );
    write_seq(root.path(), &missing);
    // meta.yml without ycb_grasp_ind.
    let bad = draw_seq(&mut rng, "20200709_143000", "right", 2, calib);
    let dir = write_seq(root.path(), &bad);
    let text = std::fs::read_to_string(dir.join("meta.yml")).unwrap();
    std::fs::write(dir.join("meta.yml"), text.replace("ycb_grasp_ind: 1\n", "")).unwrap();
    // A grasp index past ycb_ids.
    let mut past = draw_seq(&mut rng, "20200709_143500", "right", 2, calib);
    past.grasp = 5;
    write_seq(root.path(), &past);
    // pose.npz without pose_m.
    let no_m = draw_seq(&mut rng, "20200709_144000", "right", 2, calib);
    let dir_m = write_seq(root.path(), &no_m);
    write_npz(
        &dir_m.join("pose.npz"),
        &[("pose_y", vec![2, 3, 7], vec![0.0; 42])],
    );
    // A fine second sequence still imports.
    let good = draw_seq(&mut rng, "20200709_145000", "right", 3, calib);
    write_seq(root.path(), &good);

    let got = m.adapter().import(root.path(), &opts(root.path())).unwrap();
    let ids: Vec<&str> = got.records.iter().map(|r| r.id.as_str()).collect();
    let want: Vec<String> = [0, 2, 4, 5]
        .iter()
        .map(|f| format!("dexycb/{SUBJECT}/20200709_141754/{f:06}"))
        .chain((0..3).map(|f| format!("dexycb/{SUBJECT}/20200709_145000/{f:06}")))
        .collect();
    assert_eq!(ids, want);
    assert_eq!(got.skipped.len(), 5, "{:#?}", got.skipped);
    let why = |seq: &str, file: &str| -> String {
        let (_, w) = got
            .skipped
            .iter()
            .find(|(p, _)| p.ends_with(file) && p.to_string_lossy().contains(seq))
            .unwrap_or_else(|| panic!("{seq}/{file} not skipped: {:#?}", got.skipped));
        w.clone()
    };
    let w = why("20200709_141754", "pose.npz");
    assert!(
        w.contains("2 of 6") && w.contains("1 without a hand") && w.contains("1 without a pose"),
        "{w}"
    );
    let w = why("mano_20200709_999999_subject-01_right", "mano.yml");
    assert!(w.contains("cannot read"), "{w}");
    let w = why("20200709_143000", "meta.yml");
    assert!(w.contains("ycb_grasp_ind") && w.contains("missing"), "{w}");
    let w = why("20200709_143500", "meta.yml");
    assert!(
        w.contains("ycb_grasp_ind") && w.contains("3 entries"),
        "{w}"
    );
    let w = why("20200709_144000", "pose.npz");
    assert!(w.contains("pose_m") && w.contains("missing"), "{w}");
    // The kept frames are still exact.
    let model = &m.models[0];
    for (rec, f) in got.records.iter().zip([0, 2, 4, 5]) {
        assert_eq!(rec.meta.as_ref().unwrap()["frame_index"], f);
        let theirs = dexycb_hand(&m.arrays[0], model, &s.pose_m[f], &b, &tag);
        let d = max_diff(&model.build(&rec.hand).unwrap().vertices, &theirs);
        assert!(d < 1e-6, "{}: hand off by {d} m", rec.id);
    }
}

#[test]
fn dexycb_needs_a_calibration_folder_and_mano() {
    let m = mano();
    let root = tempfile::tempdir().unwrap();
    let mut rng = Rng(4);
    let s = draw_seq(&mut rng, "20200709_141754", "right", 2, "x");
    write_seq(root.path(), &s);
    let got = m.adapter().import(root.path(), &opts(root.path())).unwrap();
    assert_eq!(got.skipped.len(), 1);
    let (file, why) = &got.skipped[0];
    assert!(
        file.ends_with("meta.yml") && why.contains("calibration/"),
        "{why}"
    );
    // An empty folder has no sequences.
    let empty = tempfile::tempdir().unwrap();
    let err = m
        .adapter()
        .import(empty.path(), &opts(empty.path()))
        .unwrap_err();
    assert!(err.to_string().contains("meta.yml"), "{err}");
    if std::env::var_os("GRASPBENCH_MANO_DIR").is_none() {
        let (b, tag) = (betas(&mut rng), draw_tag(&mut rng));
        write_calibration(root.path(), &[("x", b)], &tag);
        let err = DexYcb::default()
            .import(root.path(), &opts(root.path()))
            .unwrap_err();
        let err = err.to_string();
        assert!(
            err.contains("GRASPBENCH_MANO_DIR") && err.contains("PCA"),
            "{err}"
        );
    }
}
