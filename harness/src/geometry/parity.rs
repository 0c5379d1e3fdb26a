//! The parity inside test of ObMan/GraspTTA's `batch_mesh_contains_points`
//! (GraspTTA `metric/contactutils.py`, obman_train `handobjectdatasets/...`): one ray
//! per point along a fixed direction, Moller-Trumbore per triangle, odd hit count =
//! inside. It is wrong on open or self-intersecting meshes and near edges, and that is
//! the protocol.
//!
//! The arithmetic mirrors the original operation for operation:
//! - the direction is used as written, not normalised (its norm is 1.000005);
//! - `parallel = |det| < 1e-7`, and `invdet = 1 / (det + 0.1 * 1e-7)`: the offset
//!   scales u, v and t by det / (det + 1e-8), which on real meshes in metres (half of
//!   the triangles of a 16k-face YCB mesh have |det| < 1e-6) moves near-edge rays by
//!   percents and decides which of them count;
//! - each dot product is summed left to right, `((x0 y0) + x1 y1) + x2 y2`, as torch's
//!   small-`bmm` kernel does, and cross products are `a1 b2 - a2 b1` (no fused
//!   multiply-add);
//! - [`Precision::Torch32`]: inputs rounded to f32 and every operation in f32, as
//!   GraspTTA's `penetration.py` calls it (`torch.from_numpy(...).float()`);
//!   [`Precision::Float64`] runs the same operations in f64 (the peer's numpy and
//!   trimesh's `contains`, which the published volume code uses).
//!
//! Speed: all rays share one direction, so a triangle can only be hit by a ray whose
//! origin projects into the triangle's projection on the plane normal to the
//! direction. Triangles are binned by their projected bounding boxes into a 2D grid;
//! a query tests only the triangles of its cell, with the exact test above. The box
//! binned is that of the triangle the offset makes (its edges from v0 scaled by
//! (det + 1e-8) / det, up to 10% larger near |det| = 1e-7), padded for rounding, so the
//! grid answers exactly what testing every triangle answers (tested).

use std::ops::{Add, Div, Mul, Sub};

use super::Inside;
use crate::mesh::{cross, dot, Mesh, Vec3};

/// GraspTTA's ray direction, as written in its code (not quite unit length).
pub const RAY_DIRECTION: Vec3 = [0.4395064455, 0.617598629942, 0.652231566745];
/// The original's `tol_thresh`: parallel when |det| < it, and a hit needs t >= it.
pub const TOLERANCE: f64 = 1e-7;
/// The original's determinant offset, `0.1 * tol_thresh`.
pub const DET_OFFSET: f64 = 0.1 * TOLERANCE;

/// The floating-point type the test computes in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// f32 inputs and arithmetic: GraspTTA's penetration test (torch `.float()`).
    Torch32,
    /// f64 throughout: numpy and trimesh, as the published volume code runs.
    Float64,
    /// f64 with no determinant offset: plain Moller-Trumbore, the closest this test
    /// comes to OakInk's `check_mesh_contains` (libmesh's ray test has no offset).
    Plain64,
}

impl Precision {
    fn det_offset(self) -> f64 {
        match self {
            Precision::Torch32 | Precision::Float64 => DET_OFFSET,
            Precision::Plain64 => 0.0,
        }
    }
}

/// The operations the test needs, for f32 and f64.
trait Real:
    Copy
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
{
    fn of(x: f64) -> Self;
    fn abs(self) -> Self;
}

impl Real for f32 {
    fn of(x: f64) -> Self {
        x as f32
    }
    fn abs(self) -> Self {
        f32::abs(self)
    }
}

impl Real for f64 {
    fn of(x: f64) -> Self {
        x
    }
    fn abs(self) -> Self {
        f64::abs(self)
    }
}

type V<T> = [T; 3];

fn vsub<T: Real>(a: V<T>, b: V<T>) -> V<T> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `torch.cross`'s formula.
fn vcross<T: Real>(a: V<T>, b: V<T>) -> V<T> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// A 1x3 by 3x1 `bmm`: summed left to right.
fn vdot<T: Real>(a: V<T>, b: V<T>) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// One non-parallel triangle, with what the test precomputes once per triangle.
#[derive(Clone, Copy, Debug)]
struct Tri<T> {
    v0: V<T>,
    e1: V<T>,
    e2: V<T>,
    pvec: V<T>,
    invdet: T,
}

impl<T: Real> Tri<T> {
    /// `None` for a triangle the original calls parallel (it never counts).
    fn new(t: &[Vec3; 3], dir: V<T>, offset: f64) -> Option<(Tri<T>, T)> {
        let [v0, v1, v2] = t.map(|p| p.map(T::of));
        let (e1, e2) = (vsub(v1, v0), vsub(v2, v0));
        let pvec = vcross(dir, e2);
        let det = vdot(e1, pvec);
        if det.abs() < T::of(TOLERANCE) {
            return None;
        }
        let invdet = T::of(1.0) / (det + T::of(offset));
        Some((
            Tri {
                v0,
                e1,
                e2,
                pvec,
                invdet,
            },
            det,
        ))
    }

    fn hit(&self, p: V<T>, dir: V<T>) -> bool {
        self.line_t(p, dir).is_some_and(|t| t >= T::of(TOLERANCE))
    }

    /// Where along the line through `p` (in units of `dir`, either sign) it crosses the
    /// triangle, when it does (0 < u < 1, v > 0, u + v < 1).
    fn line_t(&self, p: V<T>, dir: V<T>) -> Option<T> {
        let tvec = vsub(p, self.v0);
        let u = vdot(tvec, self.pvec) * self.invdet;
        if !(u > T::of(0.0) && u < T::of(1.0)) {
            return None;
        }
        let qvec = vcross(tvec, self.e1);
        let v = vdot(dir, qvec) * self.invdet;
        if !(v > T::of(0.0) && u + v < T::of(1.0)) {
            return None;
        }
        Some(vdot(self.e2, qvec) * self.invdet)
    }
}

/// Triangles in one precision.
enum Tris {
    F32(Vec<Tri<f32>>),
    F64(Vec<Tri<f64>>),
}

/// A mesh prepared for parity queries along [`RAY_DIRECTION`] (or another fixed
/// direction) in the mesh's own frame (pose the mesh into the frame the protocol's rays
/// are cast in).
pub struct ParityMesh {
    tris: Tris,
    direction: Vec3,
    /// Orthonormal basis of the projection plane (f64: only for binning).
    b1: Vec3,
    b2: Vec3,
    origin: [f64; 2],
    cell: f64,
    dims: [usize; 2],
    /// Cell -> range in `items`.
    starts: Vec<u32>,
    items: Vec<u32>,
}

impl ParityMesh {
    /// Rays along [`RAY_DIRECTION`], the published code's.
    pub fn new(mesh: &Mesh, precision: Precision) -> ParityMesh {
        Self::along(mesh, precision, RAY_DIRECTION)
    }

    /// Rays along `direction` (used as given, not normalised).
    pub fn along(mesh: &Mesh, precision: Precision, direction: Vec3) -> ParityMesh {
        let tris: Vec<[Vec3; 3]> = (0..mesh.faces.len()).map(|f| mesh.triangle(f)).collect();
        match precision {
            Precision::Torch32 => Self::build(&tris, direction, precision, Tris::F32),
            Precision::Float64 | Precision::Plain64 => {
                Self::build(&tris, direction, precision, Tris::F64)
            }
        }
    }

    fn build<T: Real>(
        tris: &[[Vec3; 3]],
        direction: Vec3,
        precision: Precision,
        wrap: fn(Vec<Tri<T>>) -> Tris,
    ) -> ParityMesh
    where
        f64: From<T>,
    {
        let dir = direction.map(T::of);
        let unit = {
            let n = dot(direction, direction).sqrt();
            direction.map(|c| c / n)
        };
        // Any vector not parallel to the direction gives the basis.
        let b1 = {
            let axis = if unit[0].abs() < 0.9 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 1.0, 0.0]
            };
            let c = cross(unit, axis);
            let l = dot(c, c).sqrt();
            c.map(|x| x / l)
        };
        let b2 = cross(unit, b1);
        let mut kept = Vec::with_capacity(tris.len());
        let mut boxes = Vec::with_capacity(tris.len());
        for t in tris {
            let offset = precision.det_offset();
            let Some((tri, det)) = Tri::new(t, dir, offset) else {
                continue;
            };
            boxes.push(hit_box(&tri, f64::from(det), offset, b1, b2));
            kept.push(tri);
        }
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
        if boxes.is_empty() {
            ext = [0.0, 0.0, 0.0, 0.0];
        }
        // About two triangles per cell on average; square cells.
        let (w, h) = ((ext[2] - ext[0]).max(1e-9), (ext[3] - ext[1]).max(1e-9));
        let target_cells = (boxes.len() as f64 / 2.0).max(1.0);
        let cell = (w * h / target_cells).sqrt().max(1e-9);
        let dims = [
            ((w / cell).ceil() as usize).clamp(1, 4096),
            ((h / cell).ceil() as usize).clamp(1, 4096),
        ];
        let cell = (w / dims[0] as f64).max(h / dims[1] as f64);
        let origin = [ext[0], ext[1]];
        let cell_range = |lo: f64, hi: f64, o: f64, d: usize| {
            let a = (((lo - o) / cell).floor().max(0.0) as usize).min(d - 1);
            let b = (((hi - o) / cell).floor().max(0.0) as usize).min(d - 1);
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
            tris: wrap(kept),
            direction,
            b1,
            b2,
            origin,
            cell,
            dims,
            starts,
            items,
        }
    }

    /// The candidate triangles for a ray from `p`.
    fn candidates(&self, p: Vec3) -> &[u32] {
        let x = (dot(p, self.b1) - self.origin[0]) / self.cell;
        let y = (dot(p, self.b2) - self.origin[1]) / self.cell;
        if !(x >= 0.0 && y >= 0.0 && x <= self.dims[0] as f64 && y <= self.dims[1] as f64) {
            return &[];
        }
        let i = (x.floor() as usize).min(self.dims[0] - 1);
        let j = (y.floor() as usize).min(self.dims[1] - 1);
        let c = i * self.dims[1] + j;
        &self.items[self.starts[c] as usize..self.starts[c + 1] as usize]
    }

    /// Number of triangles the ray from `p` hits.
    pub fn hits(&self, p: Vec3) -> usize {
        let items = self.candidates(p);
        match &self.tris {
            Tris::F32(t) => count(t, items, p, self.direction),
            Tris::F64(t) => count(t, items, p, self.direction),
        }
    }

    /// Hits of the ray from `p` along the direction and of the ray against it (t at
    /// least [`TOLERANCE`] either way).
    pub fn hits_both_ways(&self, p: Vec3) -> (usize, usize) {
        let items = self.candidates(p);
        match &self.tris {
            Tris::F32(t) => count_both(t, items, p, self.direction),
            Tris::F64(t) => count_both(t, items, p, self.direction),
        }
    }

    /// Hits by testing every triangle (the reference the grid must reproduce).
    pub fn hits_brute_force(&self, p: Vec3) -> usize {
        let all = |n: usize| (0..n as u32).collect::<Vec<u32>>();
        match &self.tris {
            Tris::F32(t) => count(t, &all(t.len()), p, self.direction),
            Tris::F64(t) => count(t, &all(t.len()), p, self.direction),
        }
    }
}

impl Inside for ParityMesh {
    /// An odd number of triangles hit by the ray from `p`.
    fn contains(&self, p: Vec3) -> bool {
        self.hits(p) % 2 == 1
    }
}

fn count<T: Real>(tris: &[Tri<T>], items: &[u32], p: Vec3, dir: Vec3) -> usize {
    let (p, dir) = (p.map(T::of), dir.map(T::of));
    items
        .iter()
        .filter(|&&t| tris[t as usize].hit(p, dir))
        .count()
}

fn count_both<T: Real>(tris: &[Tri<T>], items: &[u32], p: Vec3, dir: Vec3) -> (usize, usize) {
    let (p, dir) = (p.map(T::of), dir.map(T::of));
    let (tol, mut ahead, mut behind) = (T::of(TOLERANCE), 0, 0);
    for &t in items {
        match tris[t as usize].line_t(p, dir) {
            Some(t) if t >= tol => ahead += 1,
            Some(t) if t <= T::of(0.0) - tol => behind += 1,
            _ => {}
        }
    }
    (ahead, behind)
}

/// The direction trimesh's `contains` retries a point along when its two rays
/// disagree and both hit something. trimesh draws it at random (unseeded); this fixed
/// draw keeps the figure reproducible.
pub const RETRY_DIRECTION: Vec3 = [-0.2896582, 0.4184841, 0.8607957];

/// trimesh's `Trimesh.contains` (`ray_util.contains_points`), which GraspTTA's
/// published volume code (`intersect_vox`) calls on the hand: points outside the
/// mesh's bounding box are outside; otherwise a ray along [`RAY_DIRECTION`] and one
/// against it are cast, and an odd count on both sides is inside, an even count on
/// both outside; when the two disagree, no hit on one side means outside, and
/// otherwise the point is decided by two rays along [`RETRY_DIRECTION`] (inside when
/// they agree on odd). Hits are counted by the parity test's triangle test in f64
/// (trimesh intersects the ray with each face's plane and checks barycentrics; the two
/// differ only for rays through an edge or a vertex).
pub struct TrimeshContains<'a> {
    mesh: &'a Mesh,
    rays: ParityMesh,
    /// Built on the first point whose two rays disagree (few are).
    retry: std::sync::OnceLock<ParityMesh>,
    lo: Vec3,
    hi: Vec3,
}

impl<'a> TrimeshContains<'a> {
    /// trimesh's test on `mesh`, with its bounds taken from the vertices its faces use.
    pub fn new(mesh: &'a Mesh) -> TrimeshContains<'a> {
        // trimesh's bounds are those of the vertices the faces use.
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for &i in mesh.faces.iter().flatten() {
            let v = mesh.vertices[i as usize];
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        TrimeshContains {
            mesh,
            rays: ParityMesh::new(mesh, Precision::Float64),
            retry: std::sync::OnceLock::new(),
            lo,
            hi,
        }
    }
}

/// The projected box (in the `b1`, `b2` plane) of every ray origin that can hit `tri`:
/// the triangle with its edges from v0 scaled by 1 / k, k = det / (det + offset), the
/// factor the offset puts on u and v, padded by 1% of its size plus 1 um for rounding
/// (f32 barycentrics err by well under that).

impl<'a> Inside for TrimeshContains<'a> {
    fn contains(&self, p: Vec3) -> bool {
        if !(0..3).all(|k| p[k] > self.lo[k] && p[k] < self.hi[k]) {
            return false;
        }
        let (ahead, behind) = self.rays.hits_both_ways(p);
        if ahead % 2 == behind % 2 {
            return ahead % 2 == 1;
        }
        if ahead == 0 || behind == 0 {
            return false;
        }
        let retry = self
            .retry
            .get_or_init(|| ParityMesh::along(self.mesh, Precision::Float64, RETRY_DIRECTION));
        let (ahead, behind) = retry.hits_both_ways(p);
        ahead % 2 == 1 && behind % 2 == 1
    }
}

fn hit_box<T: Real>(tri: &Tri<T>, det: f64, offset: f64, b1: Vec3, b2: Vec3) -> [f64; 4]
where
    f64: From<T>,
{
    let s = (det + offset) / det;
    let f = |v: V<T>| v.map(f64::from);
    let (v0, e1, e2) = (f(tri.v0), f(tri.e1), f(tri.e2));
    let corners = [
        v0,
        [0, 1, 2].map(|k| v0[k] + e1[k] * s.max(1.0)),
        [0, 1, 2].map(|k| v0[k] + e2[k] * s.max(1.0)),
    ];
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in corners {
        let (x, y) = (dot(p, b1), dot(p, b2));
        b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
    }
    let pad = 0.01 * (b[2] - b[0]).max(b[3] - b[1]) + 1e-6;
    [b[0] - pad, b[1] - pad, b[2] + pad, b[3] + pad]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives;

    /// The grid answers exactly what testing every triangle answers, in both
    /// precisions, for random points and for points whose ray grazes an edge (where
    /// the offset decides).
    #[test]
    fn grid_matches_brute_force() {
        let mesh = primitives::torus(0.05, 0.02, 24, 12);
        let mut rng = crate::rng::SplitMix64::seeded(1);
        let mut r = || rng.next_f64();
        for precision in [Precision::Torch32, Precision::Float64, Precision::Plain64] {
            let pm = ParityMesh::new(&mesh, precision);
            for k in 0..6000 {
                let p = if k % 2 == 0 {
                    [0, 1, 2].map(|_| (r() - 0.5) * 0.16)
                } else {
                    // A point on an edge, 0-20 cm back along the ray, nudged by < 1 um.
                    let t = mesh.triangle((r() * mesh.faces.len() as f64) as usize);
                    let (a, b, w) = (t[0], t[1], r());
                    let back = r() * 0.2;
                    [0, 1, 2].map(|i| {
                        a[i] + (b[i] - a[i]) * w - RAY_DIRECTION[i] * back + (r() - 0.5) * 1e-6
                    })
                };
                assert_eq!(pm.hits(p), pm.hits_brute_force(p), "{precision:?} at {p:?}");
            }
        }
    }

    /// The offset on its own: a triangle with det just above the parallel threshold,
    /// hit near an edge, where 1 / det and 1 / (det + 1e-8) disagree. The triangle
    /// lies in a plane containing the ray's direction but for a tilt that sets det.
    #[test]
    fn offset_decides_a_near_edge_ray() {
        let d = RAY_DIRECTION;
        // e2 perpendicular-ish to d, e1 chosen so that det = e1 . (d x e2) ~ 1.05e-7.
        let e2 = [0.0, 0.01, -0.01 * d[1] / d[2]];
        let n = cross(d, e2);
        let nn = dot(n, n);
        let det = 1.05e-7;
        let e1 = n.map(|c| c * det / nn);
        let v0 = [0.0; 3];
        let tri = [v0, e1, e2];
        // A point whose true u is 0.95: with the offset u' = 0.95 * det / (det + 1e-8)
        // = 0.867, inside either way; with true u = 1.05, u' = 0.959: a hit that 1 / det
        // would refuse.
        let origin_at =
            |u: f64, v: f64| [0, 1, 2].map(|k| v0[k] + e1[k] * u + e2[k] * v - d[k] * 0.05);
        let m = Mesh::new(tri.to_vec(), vec![[0, 1, 2]]);
        let pm = ParityMesh::new(&m, Precision::Float64);
        assert_eq!(pm.hits(origin_at(0.95, 0.02)), 1);
        assert_eq!(pm.hits(origin_at(1.05, 0.02)), 1, "the offset stretches u");
        assert_eq!(pm.hits(origin_at(1.12, 0.02)), 0);
        // The reversed winding (det < 0) shrinks it instead.
        let flipped = Mesh::new(vec![v0, e2, e1], vec![[0, 1, 2]]);
        let pf = ParityMesh::new(&flipped, Precision::Float64);
        let at = |u: f64| [0, 1, 2].map(|k| e1[k] * u + e2[k] * 0.02 - d[k] * 0.05);
        assert_eq!(pf.hits(at(0.85)), 1);
        assert_eq!(pf.hits(at(0.95)), 0, "the offset shrinks it");
    }

    /// A 10 cm cube (centred on the origin) without the triangles of its bottom face.
    fn bottomless_cube() -> Mesh {
        let mut m = crate::primitives::cuboid([0.1, 0.1, 0.1]);
        m.faces
            .retain(|f| !f.iter().all(|&i| m.vertices[i as usize][2] < 0.0));
        assert_eq!(m.faces.len(), 10);
        m
    }

    #[test]
    fn trimesh_contains_culls_the_box_and_asks_both_ways() {
        let closed = crate::primitives::cuboid([0.1, 0.1, 0.1]);
        let t = TrimeshContains::new(&closed);
        assert!(t.contains([0.0, 0.0, 0.0]) && t.contains([0.04, -0.03, 0.02]));
        assert!(!t.contains([0.0, 0.0, 0.06]));
        let open = bottomless_cube();
        let (one_ray, both) = (
            ParityMesh::new(&open, Precision::Float64),
            TrimeshContains::new(&open),
        );
        // At the centre the ray ahead leaves through the top (1 hit) and the one behind
        // through the missing bottom (0): one ray says inside, trimesh outside.
        assert_eq!(one_ray.hits_both_ways([0.0, 0.0, 0.0]), (1, 0));
        assert!(one_ray.contains([0.0, 0.0, 0.0]) && !both.contains([0.0, 0.0, 0.0]));
        // Below the box, the ray ahead enters through the open bottom and hits the top
        // once: "inside" to one ray, outside the bounding box to trimesh.
        let below = [0.0, 0.0, -0.07];
        assert_eq!(one_ray.hits(below), 1);
        assert!(!both.contains(below));
        // Near a side wall the rays leave through walls both ways: inside to both.
        let side = [0.045, -0.045, 0.0];
        assert_eq!(one_ray.hits_both_ways(side), (1, 1));
        assert!(both.contains(side));
    }
}
