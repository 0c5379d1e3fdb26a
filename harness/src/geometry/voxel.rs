//! Voxel helpers: the surface sampling of the `grasptta` volume (trimesh's
//! `subdivide_to_size` followed by rounding to a grid anchored at multiples of the
//! pitch).

use crate::error::{Error, Result};
use crate::mesh::{add, norm, scale, sub, Mesh, Vec3};

/// trimesh gives up after this many rounds of subdivision.
const MAX_ROUNDS: u32 = 10;

/// The vertices of the mesh after trimesh's `subdivide_to_size` (trimesh 5.2): every
/// edge longer than `max_edge` is bisected at its midpoint, and each face is re-cut by
/// how many of its edges were split (one: a fan from the midpoint; two: the corner
/// triangle plus the rest cut along its shorter diagonal; three: the 1-to-4 split),
/// until no edge is too long. Whether an edge is split depends on its two ends only,
/// so faces evolve independently and are handled one at a time here; the point set is
/// trimesh's, bit for bit. Duplicates are left in; callers deduplicate after rounding.
pub fn subdivide_to_size(mesh: &Mesh, max_edge: f64) -> Result<Vec<Vec3>> {
    let mut out = mesh.vertices.clone();
    for f in 0..mesh.faces.len() {
        split(mesh.triangle(f), max_edge, 0, &mut out)?;
    }
    Ok(out)
}

fn split(t: [Vec3; 3], max_edge: f64, round: u32, out: &mut Vec<Vec3>) -> Result<()> {
    let long: [bool; 3] = [0, 1, 2].map(|k| norm(sub(t[k], t[(k + 1) % 3])) > max_edge);
    let count = long.iter().filter(|l| **l).count();
    if count == 0 {
        return Ok(());
    }
    if round >= MAX_ROUNDS {
        return Err(Error::input(format!(
            "a face still has an edge over {max_edge} m after {MAX_ROUNDS} subdivisions (is the mesh in metres? set the manifest's `scale`)"
        )));
    }
    let mid = |k: usize| scale(add(t[k], t[(k + 1) % 3]), 0.5);
    let children: Vec<[Vec3; 3]> = match count {
        1 => {
            let j = long.iter().position(|l| *l).unwrap();
            let (a, b, c, p) = (t[j], t[(j + 1) % 3], t[(j + 2) % 3], mid(j));
            out.push(p);
            vec![[a, p, c], [p, b, c]]
        }
        2 => {
            let j = (long.iter().position(|l| !*l).unwrap() + 1) % 3;
            let (a, b, c) = (t[j], t[(j + 1) % 3], t[(j + 2) % 3]);
            let (p, q) = (mid(j), mid((j + 1) % 3));
            out.extend([p, q]);
            let sq = |u: Vec3, v: Vec3| {
                let d = sub(u, v);
                d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
            };
            if sq(a, q) <= sq(p, c) {
                vec![[p, b, q], [a, p, q], [a, q, c]]
            } else {
                vec![[p, b, q], [a, p, c], [p, q, c]]
            }
        }
        _ => {
            let (m0, m1, m2) = (mid(0), mid(1), mid(2));
            out.extend([m0, m1, m2]);
            vec![[t[0], m0, m2], [m0, t[1], m1], [m2, m1, t[2]], [m0, m1, m2]]
        }
    };
    for child in children {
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
