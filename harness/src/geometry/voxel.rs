//! Voxel helpers: the surface sampling of the `grasptta` volume (trimesh's
//! `subdivide_to_size` followed by rounding to a grid anchored at multiples of the
//! pitch).

use crate::error::{Error, Result};
use crate::mesh::{add, norm, scale, sub, Mesh, Vec3};

/// trimesh gives up after this many rounds of subdivision.
const MAX_ROUNDS: u32 = 10;

/// The vertices of the mesh after every face has been split in four (edge midpoints)
/// until none of its edges is longer than `max_edge`, as trimesh does: a face whose
/// edges are all short enough is kept, the others are split and examined again.
/// Duplicates are left in; callers deduplicate after rounding.
pub fn subdivide_to_size(mesh: &Mesh, max_edge: f64) -> Result<Vec<Vec3>> {
    let mut out = Vec::with_capacity(mesh.vertices.len() * 4);
    for f in 0..mesh.faces.len() {
        split(mesh.triangle(f), max_edge, 0, &mut out)?;
    }
    Ok(out)
}

fn split(t: [Vec3; 3], max_edge: f64, round: u32, out: &mut Vec<Vec3>) -> Result<()> {
    let long = (0..3).any(|k| norm(sub(t[(k + 1) % 3], t[k])) > max_edge);
    if !long {
        out.extend_from_slice(&t);
        return Ok(());
    }
    if round >= MAX_ROUNDS {
        return Err(Error::input(format!(
            "a face still has an edge over {max_edge} m after {MAX_ROUNDS} subdivisions (is the mesh in metres? set the manifest's `scale`)"
        )));
    }
    let mid = |a: Vec3, b: Vec3| scale(add(a, b), 0.5);
    let (a, b, c) = (t[0], t[1], t[2]);
    let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
    for child in [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]] {
        split(child, max_edge, round + 1, out)?;
    }
    Ok(())
}

/// Grid index of a point: `round(p / pitch)` with numpy's rounding (half to even).
pub fn grid_index(p: Vec3, pitch: f64) -> [i64; 3] {
    p.map(|c| (c / pitch).round_ties_even() as i64)
}

/// Unique grid indices of `points`, sorted (deterministic order).
pub fn unique_indices(points: impl Iterator<Item = Vec3>, pitch: f64) -> Vec<[i64; 3]> {
    let mut idx: Vec<[i64; 3]> = points.map(|p| grid_index(p, pitch)).collect();
    idx.sort_unstable();
    idx.dedup();
    idx
}
