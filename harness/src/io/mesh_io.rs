//! Reading OBJ, PLY and STL meshes, and writing OBJ.
//!
//! Counts read from a file are checked before anything is sized by them: a binary STL's
//! triangle count and a PLY header's element counts must fit in the bytes the file has
//! and be at most [`MAX_MESH_ELEMENTS`]; OBJ face indices must refer to vertices defined
//! above them. OBJ and ASCII files grow as they are read, so their memory follows the
//! file's size.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom, Write};
use std::path::Path;

use ply_rs_bw::ply::{DefaultElement, Property};

use crate::error::{Error, Result};
use crate::mesh::{Mesh, Vec3};

/// The most vertices or faces a binary STL or a PLY may declare (5 million): scanned
/// objects are decimated well below it before they are scored, and a wrong count in a
/// damaged header is refused before it sizes anything.
pub const MAX_MESH_ELEMENTS: u64 = 5_000_000;

/// The longest PLY header read (64 KiB); real headers are a few hundred bytes.
const MAX_PLY_HEADER: u64 = 64 << 10;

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
    let file = std::fs::File::open(path).map_err(|e| Error::file(path, e))?;
    let len = file.metadata().map_err(|e| Error::file(path, e))?.len();
    let mut mesh = read_mesh(BufReader::new(file), len, &ext, path)?;
    if scale != 1.0 {
        mesh = mesh.map_vertices(|v| v.map(|c| c * scale));
    }
    mesh.validate(&path.display().to_string())?;
    Ok(mesh)
}

/// Parses a mesh in format `ext` (`obj`, `ply` or `stl`, lower case) from `input`, which
/// holds `len` bytes; `path` names it in errors. The mesh is not validated.
pub fn read_mesh<R: BufRead + Seek>(input: R, len: u64, ext: &str, path: &Path) -> Result<Mesh> {
    match ext {
        "obj" => load_obj(input, path),
        "ply" => load_ply(input, len, path),
        "stl" => load_stl(input, len, path),
        _ => Err(Error::file(
            path,
            "unknown mesh format: use .obj, .ply or .stl",
        )),
    }
}

fn load_obj(mut input: impl BufRead + Seek, path: &Path) -> Result<Mesh> {
    check_obj_indices(&mut input, path)?;
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    // Materials are not used: `mtllib` files are not opened.
    let (models, _) =
        tobj::load_obj_buf(&mut input, &opts, |_| Err(tobj::LoadError::OpenFileFailed))
            .map_err(|e| Error::file(path, format!("cannot read OBJ: {e}")))?;
    let mut mesh = Mesh::default();
    for m in models {
        let base = mesh.vertices.len() as u32;
        mesh.vertices
            .extend(m.mesh.positions.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        // An index past the vertices stays past them: `Mesh::validate` names it.
        mesh.faces.extend(
            m.mesh
                .indices
                .chunks_exact(3)
                .map(|c| [0, 1, 2].map(|k| c[k].saturating_add(base))),
        );
    }
    Ok(mesh)
}

/// Refuses a face, line or point whose vertex, texture or normal index refers to none
/// defined above it (tobj's index arithmetic overflows on those), then rewinds.
fn check_obj_indices(input: &mut (impl BufRead + Seek), path: &Path) -> Result<()> {
    let mut counts = [0isize; 3]; // v, vt, vn so far
    let mut line = Vec::new();
    for number in 1.. {
        line.clear();
        let n = input
            .read_until(b'\n', &mut line)
            .map_err(|e| Error::file(path, format!("cannot read OBJ: {e}")))?;
        if n == 0 {
            break;
        }
        let text = String::from_utf8_lossy(&line);
        let mut words = text.split_whitespace();
        match words.next() {
            Some("v") => counts[0] += 1,
            Some("vt") => counts[1] += 1,
            Some("vn") => counts[2] += 1,
            Some("f" | "l" | "p") => {
                for corner in words {
                    for (k, index) in corner.split('/').enumerate().take(3) {
                        let Ok(i) = index.parse::<isize>() else {
                            continue; // empty (`1//2`) or unreadable: tobj refuses the latter
                        };
                        if i == 0 || i > counts[k] || i < -counts[k] {
                            let kind = ["vertex", "texture coordinate", "normal"][k];
                            return Err(Error::line(
                                path,
                                number,
                                format!(
                                    "`{corner}` refers to {kind} {i}, but {} are defined \
                                     above it: the file is damaged; export it again",
                                    counts[k]
                                ),
                            ));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    input
        .seek(SeekFrom::Start(0))
        .map_err(|e| Error::file(path, format!("cannot read OBJ: {e}")))?;
    Ok(())
}

/// An STL starting with `solid ` is ASCII (stl_io reads it, as it always did); any other
/// is binary, read here: stl_io's format probe reads the first line whole, which in a
/// binary file may be the whole file.
fn load_stl(mut input: impl BufRead + Seek, len: u64, path: &Path) -> Result<Mesh> {
    let bad = |e: std::io::Error| Error::file(path, format!("cannot read STL: {e}"));
    if !input.fill_buf().map_err(bad)?.starts_with(b"solid ") {
        return load_binary_stl(input, len, path);
    }
    let stl = stl_io::read_stl(&mut input).map_err(bad)?;
    Ok(Mesh {
        vertices: stl.vertices.iter().map(|v| v.0.map(|c| c as f64)).collect(),
        faces: stl
            .faces
            .iter()
            .map(|t| t.vertices.map(|i| i as u32))
            .collect(),
    })
}

/// A binary STL: an 80-byte header, a triangle count, 50 bytes per triangle (normal,
/// three corners, attribute). Corners with the same bits are one vertex, numbered in
/// order of first use, as stl_io numbers them.
fn load_binary_stl(mut input: impl Read, len: u64, path: &Path) -> Result<Mesh> {
    let bad = |e: std::io::Error| Error::file(path, format!("cannot read STL: {e}"));
    let mut head = [0u8; 84];
    input.read_exact(&mut head).map_err(bad)?;
    let n = u32::from_le_bytes([head[80], head[81], head[82], head[83]]) as u64;
    if n > MAX_MESH_ELEMENTS {
        return Err(Error::file(
            path,
            format!(
                "the binary STL declares {n} triangles, more than the limit of \
                 {MAX_MESH_ELEMENTS}: decimate the mesh (e.g. with MeshLab's quadric edge \
                 collapse) before scoring it"
            ),
        ));
    }
    if 84 + 50 * n > len {
        return Err(Error::file(
            path,
            format!(
                "the binary STL declares {n} triangles ({} bytes) but the file has {len} \
                 bytes: it is truncated or its header is damaged; export it again",
                84 + 50 * n
            ),
        ));
    }
    let mut mesh = Mesh::default();
    mesh.faces.reserve(n as usize);
    let mut index: HashMap<[u32; 3], u32> = HashMap::new();
    let mut record = [0u8; 50];
    for _ in 0..n {
        input.read_exact(&mut record).map_err(bad)?;
        let mut face = [0u32; 3];
        for (k, corner) in face.iter_mut().enumerate() {
            let at = 12 + 12 * k;
            let bits: [u32; 3] = [0, 1, 2].map(|c| {
                let b = &record[at + 4 * c..at + 4 * c + 4];
                u32::from_le_bytes([b[0], b[1], b[2], b[3]])
            });
            *corner = *index.entry(bits).or_insert_with(|| {
                mesh.vertices.push(bits.map(|b| f32::from_bits(b) as f64));
                mesh.vertices.len() as u32 - 1
            });
        }
        mesh.faces.push(face);
    }
    Ok(mesh)
}

/// Checks the element counts of a PLY header against the limit and the bytes after the
/// header (every element takes at least one), then rewinds.
fn check_ply_header(input: &mut (impl BufRead + Seek), len: u64, path: &Path) -> Result<()> {
    let mut header_len = 0u64;
    let mut counts = vec![];
    let mut line = Vec::new();
    loop {
        line.clear();
        let n = (&mut *input)
            .take(MAX_PLY_HEADER - header_len)
            .read_until(b'\n', &mut line)
            .map_err(|e| Error::file(path, format!("cannot read PLY: {e}")))?;
        header_len += n as u64;
        let text = String::from_utf8_lossy(&line);
        let words: Vec<&str> = text.split_whitespace().collect();
        match words.as_slice() {
            ["end_header"] => break,
            // An unreadable count is left to the PLY parser, which names it.
            ["element", name, count] => {
                if let Ok(count) = count.parse::<u64>() {
                    counts.push((name.to_string(), count));
                }
            }
            _ if n == 0 || header_len >= MAX_PLY_HEADER => {
                return Err(Error::file(
                    path,
                    format!(
                        "cannot read PLY: no `end_header` in its first {} KiB: is it a PLY file?",
                        MAX_PLY_HEADER >> 10
                    ),
                ))
            }
            _ => {}
        }
    }
    let body = len.saturating_sub(header_len);
    for (name, count) in counts {
        if count > MAX_MESH_ELEMENTS {
            return Err(Error::file(
                path,
                format!(
                    "the PLY header declares {count} `{name}` elements, more than the limit \
                     of {MAX_MESH_ELEMENTS}: decimate the mesh before scoring it"
                ),
            ));
        }
        if count > body {
            return Err(Error::file(
                path,
                format!(
                    "the PLY header declares {count} `{name}` elements but only {body} bytes \
                     follow it: the file is truncated or its header is damaged"
                ),
            ));
        }
    }
    input
        .seek(SeekFrom::Start(0))
        .map_err(|e| Error::file(path, format!("cannot read PLY: {e}")))?;
    Ok(())
}

fn load_ply(mut input: impl BufRead + Seek, len: u64, path: &Path) -> Result<Mesh> {
    check_ply_header(&mut input, len, path)?;
    let parser = ply_rs_bw::parser::Parser::<DefaultElement>::new();
    let ply = parser
        .read_ply(&mut input)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binary_stl_reads_as_stl_io_reads_it() {
        let corners = [
            [0.0f32, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        let mut bytes = vec![b'x'; 80];
        bytes.extend(4u32.to_le_bytes());
        for t in [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]] {
            bytes.extend([0u8; 12]);
            for i in t {
                bytes.extend(corners[i].iter().flat_map(|c| c.to_le_bytes()));
            }
            bytes.extend([0u8; 2]);
        }
        let ours = read_mesh(
            std::io::Cursor::new(&bytes),
            bytes.len() as u64,
            "stl",
            Path::new("t.stl"),
        )
        .unwrap();
        let theirs = stl_io::read_stl(&mut std::io::Cursor::new(&bytes)).unwrap();
        let vertices: Vec<Vec3> = theirs.vertices.iter().map(|v| v.0.map(f64::from)).collect();
        let faces: Vec<[u32; 3]> = theirs
            .faces
            .iter()
            .map(|f| f.vertices.map(|i| i as u32))
            .collect();
        assert_eq!((ours.vertices, ours.faces), (vertices, faces));
    }
}
