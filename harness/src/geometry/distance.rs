//! Distance to a mesh's triangle surface (not to its nearest vertex), through parry's
//! bounding-volume tree. parry works in f32: at grasp scale (0.1 m) its rounding is
//! ~1e-8 m, far below every tolerance of the protocols.

use parry3d::math::Vector;
use parry3d::query::PointQuery;
use parry3d::shape::TriMesh;

use crate::error::{Error, Result};
use crate::mesh::{Mesh, Vec3};

/// A triangle surface for distance queries.
pub struct SurfaceMesh {
    tri: TriMesh,
}

impl SurfaceMesh {
    /// Builds parry's tree over `mesh`; `what` names the mesh in the error when that fails.
    pub fn new(mesh: &Mesh, what: &str) -> Result<SurfaceMesh> {
        let vertices = mesh.vertices.iter().map(|v| to_parry(*v)).collect();
        let tri = TriMesh::new(vertices, mesh.faces.clone())
            .map_err(|e| Error::mesh(what, format!("cannot build its search tree: {e}")))?;
        Ok(SurfaceMesh { tri })
    }

    /// Distance from `p` to the closest point of the surface (m).
    pub fn distance(&self, p: Vec3) -> f64 {
        let q = to_parry(p);
        let proj = self.tri.project_local_point(q, false);
        (proj.point - q).length() as f64
    }

    /// The distance when it is at most `max` (m), otherwise `None`; prunes the search.
    pub fn distance_within(&self, p: Vec3, max: f64) -> Option<f64> {
        let q = to_parry(p);
        self.tri
            .project_local_point_with_max_dist(q, false, max as f32)
            .map(|proj| (proj.point - q).length() as f64)
            .filter(|d| *d <= max)
    }

    /// The distance to the closest surface point and the unit normal of its triangle (as
    /// the faces wind: outward on a closed, outward mesh) when within `max` (m).
    pub fn normal_within(&self, p: Vec3, max: f64) -> Option<(f64, Vec3)> {
        let q = to_parry(p);
        let (id, proj, _) = parry3d::shape::CompositeShapeRef(&self.tri)
            .project_local_point_and_get_location(q, max as f32, false)?;
        let d = (proj.point - q).length() as f64;
        let n = self.tri.triangle(id).normal()?;
        (d <= max).then(|| (d, [n.x, n.y, n.z].map(f64::from)))
    }
}

pub(super) fn to_parry(v: Vec3) -> Vector {
    Vector::new(v[0] as f32, v[1] as f32, v[2] as f32)
}
