//! `MANO_*.pkl` read directly: pickles written here with the layout of MANO's Python 2
//! release (numpy arrays, a chumpy `Ch` shapedirs, a scipy `csc_matrix` J_regressor,
//! memoized dtypes, string entries) pose exactly as the `.npz` conversion of the same
//! model, and broken ones are named.

use std::path::Path;

use harness::grasp::HandSpec;
use harness::hand::mano::{self, Side};
use harness::hand::{hand_model, HandContext, HandMesh};

use crate::common::mano_fixture::*;

/// The Python values the MANO pickle is made of.
enum Py {
    Str(String),
    Int(i64),
    Bool(bool),
    None,
    Tuple(Vec<Py>),
    /// A numpy array: dtype descr, shape, Fortran order, raw little-endian bytes.
    Array(&'static str, Vec<u64>, bool, Vec<u8>),
    /// `module.class()` then its state dict set (chumpy's `Ch`, scipy's `csc_matrix`).
    Object(&'static str, &'static str, Vec<(String, Py)>),
}

fn s(x: &str) -> Py {
    Py::Str(x.into())
}

/// A protocol-2 pickler as Python 2's cPickle writes: memo puts after globals, strings,
/// tuples, dicts and reduced objects; a dtype met again is a memo get.
#[derive(Default)]
struct Pickler {
    out: Vec<u8>,
    memo: u32,
    dtypes: Vec<(&'static str, u32)>,
}

impl Pickler {
    fn put(&mut self) -> u32 {
        let id = self.memo;
        self.memo += 1;
        match u8::try_from(id) {
            Ok(i) => self.out.extend([b'q', i]),
            Err(_) => {
                self.out.push(b'r');
                self.out.extend(id.to_le_bytes());
            }
        }
        id
    }

    fn global(&mut self, module: &str, name: &str) {
        self.out.push(b'c');
        self.out.extend(format!("{module}\n{name}\n").bytes());
        self.put();
    }

    fn int(&mut self, i: i64) {
        match i {
            0..=255 => self.out.extend([b'K', i as u8]),
            256..=65535 => {
                self.out.push(b'M');
                self.out.extend((i as u16).to_le_bytes());
            }
            _ => {
                self.out.push(b'J');
                self.out.extend((i as i32).to_le_bytes());
            }
        }
    }

    /// Python 2 `str`: SHORT_BINSTRING, or BINSTRING when long (the array bytes).
    fn string(&mut self, b: &[u8]) {
        match u8::try_from(b.len()) {
            Ok(n) => self.out.extend([b'U', n]),
            Err(_) => {
                self.out.push(b'T');
                self.out.extend((b.len() as u32).to_le_bytes());
            }
        }
        self.out.extend(b);
        self.put();
    }

    fn tuple(&mut self, items: &[Py]) {
        if items.is_empty() {
            self.out.push(b')');
            return;
        }
        self.out.push(b'(');
        items.iter().for_each(|v| self.value(v));
        self.out.push(b't');
        self.put();
    }

    fn dict(&mut self, entries: &[(String, Py)]) {
        self.out.push(b'}');
        self.put();
        if let [(k, v)] = entries {
            self.string(k.as_bytes());
            self.value(v);
            self.out.push(b's');
        } else if !entries.is_empty() {
            self.out.push(b'(');
            for (k, v) in entries {
                self.string(k.as_bytes());
                self.value(v);
            }
            self.out.push(b'u');
        }
    }

    fn dtype(&mut self, descr: &'static str) {
        if let Some(&(_, id)) = self.dtypes.iter().find(|(d, _)| *d == descr) {
            match u8::try_from(id) {
                Ok(i) => self.out.extend([b'h', i]),
                Err(_) => {
                    self.out.push(b'j');
                    self.out.extend(id.to_le_bytes());
                }
            }
            return;
        }
        self.global("numpy", "dtype");
        self.tuple(&[s(descr), Py::Int(0), Py::Int(1)]);
        self.out.push(b'R');
        let id = self.put();
        self.dtypes.push((descr, id));
        let order = if descr.ends_with('1') { "|" } else { "<" };
        let int = Py::Int;
        self.tuple(&[
            int(3),
            s(order),
            Py::None,
            Py::None,
            Py::None,
            int(-1),
            int(-1),
            int(0),
        ]);
        self.out.push(b'b');
    }

    fn value(&mut self, v: &Py) {
        match v {
            Py::Str(x) => self.string(x.as_bytes()),
            Py::Int(i) => self.int(*i),
            Py::Bool(b) => self.out.push(if *b { 0x88 } else { 0x89 }),
            Py::None => self.out.push(b'N'),
            Py::Tuple(items) => self.tuple(items),
            Py::Array(descr, shape, fortran, data) => {
                self.global("numpy.core.multiarray", "_reconstruct");
                self.out.push(b'(');
                self.global("numpy", "ndarray");
                self.tuple(&[Py::Int(0)]);
                self.string(b"b");
                self.out.push(b't');
                self.put();
                self.out.push(b'R');
                self.put();
                self.out.push(b'(');
                self.int(1);
                let dims: Vec<Py> = shape.iter().map(|&d| Py::Int(d as i64)).collect();
                self.tuple(&dims);
                self.dtype(descr);
                self.value(&Py::Bool(*fortran));
                self.string(data);
                self.out.push(b't');
                self.put();
                self.out.push(b'b');
            }
            Py::Object(module, class, state) => {
                self.global(module, class);
                self.out.extend([b')', 0x81]);
                self.put();
                self.dict(state);
                self.out.push(b'b');
            }
        }
    }
}

fn bytes(descr: &str, values: &[f64]) -> Vec<u8> {
    values
        .iter()
        .flat_map(|&x| match descr {
            "f8" => x.to_le_bytes().to_vec(),
            "u4" => (x as u32).to_le_bytes().to_vec(),
            "i4" => (x as i32).to_le_bytes().to_vec(),
            "i8" => (x as i64).to_le_bytes().to_vec(),
            // Any other dtype: zeros of its size (`f2`: 2 bytes).
            _ => vec![0; descr[1..].parse().unwrap()],
        })
        .collect()
}

/// A C-order array; the 2-d `weights` goes in Fortran order, as numpy may store it.
fn array(name: &str, descr: &'static str, (shape, values): &(Vec<u64>, Vec<f64>)) -> Py {
    if name == "weights" {
        let (rows, cols) = (shape[0] as usize, shape[1] as usize);
        let column_major: Vec<f64> = (0..cols)
            .flat_map(|c| (0..rows).map(move |i| values[i * cols + c]))
            .collect();
        return Py::Array(descr, shape.clone(), true, bytes(descr, &column_major));
    }
    Py::Array(descr, shape.clone(), false, bytes(descr, values))
}

/// The dense matrix as scipy's `csc_matrix` state.
fn csc((shape, values): &(Vec<u64>, Vec<f64>)) -> Py {
    let (rows, cols) = (shape[0] as usize, shape[1] as usize);
    let (mut data, mut indices, mut indptr) = (vec![], vec![], vec![0.0]);
    for c in 0..cols {
        for r in 0..rows {
            if values[r * cols + c] != 0.0 {
                data.push(values[r * cols + c]);
                indices.push(r as f64);
            }
        }
        indptr.push(data.len() as f64);
    }
    let arr = |descr, v: Vec<f64>| array("", descr, &(vec![v.len() as u64], v));
    Py::Object(
        "scipy.sparse.csc",
        "csc_matrix",
        vec![
            ("maxprint".into(), Py::Int(50)),
            ("format".into(), s("csc")),
            (
                "_shape".into(),
                Py::Tuple(vec![Py::Int(rows as i64), Py::Int(cols as i64)]),
            ),
            ("indices".into(), arr("i4", indices)),
            ("indptr".into(), arr("i4", indptr)),
            ("data".into(), arr("f8", data)),
        ],
    )
}

/// MANO's pickle of the model: `dtype` picks each array's numpy dtype.
fn mano_pickle(a: &Arrays, dtype: impl Fn(&str) -> &'static str) -> Vec<u8> {
    let mut entries: Vec<(String, Py)> = a
        .iter()
        .map(|(&name, arr)| {
            let value = match name {
                "J_regressor" => csc(arr),
                "shapedirs" => Py::Object(
                    "chumpy.ch",
                    "Ch",
                    vec![("x".into(), array(name, dtype(name), arr))],
                ),
                _ => array(name, dtype(name), arr),
            };
            (name.to_string(), value)
        })
        .collect();
    entries.push(("bs_style".into(), s("lbs")));
    entries.push(("bs_type".into(), s("lrotmin")));
    let coeffs = (vec![2, 45], vec![0.5; 90]);
    entries.push(("hands_coeffs".into(), array("", "f8", &coeffs)));
    let mut p = Pickler::default();
    p.out.extend([0x80, 2]);
    p.dict(&entries);
    p.out.push(b'.');
    p.out
}

/// numpy's dtypes for MANO's arrays.
fn mano_dtype(name: &str) -> &'static str {
    match name {
        "f" => "u4",
        "kintree_table" => "i8",
        _ => "f8",
    }
}

fn write_pkl(path: &Path, a: &Arrays) {
    std::fs::write(path, mano_pickle(a, mano_dtype)).unwrap();
}

fn build(dir: &Path, spec: serde_json::Value) -> HandMesh {
    let spec: HandSpec = serde_json::from_value(spec).unwrap();
    let ctx = HandContext::new(dir.to_path_buf(), Some(dir.to_path_buf()));
    hand_model("mano").unwrap().build(&spec, &ctx).unwrap()
}

fn bits(points: &[[f64; 3]]) -> Vec<[u64; 3]> {
    points.iter().map(|p| p.map(f64::to_bits)).collect()
}

#[test]
fn a_pkl_poses_exactly_as_its_npz() {
    let (npz, pkl) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    for (stem, seed) in [("MANO_RIGHT", 11), ("MANO_LEFT", 12)] {
        let a = random_model(seed);
        write_npz(&npz.path().join(format!("{stem}.npz")), &a);
        write_pkl(&pkl.path().join(format!("{stem}.pkl")), &a);
    }
    let mut rng = Rng(0x2545_f491);
    for (i, side) in ["right", "left", "right", "left"].iter().enumerate() {
        let mut v = |n: usize, scale: f64| -> Vec<f64> { (0..n).map(|_| rng.sym(scale)).collect() };
        let spec = serde_json::json!({
            "model": "mano", "side": side, "global_orient": v(3, 1.0), "hand_pose": v(45, 0.8),
            "betas": v(10, 1.0), "transl": v(3, 0.1), "flat_hand_mean": i == 2,
        });
        let (from_npz, from_pkl) = (build(npz.path(), spec.clone()), build(pkl.path(), spec));
        assert_eq!(
            bits(&from_pkl.vertices),
            bits(&from_npz.vertices),
            "pose {i}"
        );
        let keypoints = |h: &HandMesh| bits(h.keypoints.as_deref().unwrap());
        assert_eq!(keypoints(&from_pkl), keypoints(&from_npz), "pose {i}");
        assert_eq!(from_pkl.closed_faces, from_npz.closed_faces);
    }
    // The PCA components the adapters read, row i = component i, from either file.
    let a = random_model(11);
    for dir in [npz.path(), pkl.path()] {
        let model = harness::hand::mano::load(dir, harness::hand::mano::Side::Right).unwrap();
        let rows = model.pca_components.as_deref().unwrap();
        let flat: Vec<f64> = rows.iter().flatten().copied().collect();
        assert_eq!(flat, a["hands_components"].1, "{}", dir.display());
    }
}

#[test]
fn the_npz_is_preferred_when_both_are_there() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (random_model(21), random_model(22));
    write_npz(&dir.path().join("MANO_RIGHT.npz"), &a);
    write_pkl(&dir.path().join("MANO_RIGHT.pkl"), &b);
    let h = build(
        dir.path(),
        serde_json::json!({"model": "mano", "flat_hand_mean": true}),
    );
    let near = |m: &Arrays| (0..3).all(|c| (h.vertices[0][c] - m["v_template"].1[c]).abs() < 1e-12);
    assert!(near(&a) && !near(&b));
}

fn pkl_error(bytes: &[u8]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("MANO_RIGHT.pkl");
    std::fs::write(&path, bytes).unwrap();
    let err = mano::read(&path, Side::Right).unwrap_err().to_string();
    assert!(err.contains("MANO_RIGHT.pkl"), "{err}");
    err
}

#[test]
fn broken_pickles_are_named() {
    let good = random_model(31);
    let full = mano_pickle(&good, mano_dtype);
    for cut in [full.len() / 2, full.len() - 1, 1] {
        let err = pkl_error(&full[..cut]);
        assert!(err.contains("truncated or corrupt"), "{err}");
    }
    assert!(pkl_error(b"not a pickle").contains("truncated or corrupt"));
    let mut a = good.clone();
    a.remove("f");
    let err = pkl_error(&mano_pickle(&a, mano_dtype));
    assert!(err.contains("array `f` is missing"), "{err}");
    let mut a = good.clone();
    a.insert("weights", (vec![V as u64, 15], vec![0.0; V * 15]));
    let err = pkl_error(&mano_pickle(&a, mano_dtype));
    assert!(err.contains("array `weights` has shape [778, 15]"), "{err}");
    let err = pkl_error(&mano_pickle(&good, |n| {
        if n == "v_template" {
            "f2"
        } else {
            mano_dtype(n)
        }
    }));
    assert!(
        err.contains("key `v_template`") && err.contains("dtype `f2`"),
        "{err}"
    );
}
