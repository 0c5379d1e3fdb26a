//! Checks and converts caller meshes (f64, any source) into parry's f32 buffers, at one
//! boundary, so that malformed input is an error instead of a panic deep inside parry.

use rapier3d::math::Vector;

use crate::SimError;

/// Validates a triangle mesh and converts its vertices to parry's `Vector`.
pub(crate) fn to_parry(
    what: &'static str,
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
) -> Result<(Vec<Vector>, Vec<[u32; 3]>), SimError> {
    if vertices.is_empty() || faces.is_empty() {
        return Err(SimError::EmptyMesh {
            what,
            vertices: vertices.len(),
            faces: faces.len(),
        });
    }
    if let Some(i) = vertices
        .iter()
        .position(|v| !v.iter().all(|c| c.is_finite()))
    {
        return Err(SimError::InvalidMesh {
            what,
            reason: format!("vertex {i} has a non-finite coordinate {:?}", vertices[i]),
        });
    }
    if let Some(i) = faces
        .iter()
        .position(|f| f.iter().any(|&k| k as usize >= vertices.len()))
    {
        return Err(SimError::InvalidMesh {
            what,
            reason: format!(
                "face {i} {:?} indexes past the {} vertices",
                faces[i],
                vertices.len()
            ),
        });
    }
    let points = vertices
        .iter()
        .map(|v| Vector::new(v[0] as f32, v[1] as f32, v[2] as f32))
        .collect();
    Ok((points, faces.to_vec()))
}

#[cfg_attr(not(feature = "mujoco"), allow(dead_code))]
/// A rapier point as f64 coordinates.
pub(crate) fn to_f64(p: Vector) -> [f64; 3] {
    [f64::from(p.x), f64::from(p.y), f64::from(p.z)]
}
