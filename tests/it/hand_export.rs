//! `graspbench hand export` as a user runs it, on a MANO-structured model made here
//! with small random contents (face counts, the named poses, a record's hand, errors), and
//! the built-in open hand, which needs no files.

use std::path::Path;
use std::process::{Command, Output};

use harness::grasp::HandSpec;
use harness::hand::{hand_model, HandContext};
use npyz::npz::NpzWriter;
use npyz::WriterBuilder;

const V: usize = 778;
const J: usize = 16;
const PARENTS: [i64; J] = [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14];

/// xorshift in [-scale, scale).
fn random(seed: &mut u64, scale: f64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    ((*seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * scale
}

type Npz = NpzWriter<std::io::BufWriter<std::fs::File>>;

fn write_f64(npz: &mut Npz, name: &str, shape: &[u64], values: &[f64]) {
    let w = npz.array::<f64>(name, Default::default()).unwrap();
    let mut w = w.default_dtype().shape(shape).begin_nd().unwrap();
    w.extend(values.iter().copied()).unwrap();
    w.finish().unwrap();
}

/// A MANO folder with a random right hand; `hands_mean` zero unless `mean`.
fn mano_dir(mean: bool) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let mut s = 0x9e37_79b9_u64;
    let mut npz = NpzWriter::create(dir.path().join("MANO_RIGHT.npz")).unwrap();
    let mut arr = |n: usize, scale: f64| (0..n).map(|_| random(&mut s, scale)).collect::<Vec<_>>();
    let (v, j) = (V as u64, J as u64);
    write_f64(&mut npz, "v_template", &[v, 3], &arr(V * 3, 0.05));
    write_f64(&mut npz, "shapedirs", &[v, 3, 10], &arr(V * 30, 0.002));
    write_f64(&mut npz, "posedirs", &[v, 3, 135], &arr(V * 405, 0.002));
    let mut weights: Vec<f64> = arr(V * J, 1.0).iter().map(|w| w.abs() + 0.01).collect();
    for row in weights.chunks_exact_mut(J) {
        let sum: f64 = row.iter().sum();
        row.iter_mut().for_each(|w| *w /= sum);
    }
    write_f64(&mut npz, "weights", &[v, j], &weights);
    let mean = if mean { arr(45, 0.3) } else { vec![0.0; 45] };
    let faces: Vec<u32> = arr(1538 * 3, 1.0)
        .iter()
        .map(|x| ((x + 1.0) / 2.0 * V as f64) as u32)
        .collect();
    write_f64(&mut npz, "hands_mean", &[45], &mean);
    // Each joint averages four vertices.
    let regressor: Vec<f64> = (0..J * V)
        .map(|k| f64::from(u8::from(k % V % J == k / V && k % V < 4 * J)) * 0.25)
        .collect();
    write_f64(&mut npz, "J_regressor", &[j, v], &regressor);
    let w = npz.array::<u32>("f", Default::default()).unwrap();
    let mut w = w.default_dtype().shape(&[1538, 3]).begin_nd().unwrap();
    w.extend(faces).unwrap();
    w.finish().unwrap();
    let w = npz
        .array::<i64>("kintree_table", Default::default())
        .unwrap();
    let mut w = w.default_dtype().shape(&[2, j]).begin_nd().unwrap();
    w.extend(PARENTS.iter().copied().chain(0..J as i64))
        .unwrap();
    w.finish().unwrap();
    drop(npz);
    dir
}

fn export(args: &[&str], mano: Option<&Path>, out: &Path) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_graspbench"));
    cmd.args(["hand", "export"])
        .args(args)
        .arg("--out")
        .arg(out);
    cmd.env_remove("GRASPBENCH_MANO_DIR");
    if let Some(dir) = mano {
        cmd.arg("--mano-dir").arg(dir);
    }
    cmd.output().expect("runs")
}

/// Vertices and face count of an OBJ file that `export` wrote.
fn read_obj(path: &Path) -> (Vec<[f64; 3]>, usize) {
    let text = std::fs::read_to_string(path).unwrap();
    let vertices = text
        .lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| {
            let p: Vec<f64> = l.split(' ').map(|x| x.parse().unwrap()).collect();
            [p[0], p[1], p[2]]
        })
        .collect();
    (
        vertices,
        text.lines().filter(|l| l.starts_with("f ")).count(),
    )
}

fn exported(args: &[&str], mano: &Path) -> (Vec<[f64; 3]>, usize) {
    let out = tempfile::NamedTempFile::with_suffix(".obj").unwrap();
    let o = export(args, Some(mano), out.path());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    read_obj(out.path())
}

/// Equal up to the last bit of a float read back from JSON text (serde_json parses
/// fast, not exactly); on failure prints only the largest difference.
fn assert_close(a: &[[f64; 3]], b: &[[f64; 3]]) {
    assert_eq!(a.len(), b.len());
    let worst = a
        .iter()
        .zip(b)
        .flat_map(|(p, q)| (0..3).map(move |c| (p[c] - q[c]).abs()))
        .fold(0.0, f64::max);
    assert!(worst < 1e-12, "largest difference {worst}");
}

#[test]
fn named_poses_export_the_mano_topology() {
    let dir = mano_dir(false);
    let (flat, n_closed) = exported(&["--model", "mano", "--pose", "flat"], dir.path());
    assert_eq!((flat.len(), n_closed), (778, 1538 + 14));
    let (fist, n_open) = exported(&["--model", "mano", "--pose", "fist", "--open"], dir.path());
    assert_eq!((fist.len(), n_open), (778, 1538));
    assert!(flat != fist);
    let (mean, _) = exported(&["--model", "mano", "--pose", "mean"], dir.path());
    assert!(mean == flat, "a zero hands_mean: `mean` is `flat`");
    let dir = mano_dir(true);
    let mano = |pose: &str| exported(&["--model", "mano", "--pose", pose], dir.path()).0;
    assert!(mano("mean") != mano("flat"));
}

#[test]
fn a_records_hand_is_exported_as_the_library_builds_it() {
    let dir = mano_dir(true);
    let hand = |seed: u64| {
        let mut s = seed;
        serde_json::json!({
            "model": "mano",
            "hand_pose": (0..45).map(|_| random(&mut s, 0.4)).collect::<Vec<_>>(),
            "global_orient": [0.1, -0.2, 0.3],
            "betas": [0.5, -1.0],
            "transl": [0.01, 0.02, -0.03],
        })
    };
    let (a, b) = (hand(7), hand(11));
    let line = |id: &str, h: &serde_json::Value| {
        serde_json::json!({"id": id, "object": "sphere", "hand": h}).to_string()
    };
    let grasps = dir.path().join("grasps.jsonl");
    std::fs::write(&grasps, format!("{}\n{}\n", line("a", &a), line("b", &b))).unwrap();
    let ctx = HandContext::new(dir.path().into(), Some(dir.path().into()));
    let built = |h: serde_json::Value| {
        let spec: HandSpec = serde_json::from_value(h).unwrap();
        hand_model("mano").unwrap().build(&spec, &ctx).unwrap()
    };
    let path = grasps.to_str().unwrap();
    let (got, _) = exported(&["--pose", path, "--id", "b"], dir.path());
    assert_close(&got, &built(b).vertices);
    let (first, _) = exported(&["--pose", path], dir.path());
    assert_close(&first, &built(a).vertices);
    let out = dir.path().join("x.obj");
    let o = export(&["--pose", path, "--id", "zz"], Some(dir.path()), &out);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no grasp record has id `zz`"));
}

#[test]
fn a_missing_mano_folder_is_a_clear_error_and_the_open_hand_needs_none() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("hand.obj");
    let o = export(&["--model", "mano", "--pose", "flat"], None, &out);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--mano-dir"), "{err}");
    assert!(!out.exists());
    let o = export(&["--pose", "fist"], None, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (vertices, faces) = read_obj(&out);
    let hand = harness::hand::open::hand(harness::hand::mano::Side::Right);
    assert_eq!(vertices.len(), hand.rig.v_template.len());
    assert_eq!(faces, hand.closed_faces.len());
}

#[test]
fn hand_render_draws_one_column_per_pose_and_two_views() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("hands.png");
    let o = Command::new(env!("CARGO_BIN_EXE_graspbench"))
        .args([
            "hand",
            "render",
            "--poses",
            "flat,fist",
            "--size",
            "50",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let png = std::fs::read(&out).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // IHDR: width and height, big-endian, at bytes 16..24; 8 px between pictures.
    let size = |at: usize| u32::from_be_bytes(png[at..at + 4].try_into().unwrap());
    assert_eq!((size(16), size(20)), (2 * 50 + 8, 2 * 50 + 8));
}
