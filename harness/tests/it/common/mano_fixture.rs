//! A MANO-structured model with small random contents (MANO's 778-vertex, 16-joint
//! layout, so the real tip and wrist indices apply), and numpy's way of writing it.

use std::collections::BTreeMap;
use std::path::Path;

use npyz::npz::NpzWriter;
use npyz::WriterBuilder;

pub const V: usize = 778;
pub const J: usize = 16;
pub const PARENTS: [i64; J] = [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14];
/// Skinned to index3 (joint 3) alone.
pub const RIGID_VERTEX: usize = 500;

pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn sym(&mut self, scale: f64) -> f64 {
        (2.0 * self.next() - 1.0) * scale
    }
}

/// Arrays by name: shape and row-major values.
pub type Arrays = BTreeMap<&'static str, (Vec<u64>, Vec<f64>)>;

pub fn filled(shape: Vec<u64>, f: impl FnMut(usize) -> f64) -> (Vec<u64>, Vec<f64>) {
    let n = shape.iter().product::<u64>() as usize;
    (shape, (0..n).map(f).collect())
}

pub fn random_model(seed: u64) -> Arrays {
    let mut rng = Rng(seed);
    let (v, j) = (V as u64, J as u64);
    let mut a = Arrays::new();
    a.insert("v_template", filled(vec![v, 3], |_| rng.sym(0.05)));
    a.insert("shapedirs", filled(vec![v, 3, 10], |_| rng.sym(0.002)));
    a.insert("posedirs", filled(vec![v, 3, 135], |_| rng.sym(0.002)));
    // Each joint averages four vertices: well conditioned, rows sum to 1.
    let regressor = |k: usize| {
        let i = k % V;
        if i % J == k / V && i < 4 * J {
            0.25
        } else {
            0.0
        }
    };
    a.insert("J_regressor", filled(vec![j, v], regressor));
    let mut weights: Vec<f64> = (0..V * J).map(|_| rng.next()).collect();
    for (i, row) in weights.chunks_exact_mut(J).enumerate() {
        if i == RIGID_VERTEX {
            row.iter_mut()
                .enumerate()
                .for_each(|(j, w)| *w = if j == 3 { 1.0 } else { 0.0 });
        }
        let s: f64 = row.iter().sum();
        row.iter_mut().for_each(|w| *w /= s);
    }
    a.insert("weights", (vec![v, j], weights));
    let kintree = PARENTS
        .iter()
        .map(|&p| p as f64)
        .chain((0..J).map(|j| j as f64));
    a.insert("kintree_table", (vec![2, j], kintree.collect()));
    a.insert(
        "f",
        filled(vec![1538, 3], |_| (rng.next() * V as f64).floor()),
    );
    a.insert("hands_components", filled(vec![45, 45], |_| rng.sym(1.0)));
    a.insert("hands_mean", filled(vec![45], |_| rng.sym(0.3)));
    a
}

pub fn write_npz(path: &Path, arrays: &Arrays) {
    write_npz_with(path, arrays, &[]);
}

/// Writes the arrays as numpy would: f64, integer `f` (uint32) and `kintree_table`
/// (int64); the 2-d arrays named in `fortran` in Fortran order.
pub fn write_npz_with(path: &Path, arrays: &Arrays, fortran: &[&str]) {
    let mut npz = NpzWriter::create(path).unwrap();
    for (name, (shape, values)) in arrays {
        match *name {
            "f" => {
                let w = npz.array::<u32>(name, Default::default()).unwrap();
                let mut w = w.default_dtype().shape(shape).begin_nd().unwrap();
                w.extend(values.iter().map(|&x| x as u32)).unwrap();
                w.finish().unwrap();
            }
            "kintree_table" => {
                let w = npz.array::<i64>(name, Default::default()).unwrap();
                let mut w = w.default_dtype().shape(shape).begin_nd().unwrap();
                w.extend(values.iter().map(|&x| x as i64)).unwrap();
                w.finish().unwrap();
            }
            _ if fortran.contains(name) => {
                let (rows, cols) = (shape[0] as usize, shape[1] as usize);
                let w = npz.array::<f64>(name, Default::default()).unwrap();
                let w = w.default_dtype().order(npyz::Order::Fortran);
                let mut w = w.shape(shape).begin_nd().unwrap();
                let column_major =
                    (0..cols).flat_map(|c| (0..rows).map(move |i| values[i * cols + c]));
                w.extend(column_major).unwrap();
                w.finish().unwrap();
            }
            _ => {
                let w = npz.array::<f64>(name, Default::default()).unwrap();
                let mut w = w.default_dtype().shape(shape).begin_nd().unwrap();
                w.extend(values.iter().copied()).unwrap();
                w.finish().unwrap();
            }
        }
    }
}
