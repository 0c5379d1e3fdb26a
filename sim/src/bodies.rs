//! The two bodies of a drop test, built once and shared: the object (convex hulls, per
//! object) and the hand (a static concave triangle mesh, per grasp).

use parry3d::shape::TriMeshFlags;
use rapier3d::math::{Matrix, Pose, Vector};
use rapier3d::prelude::{MassProperties, RigidBodyBuilder, SharedShape};
use serde::{Deserialize, Serialize};

use crate::drop_test::{Inertia, Mass};
use crate::{mesh, Decomposition, SimError};

/// The object as a rigid body's shape and mass distribution. Its frame is the object mesh's
/// frame moved to the mean of the mesh's vertices (pybullet's base frame in the legacy
/// code), which also keeps the f32 geometry well conditioned far from the scene origin.
/// Cheap to share across grasps and threads: the shape is reference counted.
#[derive(Clone)]
pub struct ObjectBody {
    shape: SharedShape,
    vertex_mean: [f64; 3],
    hull_count: usize,
    /// Hulls at unit density, inertia about their own centroid.
    at_centroid: MassProperties,
    /// Hulls at unit density, inertia about the vertex mean (the body frame's origin).
    at_vertex_mean: MassProperties,
    volume_hint: Option<f64>,
    /// The hulls' bounding box in the body frame (min, max).
    aabb: (Vector, Vector),
}

impl ObjectBody {
    /// Builds the body from the decomposition of the object mesh whose vertex mean is
    /// `vertex_mean` (mesh coordinates). `volume_hint` is the mesh's own enclosed volume,
    /// when known: with [`Mass::Density`] the mass is density x that volume, since the hulls
    /// overlap and over-fill concavities; without it the hulls' summed volume is used.
    pub fn new(
        decomp: &Decomposition,
        vertex_mean: [f64; 3],
        volume_hint: Option<f64>,
    ) -> Result<Self, SimError> {
        if !vertex_mean.iter().all(|c| c.is_finite()) {
            return Err(SimError::InvalidInput(format!(
                "the object's vertex mean {vertex_mean:?} is not finite"
            )));
        }
        if let Some(v) = volume_hint.filter(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(SimError::InvalidInput(format!(
                "the object's volume hint {v} m^3 is not a positive number"
            )));
        }
        let to_local = |p: &[f32; 3]| {
            let c = |i: usize| (f64::from(p[i]) - vertex_mean[i]) as f32;
            Vector::new(c(0), c(1), c(2))
        };
        let parts: Vec<(Pose, SharedShape)> = decomp
            .hulls
            .iter()
            .filter_map(|hull| {
                let points: Vec<Vector> = hull.iter().map(to_local).collect();
                SharedShape::convex_hull(&points).map(|s| (Pose::IDENTITY, s))
            })
            .collect();
        let no_hull = SimError::InvalidInput(
            "the decomposition has no hull with a volume; decompose the object again".into(),
        );
        if parts.is_empty() {
            return Err(no_hull);
        }
        let hull_count = parts.len();
        let shape = SharedShape::compound(parts);
        let at_centroid = shape.mass_properties(1.0);
        if !at_centroid.mass().is_finite() || at_centroid.mass() <= 0.0 {
            return Err(no_hull);
        }
        let at_vertex_mean = shifted_to_origin(&at_centroid);
        let b = shape.compute_local_aabb();
        Ok(Self {
            aabb: (b.mins, b.maxs),
            shape,
            vertex_mean,
            hull_count,
            at_centroid,
            at_vertex_mean,
            volume_hint,
        })
    }

    /// The mean of the object mesh's vertices (mesh coordinates): the body frame's origin.
    pub fn vertex_mean(&self) -> [f64; 3] {
        self.vertex_mean
    }

    /// The number of convex hulls that make up the body.
    pub fn hull_count(&self) -> usize {
        self.hull_count
    }

    /// The hulls' summed volume (m^3); overlaps count twice.
    pub fn hull_volume(&self) -> f64 {
        f64::from(self.at_centroid.mass())
    }

    /// The hulls' volume centroid, in mesh coordinates.
    pub fn hull_centroid(&self) -> [f64; 3] {
        let c = self.at_centroid.local_com;
        [0, 1, 2].map(|i| self.vertex_mean[i] + f64::from(c[i]))
    }

    pub(crate) fn shape(&self) -> &SharedShape {
        &self.shape
    }

    #[cfg_attr(not(feature = "mujoco"), allow(dead_code))]
    /// Each hull's vertices in the body frame: what another engine builds the body from.
    pub(crate) fn hull_points(&self) -> Vec<Vec<[f64; 3]>> {
        let compound = self.shape.as_compound().expect("the object is a compound");
        compound
            .shapes()
            .iter()
            .filter_map(|(_, s)| s.as_convex_polyhedron())
            .map(|hull| {
                hull.points()
                    .iter()
                    .map(|p| crate::mesh::to_f64(*p))
                    .collect()
            })
            .collect()
    }

    /// The eight corners of the hulls' bounding box in the body frame (origin at the
    /// vertex mean).
    pub(crate) fn local_corners(&self) -> [Vector; 8] {
        let (lo, hi) = self.aabb;
        std::array::from_fn(|k| {
            let pick = |bit: u32, a: f32, b: f32| if k & (1 << bit) == 0 { a } else { b };
            Vector::new(
                pick(0, lo.x, hi.x),
                pick(1, lo.y, hi.y),
                pick(2, lo.z, hi.z),
            )
        })
    }

    /// The mass (kg) a mass model gives this object: density times the mesh's own volume
    /// when known, the hulls' otherwise.
    pub fn mass_kg(&self, mass: &Mass) -> f64 {
        match *mass {
            Mass::Fixed { kg } => kg,
            Mass::Density { kg_per_m3 } => {
                kg_per_m3 * self.volume_hint.unwrap_or_else(|| self.hull_volume())
            }
        }
    }

    /// Mass, centre of mass (body frame) and inertia for a mass model: [`Mass::Fixed`] puts
    /// the centre of mass at the vertex mean, as the legacy code does, with the hulls'
    /// inertia about that point; [`Mass::Density`] uses the hulls' own centroid.
    /// [`Inertia::BoundingBox`] replaces the inertia by that of the hulls' bounding box,
    /// about the centre of mass, as bullet's `btCompoundShape::calculateLocalInertia`.
    pub(crate) fn mass_properties(&self, mass: &Mass, inertia: Inertia) -> MassProperties {
        let kg = self.mass_kg(mass);
        let mut props = match *mass {
            Mass::Fixed { .. } => self.at_vertex_mean,
            Mass::Density { .. } => self.at_centroid,
        };
        props.set_mass(kg as f32, true);
        if inertia == Inertia::BoundingBox {
            let l = self.aabb.1 - self.aabb.0;
            let m = kg as f32 / 12.0;
            let diag = Vector::new(
                m * (l.y * l.y + l.z * l.z),
                m * (l.x * l.x + l.z * l.z),
                m * (l.x * l.x + l.y * l.y),
            );
            props = MassProperties::new(props.local_com, kg as f32, diag);
        }
        props
    }
}

/// A dynamic body at `pose` whose motion nothing but contacts and forces alters: no
/// sleeping, no damping (bullet's defaults have none either); its colliders weigh
/// nothing, so its mass is exactly `props`.
pub(crate) fn free_body(pose: Pose, props: MassProperties) -> RigidBodyBuilder {
    RigidBodyBuilder::dynamic()
        .pose(pose)
        .additional_mass_properties(props)
        .can_sleep(false)
        .linear_damping(0.0)
        .angular_damping(0.0)
}

/// The same mass with its inertia moved to the frame origin (parallel axis theorem).
fn shifted_to_origin(props: &MassProperties) -> MassProperties {
    let d = -props.local_com;
    let outer = Matrix::from_cols(d * d.x, d * d.y, d * d.z);
    let shift = (Matrix::from_diagonal(Vector::splat(d.length_squared())) - outer) * props.mass();
    MassProperties::with_inertia_matrix(
        Vector::ZERO,
        props.mass(),
        props.reconstruct_inertia_matrix() + shift,
    )
}

/// How the hand's triangles push: outward only, or either way.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HandSides {
    /// Oriented (pseudo-normals) with internal edges fixed: each triangle's contact
    /// normal stays within its outward cone. Without it, the triangles of a finger sunk
    /// into the object push the hulls every which way, and with friction 9 any such
    /// finger glued the object in place, even hanging under it alone.
    Outward,
    /// Plain triangles that push along whichever side the object is on, as bullet's
    /// concave `GEOM_FORCE_CONCAVE_TRIMESH` mesh does.
    TwoSided,
}

/// The hand as a static, concave triangle mesh (infinite mass). Built once per grasp and
/// reused for each drop of that grasp.
#[derive(Clone)]
pub struct StaticHand {
    shape: SharedShape,
    aabb: (Vector, Vector),
}

impl StaticHand {
    /// Builds the hand from its scene-frame mesh (metres), pushing outward (faces must
    /// wind outward).
    pub fn new(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Result<Self, SimError> {
        Self::with_sides(vertices, faces, HandSides::Outward)
    }

    /// Builds the hand with the given kind of triangles.
    pub fn with_sides(
        vertices: &[[f64; 3]],
        faces: &[[u32; 3]],
        sides: HandSides,
    ) -> Result<Self, SimError> {
        let (points, faces) = mesh::to_parry("hand", vertices, faces)?;
        let flags = match sides {
            HandSides::Outward => TriMeshFlags::ORIENTED | TriMeshFlags::FIX_INTERNAL_EDGES,
            HandSides::TwoSided => TriMeshFlags::empty(),
        };
        let shape = SharedShape::trimesh_with_flags(points, faces, flags).map_err(|e| {
            SimError::InvalidMesh {
                what: "hand",
                reason: e.to_string(),
            }
        })?;
        let b = shape.compute_local_aabb();
        Ok(Self {
            shape,
            aabb: (b.mins, b.maxs),
        })
    }

    /// Whether any triangle of the hand touches the box (scene frame, conservative:
    /// triangles' boxes).
    pub(crate) fn may_touch(&self, mins: Vector, maxs: Vector) -> bool {
        if self.aabb.0.cmpgt(maxs).any() || self.aabb.1.cmplt(mins).any() {
            return false;
        }
        let query = parry3d::bounding_volume::Aabb::new(mins, maxs);
        let mesh = self.trimesh();
        // Bound to a local: the iterator borrows `query` until it is dropped.
        let hit = mesh.bvh().intersect_aabb(&query).next().is_some();
        hit
    }

    pub(crate) fn shape(&self) -> &SharedShape {
        &self.shape
    }

    /// The hand's triangle mesh (scene frame).
    pub(crate) fn trimesh(&self) -> &parry3d::shape::TriMesh {
        self.shape
            .as_trimesh()
            .expect("the hand is a triangle mesh")
    }

    #[cfg_attr(not(feature = "mujoco"), allow(dead_code))]
    /// The triangles (scene frame) and whether they push outward only
    /// ([`HandSides::Outward`]): what another engine builds the hand from.
    pub(crate) fn triangles(&self) -> (Vec<[f64; 3]>, &[[u32; 3]], HandSides) {
        let mesh = self
            .shape
            .as_trimesh()
            .expect("the hand is a triangle mesh");
        let vertices = mesh
            .vertices()
            .iter()
            .map(|p| crate::mesh::to_f64(*p))
            .collect();
        let sides = if mesh.flags().contains(TriMeshFlags::ORIENTED) {
            HandSides::Outward
        } else {
            HandSides::TwoSided
        };
        (vertices, mesh.indices(), sides)
    }
}
