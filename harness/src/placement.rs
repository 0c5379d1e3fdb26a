//! Placing a hand against an object by signed distance: the field (distance to the
//! object's triangle surface, negative inside by the winding number), bisection, and
//! the open hand's vertex groups (contact zones, vertices dominated by joints). Shared
//! by the demo's grasps (`crate::demo`) and the native grasp planners (`baselines`).

use parry3d::math::Vector;
use parry3d::query::PointQuery;
use parry3d::shape::TriMesh;

use crate::error::{Error, Result};
use crate::geometry::winding::WindingMesh;
use crate::geometry::Inside;
use crate::hand::skinned::{SkinnedHand, ZONE_NAMES};
use crate::mesh::{Mesh, Vec3};

/// Signed distance to an object: the distance to its triangle surface (as
/// [`crate::geometry::SurfaceMesh`] computes it), negative inside by the winding
/// number (as [`WindingMesh::contains`] decides it).
pub struct SignedDistance {
    tri: TriMesh,
    winding: WindingMesh,
    grid: Option<SignGrid>,
}

/// Inside / outside at the centres of a coarse grid over the object's bounding box:
/// a point farther from the surface than from its nearest centre is on that centre's
/// side, so it takes the centre's sign without a winding-number query.
struct SignGrid {
    origin: Vec3,
    cell: f64,
    dims: [usize; 3],
    inside: Vec<bool>,
}

impl SignGrid {
    /// The sign at `p` when the grid decides it (`d` is the distance from `p` to the
    /// surface): `Some(false)` outside the grid, the nearest centre's sign when `p` is
    /// closer to that centre than to the surface, `None` otherwise.
    fn sign(&self, p: Vec3, d: f64) -> Option<bool> {
        let mut idx = [0usize; 3];
        let mut off2 = 0.0;
        for k in 0..3 {
            let u = (p[k] - self.origin[k]) / self.cell - 0.5;
            let i = u.round();
            if i < 0.0 || i >= self.dims[k] as f64 {
                return Some(false);
            }
            idx[k] = i as usize;
            off2 += ((u - i) * self.cell).powi(2);
        }
        // A margin for parry's f32 distances.
        if off2.sqrt() < d - 1e-6 {
            Some(self.inside[(idx[0] * self.dims[1] + idx[1]) * self.dims[2] + idx[2]])
        } else {
            None
        }
    }
}

impl SignedDistance {
    /// `what` names the object in errors.
    pub fn new(mesh: &Mesh, what: &str) -> Result<SignedDistance> {
        let vertices = mesh.vertices.iter().map(|v| to_parry(*v)).collect();
        let tri = TriMesh::new(vertices, mesh.faces.clone())
            .map_err(|e| Error::mesh(what, format!("cannot build its search tree: {e}")))?;
        Ok(SignedDistance {
            tri,
            winding: WindingMesh::new(mesh),
            grid: None,
        })
    }

    /// Adds a sign grid of about `cells` cells along the longest side of the object's
    /// bounding box (grown by one cell, so that the grid's outside is the object's
    /// outside): most inside tests then need no winding-number query. The signs are the
    /// same as without it, up to parry's f32 rounding of the distance.
    pub fn with_sign_grid(mut self, mesh: &Mesh, cells: usize) -> SignedDistance {
        let b = mesh.aabb();
        let longest = (0..3).map(|k| b.max[k] - b.min[k]).fold(0.0, f64::max);
        let cell = (longest / cells.max(1) as f64).max(1e-6);
        let origin = [0, 1, 2].map(|k| b.min[k] - cell);
        let dims = [0, 1, 2].map(|k| ((b.max[k] - b.min[k]) / cell).ceil() as usize + 2);
        let mut inside = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
        for i in 0..dims[0] {
            for j in 0..dims[1] {
                for k in 0..dims[2] {
                    let c = [
                        origin[0] + (i as f64 + 0.5) * cell,
                        origin[1] + (j as f64 + 0.5) * cell,
                        origin[2] + (k as f64 + 0.5) * cell,
                    ];
                    inside.push(self.winding.contains(c));
                }
            }
        }
        self.grid = Some(SignGrid {
            origin,
            cell,
            dims,
            inside,
        });
        self
    }

    fn inside(&self, p: Vec3, d: f64) -> bool {
        match self.grid.as_ref().and_then(|g| g.sign(p, d)) {
            Some(s) => s,
            None => self.winding.contains(p),
        }
    }

    /// Signed distance at `p` (m): negative inside.
    pub fn at(&self, p: Vec3) -> f64 {
        let q = to_parry(p);
        let proj = self.tri.project_local_point(q, false);
        let d = (proj.point - q).length() as f64;
        if self.inside(p, d) {
            -d
        } else {
            d
        }
    }

    /// Whether the signed distance at `p` is below `level` (m, at most 0): as
    /// `self.at(p) < level`, but a point farther from the surface than `-level` and
    /// than the sign grid's cells are wide is decided without an exact distance.
    pub fn is_below(&self, p: Vec3, level: f64) -> bool {
        let band = match &self.grid {
            Some(g) => (-level).max(g.cell),
            None => return self.at(p) < level,
        };
        let q = to_parry(p);
        match self
            .tri
            .project_local_point_with_max_dist(q, false, band as f32)
        {
            Some(proj) => {
                let d = (proj.point - q).length() as f64;
                if d <= band {
                    return self.inside(p, d) && -d < level;
                }
                self.inside(p, d)
            }
            // Farther than `band` >= -level: below exactly when inside, and the grid's
            // nearest centre (at most 0.87 cells away) is on the same side.
            None => self.inside(p, band + 2e-6),
        }
    }

    /// Signed distance at `p` and the closest surface point.
    pub fn closest(&self, p: Vec3) -> (f64, Vec3) {
        let q = to_parry(p);
        let proj = self.tri.project_local_point(q, false);
        let d = (proj.point - q).length() as f64;
        let c = [proj.point.x, proj.point.y, proj.point.z].map(|x| x as f64);
        (if self.inside(p, d) { -d } else { d }, c)
    }

    /// As [`SignedDistance::closest`] when `p` is at most `band` from the surface,
    /// otherwise `None` (a pruned search, faster for far points).
    pub fn closest_within(&self, p: Vec3, band: f64) -> Option<(f64, Vec3)> {
        let q = to_parry(p);
        let proj = self
            .tri
            .project_local_point_with_max_dist(q, false, band as f32)?;
        let d = (proj.point - q).length() as f64;
        if d > band {
            return None;
        }
        let c = [proj.point.x, proj.point.y, proj.point.z].map(|x| x as f64);
        Some((if self.inside(p, d) { -d } else { d }, c))
    }

    /// The smallest signed distance over some vertices.
    pub fn min_over(&self, points: &[Vec3], which: &[usize]) -> f64 {
        which
            .iter()
            .map(|&i| self.at(points[i]))
            .fold(f64::INFINITY, f64::min)
    }
}

fn to_parry(v: Vec3) -> Vector {
    Vector::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

/// The largest x in [lo, hi] with `ok(x)`, for `ok` true at `lo` and false at `hi`
/// (40 halvings).
pub fn bisect(lo: f64, hi: f64, ok: impl Fn(f64) -> bool) -> f64 {
    bisect_n(lo, hi, 40, ok)
}

/// As [`bisect`] with `halvings` halvings.
pub fn bisect_n(mut lo: f64, mut hi: f64, halvings: usize, ok: impl Fn(f64) -> bool) -> f64 {
    for _ in 0..halvings {
        let mid = 0.5 * (lo + hi);
        if ok(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// The vertices of a contact zone ([`ZONE_NAMES`]).
pub fn zone_vertices(hand: &SkinnedHand, zone: &str) -> Vec<usize> {
    let z = ZONE_NAMES.iter().position(|n| *n == zone).unwrap() as u8;
    (0..hand.contact_zones.len())
        .filter(|&i| hand.contact_zones[i] == z)
        .collect()
}

/// Vertices whose largest skinning weight is on one of `joints`.
pub fn dominated_by(hand: &SkinnedHand, joints: &[usize]) -> Vec<usize> {
    hand.bone_of_vertex
        .iter()
        .enumerate()
        .filter(|(_, b)| joints.contains(&usize::from(**b)))
        .map(|(i, _)| i)
        .collect()
}

/// The centroid of some points.
pub fn mean(points: &[Vec3]) -> Vec3 {
    let n = points.len() as f64;
    [0, 1, 2].map(|k| points.iter().map(|p| p[k]).sum::<f64>() / n)
}
