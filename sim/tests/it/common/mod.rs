//! Test meshes built in code, so every expectation is derived from known geometry.
#![allow(dead_code)] // each test file uses a different subset

use sim::{decompose, DecompositionParams, ObjectBody};

pub type Mesh = (Vec<[f64; 3]>, Vec<[u32; 3]>);

pub const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Free-fall distance of n symplectic-Euler steps: g dt^2 n (n + 1) / 2.
pub fn free_fall(g: f64, dt: f64, n: u32) -> f64 {
    let n = f64::from(n);
    g * dt * dt * n * (n + 1.0) / 2.0
}

/// An axis-aligned box with outward-wound faces.
pub fn cuboid(centre: [f64; 3], half: [f64; 3]) -> Mesh {
    let vertices = (0..8)
        .map(|i| {
            let s = |bit: usize| if i >> bit & 1 == 1 { 1.0 } else { -1.0 };
            [0, 1, 2].map(|k| centre[k] + s(k) * half[k])
        })
        .collect();
    // Corner i has x = bit 0, y = bit 1, z = bit 2; two triangles per side.
    #[rustfmt::skip]
    let faces = vec![
        [0, 2, 3], [0, 3, 1], /* -z */ [4, 5, 7], [4, 7, 6], /* +z */
        [0, 1, 5], [0, 5, 4], /* -y */ [2, 6, 7], [2, 7, 3], /* +y */
        [0, 4, 6], [0, 6, 2], /* -x */ [1, 3, 7], [1, 7, 5], /* +x */
    ];
    (vertices, faces)
}

/// An icosphere: an icosahedron whose faces are split `subdivisions` times, projected on
/// the sphere. 20 * 4^subdivisions faces, outward-wound.
pub fn icosphere(centre: [f64; 3], radius: f64, subdivisions: u32) -> Mesh {
    let p = (1.0 + 5f64.sqrt()) / 2.0;
    #[rustfmt::skip]
    let mut unit: Vec<[f64; 3]> = vec![
        [-1.0, p, 0.0], [1.0, p, 0.0], [-1.0, -p, 0.0], [1.0, -p, 0.0],
        [0.0, -1.0, p], [0.0, 1.0, p], [0.0, -1.0, -p], [0.0, 1.0, -p],
        [p, 0.0, -1.0], [p, 0.0, 1.0], [-p, 0.0, -1.0], [-p, 0.0, 1.0],
    ];
    #[rustfmt::skip]
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
        [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
        [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
        [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ];
    let normalize = |v: [f64; 3]| {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|c| c / n)
    };
    unit.iter_mut().for_each(|v| *v = normalize(*v));
    for _ in 0..subdivisions {
        let mut midpoints = std::collections::HashMap::new();
        let mut mid = |a: u32, b: u32, unit: &mut Vec<[f64; 3]>| {
            *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let (va, vb) = (unit[a as usize], unit[b as usize]);
                unit.push(normalize([0, 1, 2].map(|k| va[k] + vb[k])));
                unit.len() as u32 - 1
            })
        };
        faces = faces
            .iter()
            .flat_map(|&[a, b, c]| {
                let (ab, bc, ca) = (
                    mid(a, b, &mut unit),
                    mid(b, c, &mut unit),
                    mid(c, a, &mut unit),
                );
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    let vertices = unit
        .iter()
        .map(|v| [0, 1, 2].map(|k| centre[k] + radius * v[k]))
        .collect();
    (vertices, faces)
}

/// Several meshes as one (the hand of a test is often a few boxes).
pub fn merge(meshes: &[Mesh]) -> Mesh {
    let mut out: Mesh = (Vec::new(), Vec::new());
    for (v, f) in meshes {
        let base = out.0.len() as u32;
        out.0.extend_from_slice(v);
        out.1.extend(f.iter().map(|t| t.map(|i| i + base)));
    }
    out
}

pub fn vertex_mean(vertices: &[[f64; 3]]) -> [f64; 3] {
    let n = vertices.len() as f64;
    [0, 1, 2].map(|k| vertices.iter().map(|v| v[k]).sum::<f64>() / n)
}

/// The object body of a mesh, decomposed with the default parameters.
pub fn object(mesh: &Mesh) -> ObjectBody {
    let decomp = decompose(&mesh.0, &mesh.1, &DecompositionParams::default()).unwrap();
    ObjectBody::new(&decomp, vertex_mean(&mesh.0), None).unwrap()
}

/// A torus around the z axis: `major` radius of the ring, `minor` radius of the tube,
/// `n` x `m` quads split in two.
pub fn torus(major: f64, minor: f64, n: u32, m: u32) -> Mesh {
    use std::f64::consts::TAU;
    let mut vertices = Vec::new();
    for i in 0..n {
        let (su, cu) = (TAU * f64::from(i) / f64::from(n)).sin_cos();
        for j in 0..m {
            let (sv, cv) = (TAU * f64::from(j) / f64::from(m)).sin_cos();
            let r = major + minor * cv;
            vertices.push([r * cu, r * su, minor * sv]);
        }
    }
    let id = |i: u32, j: u32| (i % n) * m + (j % m);
    let faces = (0..n)
        .flat_map(|i| (0..m).map(move |j| (i, j)))
        .flat_map(|(i, j)| {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            [[a, b, c], [a, c, d]]
        })
        .collect();
    (vertices, faces)
}

/// The engines every engine-neutral test runs on: rapier, and MuJoCo in a build with
/// the `mujoco` feature.
pub fn engines() -> Vec<&'static dyn sim::Engine> {
    sim::built_engines()
}
