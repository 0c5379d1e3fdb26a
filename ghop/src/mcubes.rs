//! Iso-surface extraction from a sampled scalar field.
//!
//! Marching tetrahedra on the Kuhn (Freudenthal) split of every cube into 6
//! tetrahedra around its main diagonal: the split is the same in every cube, so the
//! face diagonals of neighbouring cubes agree and the extracted surface is the exact
//! zero set of the piecewise-linear interpolant, a closed 2-manifold wherever the
//! surface does not leave the grid. Vertices lie on the grid's (cube, face-diagonal and
//! main-diagonal) edges by linear interpolation and are shared between the triangles
//! of neighbouring cells. Triangles face from the inside (`value < iso`) to the outside.

use std::collections::HashMap;

use harness::mesh::{Mesh, Vec3};

/// Corner offsets of a cube, indexed by bit pattern `x | y << 1 | z << 2`.
const CORNERS: [[usize; 3]; 8] = [
    [0, 0, 0],
    [1, 0, 0],
    [0, 1, 0],
    [1, 1, 0],
    [0, 0, 1],
    [1, 0, 1],
    [0, 1, 1],
    [1, 1, 1],
];

/// The 6 tetrahedra of the Kuhn split: monotone paths from corner 0 to corner 7, one
/// per order of the axes.
const TETS: [[usize; 4]; 6] = [
    [0, 1, 3, 7], // x, y, z
    [0, 1, 5, 7], // x, z, y
    [0, 2, 3, 7], // y, x, z
    [0, 2, 6, 7], // y, z, x
    [0, 4, 5, 7], // z, x, y
    [0, 4, 6, 7], // z, y, x
];

/// Extracts the `iso` level set of `values` (x-major: index `(x * ny + y) * nz + z`,
/// `res = [nx, ny, nz]`) sampled at `origin + (i, j, k) * spacing`. Values below `iso`
/// are inside; the mesh's faces point outward (towards larger values), so a closed
/// surface of an SDF (negative inside) has positive signed volume.
pub fn marching_cubes(
    values: &[f32],
    res: [usize; 3],
    origin: Vec3,
    spacing: Vec3,
    iso: f32,
) -> Mesh {
    let [nx, ny, nz] = res;
    assert_eq!(
        values.len(),
        nx * ny * nz,
        "marching_cubes: values do not match res"
    );
    let index = |i: usize, j: usize, k: usize| (i * ny + j) * nz + k;
    let pos = |g: usize| -> Vec3 {
        let (i, j, k) = (g / (ny * nz), (g / nz) % ny, g % nz);
        [
            origin[0] + i as f64 * spacing[0],
            origin[1] + j as f64 * spacing[1],
            origin[2] + k as f64 * spacing[2],
        ]
    };
    let inside = |g: usize| values[g] < iso;
    let mut vertices: Vec<Vec3> = Vec::new();
    let mut faces: Vec<[u32; 3]> = Vec::new();
    let mut on_edge: HashMap<(usize, usize), u32> = HashMap::new();
    // The surface point on the edge between grid points a (inside) and b (outside).
    let mut edge_vertex = |a: usize, b: usize, vertices: &mut Vec<Vec3>| -> u32 {
        let key = (a.min(b), a.max(b));
        *on_edge.entry(key).or_insert_with(|| {
            let (va, vb) = (values[a] as f64, values[b] as f64);
            let denom = vb - va;
            // Keep the point strictly inside the edge so that distinct edges never give
            // the same position (a value exactly at `iso` counts as outside).
            let t = if denom.abs() > 0.0 {
                (iso as f64 - va) / denom
            } else {
                0.5
            };
            let t = t.clamp(1e-6, 1.0 - 1e-6);
            let (pa, pb) = (pos(a), pos(b));
            vertices.push([0, 1, 2].map(|c| pa[c] + t * (pb[c] - pa[c])));
            (vertices.len() - 1) as u32
        })
    };
    // Adds triangle (p, q, r), flipped if needed so that its normal points along `out`.
    let push = |tri: [u32; 3], out: Vec3, vertices: &[Vec3], faces: &mut Vec<[u32; 3]>| {
        let [a, b, c] = tri.map(|v| vertices[v as usize]);
        let e1 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let e2 = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let n = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ];
        let d = n[0] * out[0] + n[1] * out[1] + n[2] * out[2];
        faces.push(if d >= 0.0 {
            tri
        } else {
            [tri[0], tri[2], tri[1]]
        });
    };
    if nx < 2 || ny < 2 || nz < 2 {
        return Mesh::new(vertices, faces);
    }
    for i in 0..nx - 1 {
        for j in 0..ny - 1 {
            for k in 0..nz - 1 {
                let g = CORNERS.map(|c| index(i + c[0], j + c[1], k + c[2]));
                let mask = g.iter().fold(0u8, |m, &x| (m << 1) | inside(x) as u8);
                if mask == 0 || mask == 0xff {
                    continue;
                }
                for tet in TETS {
                    let v = tet.map(|c| g[c]);
                    let (ins, outs): (Vec<usize>, Vec<usize>) = v.iter().partition(|&&x| inside(x));
                    if ins.is_empty() || outs.is_empty() {
                        continue;
                    }
                    // Direction from the inside corners' centroid to the outside ones':
                    // it crosses the (planar) iso-surface of the linear interpolant from
                    // its inside to its outside.
                    let centroid = |s: &[usize]| {
                        let mut c = [0.0; 3];
                        for &x in s {
                            let p = pos(x);
                            for d in 0..3 {
                                c[d] += p[d] / s.len() as f64;
                            }
                        }
                        c
                    };
                    let (ci, co) = (centroid(&ins), centroid(&outs));
                    let out = [co[0] - ci[0], co[1] - ci[1], co[2] - ci[2]];
                    match (ins.len(), outs.len()) {
                        (1, 3) => {
                            let t = [0, 1, 2].map(|m| edge_vertex(ins[0], outs[m], &mut vertices));
                            push(t, out, &vertices, &mut faces);
                        }
                        (3, 1) => {
                            let t = [0, 1, 2].map(|m| edge_vertex(ins[m], outs[0], &mut vertices));
                            push(t, out, &vertices, &mut faces);
                        }
                        _ => {
                            // Quad, in cyclic order: (a,c), (a,d), (b,d), (b,c).
                            let (a, b, c, d) = (ins[0], ins[1], outs[0], outs[1]);
                            let ac = edge_vertex(a, c, &mut vertices);
                            let ad = edge_vertex(a, d, &mut vertices);
                            let bd = edge_vertex(b, d, &mut vertices);
                            let bc = edge_vertex(b, c, &mut vertices);
                            push([ac, ad, bd], out, &vertices, &mut faces);
                            push([ac, bd, bc], out, &vertices, &mut faces);
                        }
                    }
                }
            }
        }
    }
    Mesh::new(vertices, faces)
}
