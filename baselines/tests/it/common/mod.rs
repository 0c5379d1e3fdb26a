//! Helpers shared by the baselines' integration tests (each test file uses some of them).
#![allow(dead_code)]

use std::path::Path;

use baselines::adapters::ImportOptions;
use harness::mesh::Vec3;

pub mod pickle;

/// The harness's MANO-structured random model, its `Rng` and its numpy-style `.npz` writer.
#[path = "../../../../harness/tests/it/common/mano_fixture.rs"]
pub mod mano_fixture;

pub type M3 = [[f64; 3]; 3];

/// Import options with mesh paths relative to `out_dir` and the adapter's own method name.
pub fn opts(out_dir: &Path) -> ImportOptions {
    ImportOptions {
        method: None,
        out_dir: out_dir.to_path_buf(),
    }
}

/// Writes `bytes` to `path`, making its folder.
pub fn write(path: &Path, bytes: &[u8]) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, bytes).unwrap();
}

/// The largest coordinate difference between two vertex lists of the same length.
pub fn max_diff(a: &[Vec3], b: &[Vec3]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .flat_map(|(p, q)| (0..3).map(move |k| (p[k] - q[k]).abs()))
        .fold(0.0, f64::max)
}

pub fn mat_vec(a: &M3, v: Vec3) -> Vec3 {
    std::array::from_fn(|i| (0..3).map(|k| a[i][k] * v[k]).sum())
}

/// Rodrigues' formula, written out: R = I + sin(t) K + (1 - cos(t)) K^2, for the
/// axis-angle `r` (three values).
pub fn rodrigues(r: &[f64]) -> M3 {
    let t = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    let k = [r[0] / t, r[1] / t, r[2] / t];
    let kx = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]];
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let k2: f64 = (0..3).map(|m| kx[i][m] * kx[m][j]).sum();
            (i == j) as u8 as f64 + t.sin() * kx[i][j] + (1.0 - t.cos()) * k2
        })
    })
}

/// A small closed mesh: the octahedron at `c` whose 6 vertices are `size` from it.
pub fn octahedron(c: Vec3, size: f64) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let v = vec![
        [c[0] + size, c[1], c[2]],
        [c[0] - size, c[1], c[2]],
        [c[0], c[1] + size, c[2]],
        [c[0], c[1] - size, c[2]],
        [c[0], c[1], c[2] + size],
        [c[0], c[1], c[2] - size],
    ];
    let f = vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    (v, f)
}

/// An ASCII PLY of double vertices (each coordinate written by `num`) and triangles.
pub fn ply_text(v: &[Vec3], f: &[[u32; 3]], num: fn(f64) -> String) -> String {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        v.len(),
        f.len()
    );
    for p in v {
        s += &format!("{} {} {}\n", num(p[0]), num(p[1]), num(p[2]));
    }
    for t in f {
        s += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
    }
    s
}
