//! Per-object work, done once and shared by every grasp of the object (and by every
//! thread): search trees, inside-test structures, surface samples, the rigid body.
//! Each part is built on first use, so a protocol pays only for what it reads.

use std::sync::{Arc, OnceLock};

use crate::error::{Error, Result};
use crate::geometry::parity::Precision;
use crate::geometry::voxel::subdivide_to_size;
use crate::geometry::{ParityMesh, PseudoNormalMesh, SurfaceMesh, WindingMesh};
use crate::mesh::{Mesh, Vec3};
use crate::metrics::volume::{filled_voxel_centres, Solid};
use crate::objects::ObjectSpec;

/// One object of a set, loaded, validated and ready for every metric; shared by all grasps.
pub struct PreparedObject {
    /// The object's id in its set.
    pub id: String,
    /// The mesh in the object's own frame (m).
    pub mesh: Mesh,
    /// Whether the mesh is watertight ([`Mesh::is_watertight`]); a warning names it when not.
    pub watertight: bool,
    /// Distance queries to the surface, for depth and contact.
    pub surface: SurfaceMesh,
    /// The mean of the vertices (object frame): the legacy drop's centre of mass and the point
    /// whose final position `oakink` reports.
    pub vertex_mean: Vec3,
    parity: OnceLock<ParityMesh>,
    winding: OnceLock<WindingMesh>,
    oriented: OnceLock<Result<PseudoNormalMesh, String>>,
    voxels: OnceLock<(u32, Vec<Vec3>, f64)>,
    shell: OnceLock<(f64, Result<Vec<Vec3>, String>)>,
    /// The body and the decomposition it was built from (one per object and run).
    body: OnceLock<(
        sim::DecompositionParams,
        Result<Arc<sim::ObjectBody>, String>,
    )>,
}

impl PreparedObject {
    /// Loads and validates the object's mesh; the rest is built when first asked for.
    pub fn new(spec: &ObjectSpec) -> crate::error::Result<PreparedObject> {
        let mesh = spec.load()?;
        let what = format!("object `{}`", spec.id);
        mesh.validate(&what)?;
        Ok(PreparedObject {
            id: spec.id.clone(),
            watertight: mesh.is_watertight(),
            surface: SurfaceMesh::new(&mesh, &what)?,
            vertex_mean: mesh.vertex_mean(),
            mesh,
            parity: OnceLock::new(),
            winding: OnceLock::new(),
            oriented: OnceLock::new(),
            voxels: OnceLock::new(),
            shell: OnceLock::new(),
            body: OnceLock::new(),
        })
    }

    /// The penetration test's parity structure (f32, as GraspTTA runs it) for the
    /// object as it lies in its own frame (valid for grasps whose object pose is the
    /// identity; others pose the mesh first, as the original sees it).
    pub fn parity(&self) -> &ParityMesh {
        self.parity
            .get_or_init(|| ParityMesh::new(&self.mesh, Precision::Torch32))
    }

    /// The winding-number structure, for `strict`'s inside test and the filled volumes.
    pub fn winding(&self) -> &WindingMesh {
        self.winding.get_or_init(|| WindingMesh::new(&self.mesh))
    }

    /// The centres of the object's filled voxels on an `n`^3 binvox grid (object frame)
    /// and one voxel's volume (m^3); one `n` per object (a protocol's).
    pub fn filled_voxels(&self, n: u32) -> Result<(&[Vec3], f64)> {
        let (m, centres, volume) = self.voxels.get_or_init(|| {
            let identity = |q: Vec3| q;
            let solid = Solid {
                surface: &self.surface,
                winding: self.winding(),
                watertight: self.watertight,
                to_local: &identity,
            };
            let (c, v) = filled_voxel_centres(&solid, &self.mesh.aabb(), n);
            (n, c, v)
        });
        if *m != n {
            return Err(Error::input(format!(
                "object `{}`: voxels at {m}^3 already made, {n}^3 asked",
                self.id
            )));
        }
        Ok((centres, *volume))
    }

    /// The surface with pseudo-normals, for the pseudo-normal inside test.
    pub fn oriented(&self) -> Result<&PseudoNormalMesh> {
        self.oriented
            .get_or_init(|| {
                PseudoNormalMesh::new(&self.mesh, &format!("object `{}`", self.id))
                    .map_err(|e| e.to_string())
            })
            .as_ref()
            .map_err(|e| Error::input(e.clone()))
    }

    /// The surface subdivided to edges <= pitch / 2 (object frame).
    pub fn shell_points(&self, pitch: f64) -> Result<&[Vec3]> {
        let (p, pts) = self.shell.get_or_init(|| {
            (
                pitch,
                subdivide_to_size(&self.mesh, pitch / 2.0)
                    .map_err(|e| format!("object `{}`: {e}", self.id)),
            )
        });
        assert_eq!(*p, pitch, "one surface pitch per run");
        pts.as_deref().map_err(|e| Error::input(e.clone()))
    }

    /// The enclosed volume when the mesh is watertight and outward-facing (m^3).
    pub fn closed_volume(&self) -> Option<f64> {
        let v = self.mesh.signed_volume();
        (self.watertight && v > 0.0).then_some(v)
    }

    /// The object as a rigid body from its (cached) convex decomposition. Built once:
    /// asking again with other decomposition parameters is a bug, and panics rather than
    /// hand back a body made with the first ones.
    pub fn body(
        &self,
        cache: &sim::DecompositionCache,
        params: &sim::DecompositionParams,
    ) -> Result<Arc<sim::ObjectBody>> {
        let (built_with, body) = self.body.get_or_init(|| {
            let body = cache
                .get_or_compute(&self.mesh.vertices, &self.mesh.faces, params)
                .map_err(|e| format!("object `{}`: convex decomposition failed: {e}", self.id))
                .and_then(|(decomp, _)| {
                    sim::ObjectBody::new(&decomp, self.vertex_mean, self.closed_volume())
                        .map(Arc::new)
                        .map_err(|e| format!("object `{}`: {e}", self.id))
                });
            (params.clone(), body)
        });
        assert_eq!(
            built_with, params,
            "object `{}`: one body per object, from one decomposition",
            self.id
        );
        body.clone().map_err(Error::input)
    }
}
