//! The demo's grasps: mesh hands made of capsule "fingers" placed around each object,
//! so that `graspbench demo` needs no files and no hand model. Four kinds, each a
//! method in the tables: `pinch` (two fingers squeezing 1.5 mm into opposite sides,
//! which should hold), `touch` (one finger 1 mm from one side: contact, no hold),
//! `deep` (two fingers 8 mm in), `miss` (two fingers 2 cm away).

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::io::write_obj;
use crate::mesh::{Mesh, Vec3};
use crate::objects::ObjectSet;
use crate::primitives::capsule;

const FINGER_RADIUS: f64 = 0.009;
const FINGER_LENGTH: f64 = 0.04;

/// (method, penetration of each finger in m (negative = gap), fingers on -x and +x)
const KINDS: &[(&str, f64, bool, bool)] = &[
    ("pinch", 0.0015, true, true),
    ("touch", -0.001, false, true),
    ("deep", 0.008, true, true),
    ("miss", -0.02, true, true),
];

/// Writes `dir/hands/*.obj` and `dir/grasps.jsonl` for every object of the set.
/// Fingers approach along x at the height of the object's centre, perpendicular to
/// the default gravity (+y), their axes along z.
pub fn write_demo_grasps(objects: &ObjectSet, dir: &Path) -> Result<PathBuf> {
    let hands = dir.join("hands");
    std::fs::create_dir_all(&hands).map_err(|e| Error::file(&hands, e))?;
    let path = dir.join("grasps.jsonl");
    let mut out = String::new();
    for spec in &objects.objects {
        let mesh = spec.load()?;
        let b = mesh.aabb();
        let centre: Vec3 = [0, 1, 2].map(|k| 0.5 * (b.min[k] + b.max[k]));
        let (x_lo, x_hi) = surface_extent_x(&mesh, centre);
        for &(method, depth, left, right) in KINDS {
            let mut hand = Mesh::default();
            let reach = FINGER_RADIUS - depth;
            if left {
                append(&mut hand, &finger([x_lo - reach, centre[1], centre[2]]));
            }
            if right {
                append(&mut hand, &finger([x_hi + reach, centre[1], centre[2]]));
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

/// Where the line through `c` along x enters and leaves the object: the smallest and
/// largest x at which it crosses a triangle (falls back to the bounding box).
fn surface_extent_x(mesh: &Mesh, c: Vec3) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for f in 0..mesh.faces.len() {
        let [a, b, d] = mesh.triangle(f);
        // Barycentric coordinates of (c.y, c.z) in the triangle's projection on yz.
        let det = (b[1] - a[1]) * (d[2] - a[2]) - (d[1] - a[1]) * (b[2] - a[2]);
        if det.abs() < 1e-15 {
            continue;
        }
        let u = ((c[1] - a[1]) * (d[2] - a[2]) - (d[1] - a[1]) * (c[2] - a[2])) / det;
        let v = ((b[1] - a[1]) * (c[2] - a[2]) - (c[1] - a[1]) * (b[2] - a[2])) / det;
        if u >= 0.0 && v >= 0.0 && u + v <= 1.0 {
            let x = a[0] + u * (b[0] - a[0]) + v * (d[0] - a[0]);
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    if lo > hi {
        let b = mesh.aabb();
        return (b.min[0], b.max[0]);
    }
    (lo, hi)
}
