//! The demo's grasps: mesh hands made of capsule "fingers" placed around each object,
//! so that `graspbench demo` needs no files and no hand model. Five kinds, each a
//! method in the tables: `cage` (four fingers squeezing 1.5 mm into the object from
//! +-x and +-y), `pinch` (two of them, +-x), `deep` (two fingers 8 mm in), `touch` (one
//! finger 1 mm from one side: contact, no hold), `miss` (two fingers 2 cm away). A
//! pinch holds against the legacy test's one gravity direction but not against
//! gravity along its own axis, which `strict` also tries.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::io::write_obj;
use crate::mesh::{Mesh, Vec3};
use crate::objects::ObjectSet;
use crate::primitives::capsule;

const FINGER_RADIUS: f64 = 0.009;
const FINGER_LENGTH: f64 = 0.04;

/// A finger's approach: along this axis (0 = x, 1 = y), from the negative or positive side.
type Approach = (usize, bool);
const PAIR_X: &[Approach] = &[(0, false), (0, true)];

/// (method, penetration of each finger in m (negative = gap), fingers)
const KINDS: &[(&str, f64, &[Approach])] = &[
    (
        "cage",
        0.0015,
        &[(0, false), (0, true), (1, false), (1, true)],
    ),
    ("pinch", 0.0015, PAIR_X),
    ("deep", 0.008, PAIR_X),
    ("touch", -0.001, &[(0, true)]),
    ("miss", -0.02, PAIR_X),
];

/// Writes `dir/hands/*.obj` and `dir/grasps.jsonl` for every object of the set.
/// Fingers approach along lines through the centre of the object's bounding box, their
/// axes along z.
pub fn write_demo_grasps(objects: &ObjectSet, dir: &Path) -> Result<PathBuf> {
    let hands = dir.join("hands");
    std::fs::create_dir_all(&hands).map_err(|e| Error::file(&hands, e))?;
    let path = dir.join("grasps.jsonl");
    let mut out = String::new();
    for spec in &objects.objects {
        let mesh = spec.load()?;
        let b = mesh.aabb();
        let centre: Vec3 = [0, 1, 2].map(|k| 0.5 * (b.min[k] + b.max[k]));
        let extent = [
            surface_extent(&mesh, centre, 0),
            surface_extent(&mesh, centre, 1),
        ];
        for &(method, depth, fingers) in KINDS {
            let mut hand = Mesh::default();
            let reach = FINGER_RADIUS - depth;
            for &(axis, positive) in fingers {
                let mut at = centre;
                let (lo, hi) = extent[axis];
                at[axis] = if positive { hi + reach } else { lo - reach };
                append(&mut hand, &finger(at));
            }
            let stem = format!("{}_{method}", spec.id.replace('/', "_"));
            write_obj(&hand, &hands.join(format!("{stem}.obj")))?;
            let rec = serde_json::json!({
                "schema": crate::grasp::GRASP_SCHEMA,
                "id": format!("{}/{method}", spec.id),
                "object": spec.id,
                "method": method,
                "hand": {"model": "mesh", "path": format!("hands/{stem}.obj")},
            });
            out.push_str(&rec.to_string());
            out.push('\n');
        }
    }
    let mut f = std::fs::File::create(&path).map_err(|e| Error::file(&path, e))?;
    f.write_all(out.as_bytes())
        .map_err(|e| Error::file(&path, e))?;
    Ok(path)
}

fn finger(at: Vec3) -> Mesh {
    capsule(FINGER_RADIUS, FINGER_LENGTH, 24, 6)
        .map_vertices(|p| [p[0] + at[0], p[1] + at[1], p[2] + at[2]])
}

fn append(into: &mut Mesh, part: &Mesh) {
    let base = into.vertices.len() as u32;
    into.vertices.extend_from_slice(&part.vertices);
    into.faces
        .extend(part.faces.iter().map(|f| f.map(|i| i + base)));
}

/// Where the line through `c` along `axis` (x or y) enters and leaves the object: the
/// smallest and largest coordinate at which it crosses a triangle (falls back to the
/// bounding box).
fn surface_extent(mesh: &Mesh, c: Vec3, axis: usize) -> (f64, f64) {
    // The two other coordinates, in an order that keeps the determinant's sign meaningful.
    let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for f in 0..mesh.faces.len() {
        let [a, b, d] = mesh.triangle(f);
        // Barycentric coordinates of (c.u, c.v) in the triangle's projection.
        let det = (b[u] - a[u]) * (d[v] - a[v]) - (d[u] - a[u]) * (b[v] - a[v]);
        if det.abs() < 1e-15 {
            continue;
        }
        let s = ((c[u] - a[u]) * (d[v] - a[v]) - (d[u] - a[u]) * (c[v] - a[v])) / det;
        let t = ((b[u] - a[u]) * (c[v] - a[v]) - (c[u] - a[u]) * (b[v] - a[v])) / det;
        if s >= 0.0 && t >= 0.0 && s + t <= 1.0 {
            let x = a[axis] + s * (b[axis] - a[axis]) + t * (d[axis] - a[axis]);
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    if lo > hi {
        let b = mesh.aabb();
        return (b.min[axis], b.max[axis]);
    }
    (lo, hi)
}
