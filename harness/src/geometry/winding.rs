//! The robust inside test of `strict`: generalized winding number >= 0.5 (Jacobson et
//! al. 2013). It stays right on the non-watertight meshes that real datasets ship.
//!
//! Speed: a bounding-volume tree over the triangles; a subtree far from the query
//! (distance > `FAR` x its radius) contributes through its first-order dipole, the
//! area-weighted normal at the area-weighted centroid (Barill et al. 2018). That is
//! within ~0.03 of the exact sum; a point whose approximate winding number falls
//! within `AMBIGUOUS` of the threshold is decided by the exact sum, so the inside
//! test itself is exact.

use super::Inside;
use crate::mesh::{add, cross, dot, norm, scale, sub, Mesh, Vec3};

const LEAF: usize = 8;
const FAR: f64 = 2.5;
/// Approximate values this close to 0.5 are recomputed exactly.
const AMBIGUOUS: f64 = 0.15;
const FOUR_PI: f64 = 4.0 * std::f64::consts::PI;

struct Node {
    /// Area-weighted centroid and the subtree radius around it.
    centre: Vec3,
    radius: f64,
    /// Sum of area-weighted normals (half the cross products).
    dipole: Vec3,
    /// Leaf: triangles `first..first+count`; inner: children `first` and `first+1`.
    first: u32,
    count: u32,
}

impl Node {
    const EMPTY: Node = Node {
        centre: [0.0; 3],
        radius: 0.0,
        dipole: [0.0; 3],
        first: 0,
        count: 0,
    };
}

/// A mesh prepared for winding-number queries: its triangles in a bounding-volume tree.
pub struct WindingMesh {
    tris: Vec<[Vec3; 3]>,
    nodes: Vec<Node>,
}

impl WindingMesh {
    /// Builds the tree over `mesh`'s triangles (copied; the mesh is not kept).
    pub fn new(mesh: &Mesh) -> WindingMesh {
        let mut tris: Vec<[Vec3; 3]> = (0..mesh.faces.len()).map(|f| mesh.triangle(f)).collect();
        let mut nodes = Vec::with_capacity(2 * tris.len() / LEAF + 1);
        nodes.push(Node::EMPTY);
        let n = tris.len();
        build(&mut tris, &mut nodes, 0, 0, n);
        WindingMesh { tris, nodes }
    }

    /// Exact generalized winding number: the sum over every triangle.
    pub fn winding_number_exact(&self, p: Vec3) -> f64 {
        self.tris.iter().map(|t| solid_angle(t, p)).sum::<f64>() / FOUR_PI
    }

    /// Generalized winding number at `p` (1 inside a closed mesh, 0 outside), with
    /// far subtrees approximated (error ~0.03).
    pub fn winding_number(&self, p: Vec3) -> f64 {
        let mut stack = vec![0usize];
        let mut w = 0.0;
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i];
            let d = sub(node.centre, p);
            let dist = norm(d);
            if node.count == 0 && dist > FAR * node.radius {
                w += dot(node.dipole, d) / (FOUR_PI * dist * dist * dist);
            } else if node.count > 0 {
                let range = node.first as usize..(node.first + node.count) as usize;
                w += self.tris[range]
                    .iter()
                    .map(|t| solid_angle(t, p))
                    .sum::<f64>()
                    / FOUR_PI;
            } else {
                stack.push(node.first as usize);
                stack.push(node.first as usize + 1);
            }
        }
        w
    }
}

/// Builds node `at` over `tris[lo..hi]` (median split on the longest axis of centroids).
fn build(tris: &mut [[Vec3; 3]], nodes: &mut Vec<Node>, at: usize, lo: usize, hi: usize) {
    let part = &mut tris[lo..hi];
    let mut area_sum = 0.0;
    let mut centre = [0.0; 3];
    let mut dipole = [0.0; 3];
    for t in part.iter() {
        let n = scale(cross(sub(t[1], t[0]), sub(t[2], t[0])), 0.5);
        let a = norm(n);
        let c = scale(add(add(t[0], t[1]), t[2]), 1.0 / 3.0);
        centre = add(centre, scale(c, a));
        area_sum += a;
        dipole = add(dipole, n);
    }
    if area_sum > 0.0 {
        centre = scale(centre, 1.0 / area_sum);
    } else {
        centre = part[0][0];
    }
    let radius = part
        .iter()
        .flatten()
        .map(|v| norm(sub(*v, centre)))
        .fold(0.0, f64::max);
    nodes[at].centre = centre;
    nodes[at].radius = radius;
    nodes[at].dipole = dipole;
    if part.len() <= LEAF {
        nodes[at].first = lo as u32;
        nodes[at].count = part.len() as u32;
        return;
    }
    let centroid = |t: &[Vec3; 3]| scale(add(add(t[0], t[1]), t[2]), 1.0 / 3.0);
    let (mut mn, mut mx) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for t in part.iter() {
        let c = centroid(t);
        for k in 0..3 {
            mn[k] = mn[k].min(c[k]);
            mx[k] = mx[k].max(c[k]);
        }
    }
    let axis = (0..3)
        .max_by(|&a, &b| (mx[a] - mn[a]).total_cmp(&(mx[b] - mn[b])))
        .unwrap();
    let mid = part.len() / 2;
    part.select_nth_unstable_by(mid, |a, b| centroid(a)[axis].total_cmp(&centroid(b)[axis]));
    let first = nodes.len();
    for _ in 0..2 {
        nodes.push(Node::EMPTY);
    }
    nodes[at].first = first as u32;
    nodes[at].count = 0;
    build(tris, nodes, first, lo, lo + mid);
    build(tris, nodes, first + 1, lo + mid, hi);
}

/// Signed solid angle of a triangle seen from `p` (Van Oosterom & Strackee 1983).
fn solid_angle(t: &[Vec3; 3], p: Vec3) -> f64 {
    let a = sub(t[0], p);
    let b = sub(t[1], p);
    let c = sub(t[2], p);
    let (la, lb, lc) = (norm(a), norm(b), norm(c));
    let num = dot(a, cross(b, c));
    let den = la * lb * lc + dot(a, b) * lc + dot(b, c) * la + dot(c, a) * lb;
    2.0 * num.atan2(den)
}

impl Inside for WindingMesh {
    /// Winding number >= 0.5, exact near the threshold.
    fn contains(&self, p: Vec3) -> bool {
        let w = self.winding_number(p);
        if (w - 0.5).abs() < AMBIGUOUS {
            return self.winding_number_exact(p) >= 0.5;
        }
        w >= 0.5
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives;

    #[test]
    fn closed_mesh_gives_one_inside_zero_outside() {
        let m = primitives::icosphere(0.05, 3);
        let w = WindingMesh::new(&m);
        for p in [[0.0, 0.0, 0.0], [0.01, 0.02, -0.03], [0.049, 0.0, 0.0]] {
            assert!((w.winding_number_exact(p) - 1.0).abs() < 1e-9);
            assert!((w.winding_number(p) - 1.0).abs() < 0.05);
        }
        for p in [[0.2, 0.0, 0.0], [0.0, 0.06, 0.0]] {
            assert!(w.winding_number_exact(p).abs() < 1e-9);
            assert!(w.winding_number(p).abs() < 0.05);
        }
    }

    /// The inside test decides every point as the exact sum does, including points a
    /// hair from the surface where the approximation alone could err.
    #[test]
    fn contains_matches_exact_sum() {
        let m = primitives::torus(0.05, 0.02, 32, 16);
        let w = WindingMesh::new(&m);
        let mut rng = crate::rng::SplitMix64::seeded(7);
        let mut rnd = || (rng.next_f64() - 0.5) * 0.16;
        for _ in 0..3000 {
            let p = [rnd(), rnd(), rnd() * 0.4];
            assert_eq!(w.contains(p), w.winding_number_exact(p) >= 0.5, "{p:?}");
        }
    }
}
