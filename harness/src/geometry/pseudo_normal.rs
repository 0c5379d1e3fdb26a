//! The inside test of `halo` and `oakink`'s depth: the sign of the closest feature's
//! pseudo-normal (libigl's default signed distance, Baerentzen and Aanaes 2005),
//! through parry's oriented triangle mesh. Meaningful only on a manifold, consistently
//! oriented mesh, so building one checks that.

use parry3d::query::PointQuery;
use parry3d::shape::{TriMesh, TriMeshFlags};

use super::distance::to_parry;
use super::Inside;
use crate::error::{Error, Result};
use crate::mesh::{Mesh, Vec3};

/// A mesh with parry's pseudo-normals (its `ORIENTED` flag).
pub struct PseudoNormalMesh {
    tri: TriMesh,
}

impl PseudoNormalMesh {
    /// Fails, naming `what`, when the mesh is not manifold or not consistently oriented.
    pub fn new(mesh: &Mesh, what: &str) -> Result<PseudoNormalMesh> {
        let vertices = mesh.vertices.iter().map(|v| to_parry(*v)).collect();
        let tri = TriMesh::with_flags(vertices, mesh.faces.clone(), TriMeshFlags::ORIENTED)
            .map_err(|e| {
                Error::mesh(
                    what,
                    format!(
                        "has no pseudo-normals (not manifold or not consistently oriented?): {e}"
                    ),
                )
            })?;
        Ok(PseudoNormalMesh { tri })
    }

    /// The distance to the surface (m), negative inside: one closest-point query gives
    /// both, where a winding number costs a pass over every triangle.
    pub fn signed_distance(&self, p: Vec3) -> f64 {
        let q = to_parry(p);
        let proj = self.tri.project_local_point(q, false);
        let d = (proj.point - q).length() as f64;
        if proj.is_inside {
            -d
        } else {
            d
        }
    }
}

impl Inside for PseudoNormalMesh {
    /// Inside by the sign of the closest feature's pseudo-normal.
    fn contains(&self, p: Vec3) -> bool {
        self.tri.project_local_point(to_parry(p), false).is_inside
    }
}
