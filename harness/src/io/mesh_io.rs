//! Reading OBJ, PLY and STL meshes, and writing OBJ.

use std::io::Write;
use std::path::Path;

use ply_rs_bw::ply::{DefaultElement, Property};

use crate::error::{Error, Result};
use crate::mesh::{Mesh, Vec3};

/// Loads a mesh by its extension (`.obj`, `.ply`, `.stl`), multiplying coordinates by
/// `scale`, and validates it.
pub fn load_mesh(path: &Path, scale: f64) -> Result<Mesh> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    if !path.exists() {
        return Err(Error::file(
            path,
            "mesh file not found (paths in a manifest are relative to the manifest)",
        ));
    }
    let mut mesh = match ext.as_str() {
        "obj" => load_obj(path)?,
        "ply" => load_ply(path)?,
        "stl" => load_stl(path)?,
        _ => {
            return Err(Error::file(
                path,
                "unknown mesh format: use .obj, .ply or .stl",
            ))
        }
    };
    if scale != 1.0 {
        mesh = mesh.map_vertices(|v| v.map(|c| c * scale));
    }
    mesh.validate(&path.display().to_string())?;
    Ok(mesh)
}

fn load_obj(path: &Path) -> Result<Mesh> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj(path, &opts)
        .map_err(|e| Error::file(path, format!("cannot read OBJ: {e}")))?;
    let mut mesh = Mesh::default();
    for m in models {
        let base = mesh.vertices.len() as u32;
        mesh.vertices
            .extend(m.mesh.positions.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        mesh.faces.extend(
            m.mesh
                .indices
                .chunks_exact(3)
                .map(|c| [c[0] + base, c[1] + base, c[2] + base]),
        );
    }
    Ok(mesh)
}

fn load_stl(path: &Path) -> Result<Mesh> {
    let mut f = std::fs::File::open(path).map_err(|e| Error::file(path, e))?;
    let stl =
        stl_io::read_stl(&mut f).map_err(|e| Error::file(path, format!("cannot read STL: {e}")))?;
    Ok(Mesh {
        vertices: stl.vertices.iter().map(|v| v.0.map(|c| c as f64)).collect(),
        faces: stl
            .faces
            .iter()
            .map(|t| t.vertices.map(|i| i as u32))
            .collect(),
    })
}

fn load_ply(path: &Path) -> Result<Mesh> {
    let mut f =
        std::io::BufReader::new(std::fs::File::open(path).map_err(|e| Error::file(path, e))?);
    let parser = ply_rs_bw::parser::Parser::<DefaultElement>::new();
    let ply = parser
        .read_ply(&mut f)
        .map_err(|e| Error::file(path, format!("cannot read PLY: {e}")))?;
    let scalar = |p: Option<&Property>| -> Option<f64> {
        match p? {
            Property::Float(v) => Some(*v as f64),
            Property::Double(v) => Some(*v),
            _ => None,
        }
    };
    let mut mesh = Mesh::default();
    for (i, v) in ply.payload.get("vertex").into_iter().flatten().enumerate() {
        let p: Option<Vec3> = (|| {
            Some([
                scalar(v.get("x"))?,
                scalar(v.get("y"))?,
                scalar(v.get("z"))?,
            ])
        })();
        mesh.vertices
            .push(p.ok_or_else(|| Error::file(path, format!("vertex {i} lacks float x, y, z")))?);
    }
    for (i, face) in ply.payload.get("face").into_iter().flatten().enumerate() {
        let list = face
            .get("vertex_indices")
            .or_else(|| face.get("vertex_index"));
        let idx: Vec<u32> = match list {
            Some(Property::ListInt(l)) => l.iter().map(|&x| x as u32).collect(),
            Some(Property::ListUInt(l)) => l.clone(),
            Some(Property::ListUShort(l)) => l.iter().map(|&x| x as u32).collect(),
            Some(Property::ListShort(l)) => l.iter().map(|&x| x as u32).collect(),
            Some(Property::ListUChar(l)) => l.iter().map(|&x| x as u32).collect(),
            _ => {
                return Err(Error::file(
                    path,
                    format!("face {i} has no vertex_indices list"),
                ))
            }
        };
        if idx.len() < 3 {
            return Err(Error::file(
                path,
                format!("face {i} has fewer than 3 vertices"),
            ));
        }
        // Fan-triangulate polygons.
        for k in 1..idx.len() - 1 {
            mesh.faces.push([idx[0], idx[k], idx[k + 1]]);
        }
    }
    Ok(mesh)
}

/// Writes `mesh` as OBJ with round-trip exact coordinates.
pub fn write_obj(mesh: &Mesh, path: &Path) -> Result<()> {
    let mut out = String::with_capacity(mesh.vertices.len() * 40 + mesh.faces.len() * 20);
    for v in &mesh.vertices {
        out.push_str(&format!("v {} {} {}\n", v[0], v[1], v[2]));
    }
    for f in &mesh.faces {
        out.push_str(&format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1));
    }
    let mut file = std::fs::File::create(path).map_err(|e| Error::file(path, e))?;
    file.write_all(out.as_bytes())
        .map_err(|e| Error::file(path, e))
}
