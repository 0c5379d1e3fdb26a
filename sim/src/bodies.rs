//! The two bodies of a drop test, built once and shared: the object (convex hulls, per
//! object) and the hand (a static concave triangle mesh, per grasp).

use parry3d::shape::TriMeshFlags;
use rapier3d::math::{Matrix, Pose, Vector};
use rapier3d::prelude::{MassProperties, SharedShape};

use crate::drop_test::Mass;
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
        Ok(Self {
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

    /// Mass, centre of mass (body frame) and inertia for a mass model: [`Mass::Fixed`] puts
    /// the centre of mass at the vertex mean, as the legacy code does, with the hulls'
    /// inertia about that point; [`Mass::Density`] uses the hulls' own centroid.
    pub(crate) fn mass_properties(&self, mass: &Mass) -> MassProperties {
        let (mut props, kg) = match *mass {
            Mass::Fixed { kg } => (self.at_vertex_mean, kg),
            Mass::Density { kg_per_m3 } => (
                self.at_centroid,
                kg_per_m3 * self.volume_hint.unwrap_or_else(|| self.hull_volume()),
            ),
        };
        props.set_mass(kg as f32, true);
        props
    }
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

/// The hand as a static, concave, oriented triangle mesh (infinite mass). Built once per
/// grasp and reused for each drop of that grasp.
#[derive(Clone)]
pub struct StaticHand {
    shape: SharedShape,
}

impl StaticHand {
    /// Builds the hand from its scene-frame mesh (metres). Faces must wind outward.
    pub fn new(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Result<Self, SimError> {
        let (points, faces) = mesh::to_parry("hand", vertices, faces)?;
        // ORIENTED gives the pseudo-normals; FIX_INTERNAL_EDGES then keeps each triangle's
        // contact normal within its outward cone. Without it, the triangles of a finger
        // sunk into the object push the hulls every which way, and with friction 9 any
        // such finger glued the object in place, even hanging under it alone.
        let flags = TriMeshFlags::ORIENTED | TriMeshFlags::FIX_INTERNAL_EDGES;
        let shape = SharedShape::trimesh_with_flags(points, faces, flags).map_err(|e| {
            SimError::InvalidMesh {
                what: "hand",
                reason: e.to_string(),
            }
        })?;
        Ok(Self { shape })
    }

    pub(crate) fn shape(&self) -> &SharedShape {
        &self.shape
    }
}
