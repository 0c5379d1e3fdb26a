//! Convex decomposition of an object mesh with parry's VHACD.
//!
//! A dynamic body needs convex pieces: rapier (like bullet) cannot collide two concave
//! triangle meshes robustly, and the hand is already the concave one.

use parry3d::transformation::vhacd::{VHACDParameters, VHACD};
use parry3d::transformation::voxelization::FillMode;
use rapier3d::math::Vector;
use serde::{Deserialize, Serialize};

use crate::{mesh, SimError};

/// Parameters of parry's VHACD. All of them are part of the cache key, since each one
/// changes the hulls.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct DecompositionParams {
    /// Voxels along the longest side of the mesh's bounding box.
    pub resolution: u32,
    /// Largest concavity (volume deviation, relative to the first hull) a part may keep.
    pub concavity: f32,
    /// Largest number of hulls.
    pub max_hulls: u32,
    /// Bias toward cutting along symmetry planes.
    pub alpha: f32,
    /// Bias toward cutting along revolution axes.
    pub beta: f32,
    /// Granularity of the search for the best cutting plane.
    pub plane_downsampling: u32,
    /// Precision of the hulls computed during the plane search.
    pub convex_hull_downsampling: u32,
    /// Approximate the hulls during the plane search (faster, slightly different cuts).
    pub convex_hull_approximation: bool,
    /// Most vertices a hull keeps (the legacy code's V-HACD `maxNumVerticesPerCH`, 64).
    /// Collision cost grows with it: parry's exact hulls otherwise keep hundreds.
    pub max_hull_vertices: u32,
    /// What each part's hull is built from.
    #[serde(default)]
    pub hulls: HullSource,
}

/// What a part's convex hull is built from.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum HullSource {
    /// The mesh's triangles clipped to the part: hulls that hug the surface.
    #[default]
    Exact,
    /// The corners of the part's surface voxels, as V-HACD 2 (pybullet's `vhacd`)
    /// builds them: each hull covers its voxels, so the body is up to one voxel larger
    /// than the mesh.
    Voxels,
}

impl Default for DecompositionParams {
    /// parry's own defaults: resolution 64, concavity 0.01, up to 1024 hulls, alpha = beta
    /// = 0.05, down-sampling 4 / 4, approximate hulls during the search; at most 64
    /// vertices a hull, as the legacy code asks of V-HACD. The voxel fill is always
    /// parry's default flood fill without cavity detection.
    fn default() -> Self {
        let p = VHACDParameters::default();
        Self {
            resolution: p.resolution,
            concavity: p.concavity,
            max_hulls: p.max_convex_hulls,
            alpha: p.alpha,
            beta: p.beta,
            plane_downsampling: p.plane_downsampling,
            convex_hull_downsampling: p.convex_hull_downsampling,
            convex_hull_approximation: p.convex_hull_approximation,
            max_hull_vertices: 64,
            hulls: HullSource::Exact,
        }
    }
}

impl DecompositionParams {
    fn to_parry(&self) -> VHACDParameters {
        VHACDParameters {
            resolution: self.resolution,
            concavity: self.concavity,
            max_convex_hulls: self.max_hulls,
            alpha: self.alpha,
            beta: self.beta,
            plane_downsampling: self.plane_downsampling,
            convex_hull_downsampling: self.convex_hull_downsampling,
            convex_hull_approximation: self.convex_hull_approximation,
            fill_mode: FillMode::default(),
        }
    }
}

/// Convex pieces of an object, in the object mesh's own coordinates (metres): each hull
/// is the vertex list of a convex polyhedron.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Decomposition {
    /// The hulls' vertices.
    pub hulls: Vec<Vec<[f32; 3]>>,
}

/// Decomposes a triangle mesh into convex hulls, built as `params.hulls` says.
/// Deterministic: the same mesh and parameters give the same hulls, bit for bit.
pub fn decompose(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
    params: &DecompositionParams,
) -> Result<Decomposition, SimError> {
    let (points, indices) = mesh::to_parry("object", vertices, faces)?;
    let vhacd = VHACD::decompose(&params.to_parry(), &points, &indices, true);
    // A part whose points are (nearly) coplanar has no volume to collide with or weigh.
    let size = bounding_box_diagonal(&points);
    let parts = match params.hulls {
        HullSource::Exact => vhacd.compute_exact_convex_hulls(&points, &indices),
        HullSource::Voxels => vhacd.compute_convex_hulls(1),
    };
    let hulls: Vec<Vec<[f32; 3]>> = parts
        .into_iter()
        .filter(|(hull, triangles)| volume(hull, triangles) > 1e-9 * size.powi(3))
        .map(|(hull, _)| limit_vertices(&hull, params.max_hull_vertices as usize))
        .collect();
    if hulls.is_empty() {
        return Err(SimError::NoHull {
            resolution: params.resolution,
        });
    }
    Ok(Decomposition { hulls })
}

/// At most `max` of the hull's vertices, chosen by farthest-point sampling (first the
/// vertex farthest from the centroid, then each time the one farthest from those
/// chosen; ties to the lower index), so the extremes survive. The body is the hull of
/// what is kept, slightly inside the original hull.
/// The decomposition with each hull cut to at most `max` vertices, as [`decompose`]
/// cuts them.
pub(crate) fn cap_hull_vertices(decomp: &Decomposition, max: u32) -> Decomposition {
    Decomposition {
        hulls: decomp
            .hulls
            .iter()
            .map(|h| {
                let points: Vec<Vector> = h.iter().map(|p| Vector::from_array(*p)).collect();
                limit_vertices(&points, max as usize)
            })
            .collect(),
    }
}

pub(crate) fn limit_vertices(hull: &[Vector], max: usize) -> Vec<[f32; 3]> {
    if hull.len() <= max.max(4) {
        return hull.iter().map(|p| p.to_array()).collect();
    }
    let centroid = hull.iter().fold(Vector::ZERO, |a, p| a + *p) / hull.len() as f32;
    let mut nearest: Vec<f32> = hull
        .iter()
        .map(|p| (*p - centroid).length_squared())
        .collect();
    let mut kept = Vec::with_capacity(max);
    for _ in 0..max.max(4) {
        let (i, _) = nearest
            .iter()
            .enumerate()
            .fold((0, f32::NEG_INFINITY), |best, (i, d)| {
                if *d > best.1 {
                    (i, *d)
                } else {
                    best
                }
            });
        kept.push(hull[i].to_array());
        let chosen = hull[i];
        for (d, p) in nearest.iter_mut().zip(hull) {
            *d = d.min((*p - chosen).length_squared());
        }
    }
    kept
}

fn bounding_box_diagonal(points: &[Vector]) -> f64 {
    let (lo, hi) = points.iter().fold(
        (
            Vector::splat(f32::INFINITY),
            Vector::splat(f32::NEG_INFINITY),
        ),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    f64::from((hi - lo).length())
}

/// The volume enclosed by a closed, consistently wound triangle mesh.
fn volume(points: &[Vector], triangles: &[[u32; 3]]) -> f64 {
    let p = |i: u32| points[i as usize].as_dvec3();
    let six_v: f64 = triangles
        .iter()
        .map(|&[a, b, c]| p(a).dot(p(b).cross(p(c))))
        .sum();
    six_v.abs() / 6.0
}
