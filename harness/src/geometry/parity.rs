//! The parity inside test of ObMan/GraspTTA's `batch_mesh_contains_points`: one ray
//! per point along a fixed direction, Moller-Trumbore per triangle, odd hit count =
//! inside. It is wrong on open or self-intersecting meshes, and that is the protocol.
//!
//! Speed: all rays share one direction, so a triangle can only be hit by a ray whose
//! origin projects into the triangle's projection on the plane normal to the
//! direction. Triangles are binned by their projected bounding boxes into a 2D grid;
//! a query tests only the triangles of its cell, with the exact 3D test.

use crate::mesh::{cross, dot, norm, sub, Mesh, Vec3};

/// GraspTTA's ray direction.
pub const RAY_DIRECTION: Vec3 = [0.4395064455, 0.617598629942, 0.652231566745];
/// Absolute tolerance on the determinant (parallel) and on the hit distance.
pub const TOLERANCE: f64 = 1e-7;

/// A mesh prepared for parity queries along one direction.
pub struct ParityMesh {
    dir: Vec3,
    tris: Vec<[Vec3; 3]>,
    /// Orthonormal basis of the projection plane.
    e1: Vec3,
    e2: Vec3,
    origin: [f64; 2],
    cell: f64,
    dims: [usize; 2],
    /// Cell -> range in `items`.
    starts: Vec<u32>,
    items: Vec<u32>,
}

impl ParityMesh {
    /// Prepares `mesh` for rays along `dir` (normalised here; pass the protocol's
    /// direction, rotated into the mesh's frame when the mesh is posed).
    pub fn new(mesh: &Mesh, dir: Vec3) -> ParityMesh {
        let n = norm(dir);
        let dir = dir.map(|c| c / n);
        // Any vector not parallel to dir gives the basis.
        let helper = if dir[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let e1 = {
            let c = cross(dir, helper);
            let l = norm(c);
            c.map(|x| x / l)
        };
        let e2 = cross(dir, e1);
        let tris: Vec<[Vec3; 3]> = (0..mesh.faces.len()).map(|f| mesh.triangle(f)).collect();
        let boxes: Vec<[f64; 4]> = tris
            .iter()
            .map(|t| {
                let mut b = [
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                ];
                for p in t {
                    let (x, y) = (dot(*p, e1), dot(*p, e2));
                    b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
                }
                b
            })
            .collect();
        let mut ext = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for b in &boxes {
            ext = [
                ext[0].min(b[0]),
                ext[1].min(b[1]),
                ext[2].max(b[2]),
                ext[3].max(b[3]),
            ];
        }
        // About two triangles per cell on average; square cells.
        let (w, h) = ((ext[2] - ext[0]).max(1e-9), (ext[3] - ext[1]).max(1e-9));
        let target_cells = (tris.len() as f64 / 2.0).max(1.0);
        let cell = (w * h / target_cells).sqrt().max(1e-9);
        let dims = [
            ((w / cell).ceil() as usize).clamp(1, 4096),
            ((h / cell).ceil() as usize).clamp(1, 4096),
        ];
        let cell = (w / dims[0] as f64).max(h / dims[1] as f64);
        let origin = [ext[0], ext[1]];
        // Bin with a small margin so that a point on a cell border finds every
        // triangle it could hit; the exact test decides.
        let margin = 1e-9 + 1e-9 * w.max(h);
        let cell_range = |lo: f64, hi: f64, o: f64, d: usize| {
            let a = (((lo - margin - o) / cell).floor().max(0.0) as usize).min(d - 1);
            let b = (((hi + margin - o) / cell).floor().max(0.0) as usize).min(d - 1);
            a..=b
        };
        let mut counts = vec![0u32; dims[0] * dims[1] + 1];
        for b in &boxes {
            for i in cell_range(b[0], b[2], origin[0], dims[0]) {
                for j in cell_range(b[1], b[3], origin[1], dims[1]) {
                    counts[i * dims[1] + j + 1] += 1;
                }
            }
        }
        for k in 1..counts.len() {
            counts[k] += counts[k - 1];
        }
        let starts = counts.clone();
        let mut fill = counts;
        let mut items = vec![0u32; *starts.last().unwrap() as usize];
        for (t, b) in boxes.iter().enumerate() {
            for i in cell_range(b[0], b[2], origin[0], dims[0]) {
                for j in cell_range(b[1], b[3], origin[1], dims[1]) {
                    let c = i * dims[1] + j;
                    items[fill[c] as usize] = t as u32;
                    fill[c] += 1;
                }
            }
        }
        ParityMesh {
            dir,
            tris,
            e1,
            e2,
            origin,
            cell,
            dims,
            starts,
            items,
        }
    }

    /// Number of triangles the ray from `p` along the direction hits.
    pub fn hits(&self, p: Vec3) -> usize {
        let x = (dot(p, self.e1) - self.origin[0]) / self.cell;
        let y = (dot(p, self.e2) - self.origin[1]) / self.cell;
        if x < -1e-6
            || y < -1e-6
            || x > self.dims[0] as f64 + 1e-6
            || y > self.dims[1] as f64 + 1e-6
        {
            return 0;
        }
        let i = (x.floor().max(0.0) as usize).min(self.dims[0] - 1);
        let j = (y.floor().max(0.0) as usize).min(self.dims[1] - 1);
        let c = i * self.dims[1] + j;
        let range = self.starts[c] as usize..self.starts[c + 1] as usize;
        self.items[range]
            .iter()
            .filter(|&&t| ray_hits_triangle(p, self.dir, &self.tris[t as usize]))
            .count()
    }

    pub fn contains(&self, p: Vec3) -> bool {
        self.hits(p) % 2 == 1
    }
}

/// Moller-Trumbore with the protocol's tolerances: parallel when |det| < 1e-7,
/// strict barycentric bounds, and a hit needs t >= 1e-7.
pub fn ray_hits_triangle(origin: Vec3, dir: Vec3, tri: &[Vec3; 3]) -> bool {
    let e1 = sub(tri[1], tri[0]);
    let e2 = sub(tri[2], tri[0]);
    let pvec = cross(dir, e2);
    let det = dot(e1, pvec);
    if det.abs() < TOLERANCE {
        return false;
    }
    let inv = 1.0 / det;
    let tvec = sub(origin, tri[0]);
    let u = dot(tvec, pvec) * inv;
    if !(u > 0.0 && u < 1.0) {
        return false;
    }
    let qvec = cross(tvec, e1);
    let v = dot(dir, qvec) * inv;
    if !(v > 0.0 && u + v < 1.0) {
        return false;
    }
    dot(e2, qvec) * inv >= TOLERANCE
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives;

    /// The grid answers exactly what testing every triangle answers.
    #[test]
    fn grid_matches_brute_force() {
        let mesh = primitives::torus(0.05, 0.02, 24, 12);
        let pm = ParityMesh::new(&mesh, RAY_DIRECTION);
        let tris: Vec<_> = (0..mesh.faces.len()).map(|f| mesh.triangle(f)).collect();
        let dir = pm.dir;
        let mut state = 1u64;
        for _ in 0..3000 {
            let p = [0, 1, 2].map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.16
            });
            let brute = tris.iter().filter(|t| ray_hits_triangle(p, dir, t)).count();
            assert_eq!(pm.hits(p), brute, "at {p:?}");
        }
    }
}
