//! An articulated hand: a palm fixed in the world and finger links on ball joints, each
//! joint position-controlled with a capped torque. The caller (the harness) describes the
//! links from its hand model; this module only checks the description and turns it into
//! rapier shapes. It knows nothing of grasps.

use parry3d::shape::TriMeshFlags;
use rapier3d::math::{Matrix, Pose, Rotation, Vector};
use rapier3d::prelude::SharedShape;

use crate::SimError;

/// Radius (m) of the capsule that replaces a link whose points span no volume: about a
/// thin finger's half-width, so that the link still touches what the finger would.
pub const FALLBACK_CAPSULE_RADIUS_M: f64 = 6e-3;

/// One rigid link, described at the grasp pose in the scene frame (metres).
#[derive(Clone, Debug, PartialEq)]
pub struct LinkSpec {
    /// A name for messages ("palm", "index1", ...).
    pub name: String,
    /// The parent link's index; `None` for the palm, the root, which must come first and
    /// be the only root. Parents come before their children.
    pub parent: Option<usize>,
    /// The points whose convex hull is the link's collision shape.
    pub points: Vec<[f64; 3]>,
    /// The palm only: triangles over `points` (outward), which then are its shape in place
    /// of their hull. A fixed link may be concave; a moving one may not (rapier has no
    /// dynamic concave meshes to speak of).
    pub faces: Vec<[u32; 3]>,
    /// From the joint to the bone's far end: the axis of the capsule that replaces a hull
    /// with no volume.
    pub bone: [[f64; 3]; 2],
    /// The joint to the parent (`None` for the palm).
    pub joint: Option<JointSpec>,
}

/// A ball joint with three motorised axes, or a hinge about the first.
#[derive(Clone, Debug, PartialEq)]
pub struct JointSpec {
    /// The joint centre.
    pub origin: [f64; 3],
    /// Three orthonormal axes (a right-handed frame), in the order the other fields use.
    /// The harness passes flexion, spread (abduction), twist.
    pub axes: [[f64; 3]; 3],
    /// Per axis, the range (rad) the joint may turn to, relative to the grasp pose: each
    /// must contain 0.
    pub limits: [[f64; 2]; 3],
    /// Per axis, the target the motor is ramped to (rad, relative to the grasp pose).
    pub squeeze: [f64; 3],
    /// Per axis, the largest torque the motor applies (N m); 0 makes the joint limp.
    pub max_torque: [f64; 3],
    /// A hinge turns about the first axis only (the others are locked, their fields
    /// unused): fewer degrees of freedom make the articulated body's dynamics cheaper.
    pub hinge: bool,
}

/// A built link: its shape in its body frame and the body frame in the scene.
#[derive(Clone)]
pub(crate) struct Link {
    pub(crate) parent: Option<usize>,
    /// The body frame at the grasp pose: the joint frame (the palm: its points' centroid).
    pub(crate) frame: Pose,
    pub(crate) shape: SharedShape,
    pub(crate) joint: Option<JointSpec>,
}

/// The hand, checked and built once per grasp and reused for every direction.
#[derive(Clone)]
pub struct ArticulatedHand {
    pub(crate) links: Vec<Link>,
    names: Vec<String>,
    fallbacks: Vec<usize>,
}

impl ArticulatedHand {
    /// Checks the description and builds each link's convex hull (a capsule along the bone
    /// where the points span no volume; see [`ArticulatedHand::fallback_links`]).
    pub fn new(specs: &[LinkSpec]) -> Result<Self, SimError> {
        let bad = |what: String| Err(SimError::InvalidInput(what));
        if specs.is_empty() || specs[0].parent.is_some() || specs[0].joint.is_some() {
            return bad(
                "an articulated hand needs a root link (the palm, no parent, no joint) first"
                    .into(),
            );
        }
        let mut links = Vec::with_capacity(specs.len());
        let mut fallbacks = Vec::new();
        for (i, s) in specs.iter().enumerate() {
            let finite = |p: &[f64; 3]| p.iter().all(|c| (*c as f32).is_finite());
            if !s.points.iter().chain(&s.bone).all(finite) {
                return bad(format!("link `{}` has a non-finite point", s.name));
            }
            match (i, s.parent, &s.joint) {
                (0, _, _) => {}
                (_, Some(p), Some(j)) if p < i => check_joint(&s.name, j)?,
                _ => {
                    return bad(format!(
                        "link `{}` needs an earlier parent and a joint",
                        s.name
                    ))
                }
            }
            let frame = match &s.joint {
                Some(j) => joint_frame(j),
                None => Pose::from_translation(centroid(&s.points)),
            };
            let inverse = frame.inverse();
            let local: Vec<Vector> = s.points.iter().map(|p| inverse * to_vec(p)).collect();
            if i > 0 && !s.faces.is_empty() {
                return bad(format!(
                    "link `{}` moves: it cannot be a triangle mesh",
                    s.name
                ));
            }
            let surface = (!s.faces.is_empty())
                .then(|| {
                    let (_, faces) = crate::mesh::to_parry("palm", &s.points, &s.faces)?;
                    let flags = TriMeshFlags::ORIENTED | TriMeshFlags::FIX_INTERNAL_EDGES;
                    SharedShape::trimesh_with_flags(local.clone(), faces, flags).map_err(|e| {
                        SimError::InvalidMesh {
                            what: "palm",
                            reason: e.to_string(),
                        }
                    })
                })
                .transpose()?;
            let shape = match surface.or_else(|| hull_with_volume(&local)) {
                Some(shape) => shape,
                None => {
                    fallbacks.push(i);
                    let (a, b) = (inverse * to_vec(&s.bone[0]), inverse * to_vec(&s.bone[1]));
                    SharedShape::capsule(a, b, FALLBACK_CAPSULE_RADIUS_M as f32)
                }
            };
            links.push(Link {
                parent: s.parent,
                frame,
                shape,
                joint: s.joint.clone(),
            });
        }
        Ok(Self {
            links,
            names: specs.iter().map(|s| s.name.clone()).collect(),
            fallbacks,
        })
    }

    /// The links whose points spanned no volume and became a capsule of radius
    /// [`FALLBACK_CAPSULE_RADIUS_M`] along their bone, by name.
    pub fn fallback_links(&self) -> Vec<&str> {
        self.fallbacks
            .iter()
            .map(|&i| self.names[i].as_str())
            .collect()
    }

    /// The number of links, palm included.
    pub fn len(&self) -> usize {
        self.links.len()
    }

    /// Never true: a hand has at least its palm.
    pub fn is_empty(&self) -> bool {
        self.links.is_empty()
    }
}

fn check_joint(name: &str, j: &JointSpec) -> Result<(), SimError> {
    let bad = |what: String| Err(SimError::InvalidInput(format!("joint of `{name}`: {what}")));
    let values = j
        .origin
        .iter()
        .chain(j.axes.iter().flatten())
        .chain(j.limits.iter().flatten())
        .chain(&j.squeeze)
        .chain(&j.max_torque);
    if !values.into_iter().all(|c| (*c as f32).is_finite()) {
        return bad("a value is not finite".into());
    }
    let m = axes_matrix(&j.axes);
    let orthonormal = (m.transpose() * m - Matrix::IDENTITY)
        .to_cols_array()
        .iter()
        .all(|e| e.abs() < 1e-4);
    if !(orthonormal && m.determinant() > 0.0) {
        return bad(format!(
            "axes {:?} are not a right-handed orthonormal frame",
            j.axes
        ));
    }
    if let Some(l) = j.limits.iter().find(|l| !(l[0] <= 0.0 && 0.0 <= l[1])) {
        return bad(format!(
            "range {l:?} rad does not contain the grasp pose (0)"
        ));
    }
    if j.max_torque.iter().any(|t| *t < 0.0) {
        return bad(format!(
            "torque caps {:?} N m must not be negative",
            j.max_torque
        ));
    }
    Ok(())
}

fn axes_matrix(axes: &[[f64; 3]; 3]) -> Matrix {
    Matrix::from_cols(to_vec(&axes[0]), to_vec(&axes[1]), to_vec(&axes[2]))
}

/// The joint's frame: its origin, its axes as the frame's x, y, z.
pub(crate) fn joint_frame(j: &JointSpec) -> Pose {
    Pose::from_parts(
        to_vec(&j.origin),
        Rotation::from_mat3(&axes_matrix(&j.axes)).normalize(),
    )
}

/// A link's hull keeps at most this many vertices (farthest-point sampling, as the
/// object's hulls are capped): support-point queries, the narrow phase's inner loop, scan
/// every vertex.
pub const LINK_HULL_VERTICES: usize = 32;

/// The convex hull of the points when it encloses a volume worth simulating.
fn hull_with_volume(points: &[Vector]) -> Option<SharedShape> {
    if points.len() < 4 {
        return None;
    }
    let full = SharedShape::convex_hull(points)?;
    let vertices = full.as_convex_polyhedron()?.points().to_vec();
    let kept: Vec<Vector> = crate::decomposition::limit_vertices(&vertices, LINK_HULL_VERTICES)
        .iter()
        .map(|p| Vector::from_array(*p))
        .collect();
    let shape = SharedShape::convex_hull(&kept)?;
    // Thinner than 0.1 mm^3 per mm of extent is a sheet, not a finger segment.
    (shape.mass_properties(1.0).mass() > 1e-10).then_some(shape)
}

fn centroid(points: &[[f64; 3]]) -> Vector {
    let n = points.len().max(1) as f64;
    let s = points
        .iter()
        .fold([0.0; 3], |s, p| [s[0] + p[0], s[1] + p[1], s[2] + p[2]]);
    to_vec(&s.map(|c| c / n))
}

pub(crate) fn to_vec(p: &[f64; 3]) -> Vector {
    Vector::new(p[0] as f32, p[1] as f32, p[2] as f32)
}
