//! Triangle meshes in metres, f64, as every metric reads them.

use std::collections::HashMap;

use sha2::{Digest, Sha256};

use crate::error::{Error, Result};
use crate::fsutil::hex;

/// A point or vector in metres.
pub type Vec3 = [f64; 3];

/// An indexed triangle mesh. Faces are counter-clockwise seen from outside when the
/// mesh is oriented; nothing here assumes it is.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions (m).
    pub vertices: Vec<Vec3>,
    /// Triangles as indices into `vertices`.
    pub faces: Vec<[u32; 3]>,
}

/// Axis-aligned bounding box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Smallest coordinate on each axis (m).
    pub min: Vec3,
    /// Largest coordinate on each axis (m).
    pub max: Vec3,
}

impl Aabb {
    /// The smallest box holding `points`; inverted (min +inf, max -inf) when there are none.
    pub fn of_points<'a>(points: impl IntoIterator<Item = &'a Vec3>) -> Aabb {
        let mut b = Aabb {
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
        };
        for p in points {
            b.min = [0, 1, 2].map(|k| b.min[k].min(p[k]));
            b.max = [0, 1, 2].map(|k| b.max[k].max(p[k]));
        }
        b
    }

    /// The overlap of two boxes, `None` when they are disjoint.
    pub fn intersection(&self, other: &Aabb) -> Option<Aabb> {
        let mut b = *self;
        for k in 0..3 {
            b.min[k] = b.min[k].max(other.min[k]);
            b.max[k] = b.max[k].min(other.max[k]);
            if b.min[k] > b.max[k] {
                return None;
            }
        }
        Some(b)
    }

    /// The box grown by `margin` (m) on every side.
    pub fn expanded(&self, margin: f64) -> Aabb {
        Aabb {
            min: self.min.map(|v| v - margin),
            max: self.max.map(|v| v + margin),
        }
    }

    /// Whether `p` is in the box, faces included.
    pub fn contains(&self, p: &Vec3) -> bool {
        (0..3).all(|k| p[k] >= self.min[k] && p[k] <= self.max[k])
    }
}

impl Mesh {
    /// A mesh of these vertices and faces, unchecked (see [`Mesh::validate`]).
    pub fn new(vertices: Vec<Vec3>, faces: Vec<[u32; 3]>) -> Mesh {
        Mesh { vertices, faces }
    }

    /// Checks what every metric relies on: faces present, indices in range, finite
    /// coordinates, and some area. `what` names the mesh in the message.
    pub fn validate(&self, what: &str) -> Result<()> {
        if self.vertices.is_empty() || self.faces.is_empty() {
            return Err(Error::mesh(
                what,
                "the mesh is empty (no vertices or no faces): is the file an OBJ, PLY or STL mesh with faces?",
            ));
        }
        if let Some(i) = self
            .vertices
            .iter()
            .position(|v| v.iter().any(|c| !c.is_finite()))
        {
            return Err(Error::mesh(
                what,
                format!("vertex {i} has a NaN or infinite coordinate"),
            ));
        }
        let n = self.vertices.len() as u32;
        if let Some(f) = self.faces.iter().position(|f| f.iter().any(|&i| i >= n)) {
            return Err(Error::mesh(
                what,
                format!("face {f} refers to a vertex beyond the {n} the mesh has"),
            ));
        }
        if self.area() <= 1e-12 {
            return Err(Error::mesh(
                what,
                "the mesh is degenerate (zero surface area)",
            ));
        }
        Ok(())
    }

    /// The three corners of face `f`.
    pub fn triangle(&self, f: usize) -> [Vec3; 3] {
        let [a, b, c] = self.faces[f];
        [
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        ]
    }

    /// The bounding box of the vertices.
    pub fn aabb(&self) -> Aabb {
        Aabb::of_points(&self.vertices)
    }

    /// Area of each face (m^2).
    pub fn face_areas(&self) -> Vec<f64> {
        (0..self.faces.len())
            .map(|f| {
                let [a, b, c] = self.triangle(f);
                0.5 * norm(cross(sub(b, a), sub(c, a)))
            })
            .collect()
    }

    /// Total surface area (m^2).
    pub fn area(&self) -> f64 {
        self.face_areas().iter().sum()
    }

    /// Signed volume by the divergence theorem (m^3); the enclosed volume for a closed,
    /// outward-oriented mesh.
    pub fn signed_volume(&self) -> f64 {
        (0..self.faces.len())
            .map(|f| {
                let [a, b, c] = self.triangle(f);
                dot(a, cross(b, c)) / 6.0
            })
            .sum()
    }

    /// The mean of the vertices (not the volume centroid): the legacy drop's centre of mass.
    pub fn vertex_mean(&self) -> Vec3 {
        let n = self.vertices.len() as f64;
        let s = self.vertices.iter().fold([0.0; 3], |acc, v| add(acc, *v));
        s.map(|c| c / n)
    }

    /// Watertight = every edge is shared by exactly two faces that traverse it in
    /// opposite directions (closed, manifold, consistently oriented). Vertices are
    /// compared by position so that split seams (duplicated vertices) still count.
    pub fn is_watertight(&self) -> bool {
        let mut canon: HashMap<[u64; 3], u32> = HashMap::new();
        let ids: Vec<u32> = self
            .vertices
            .iter()
            .map(|v| {
                let key = v.map(|c| (c + 0.0).to_bits());
                let next = canon.len() as u32;
                *canon.entry(key).or_insert(next)
            })
            .collect();
        let mut directed: HashMap<(u32, u32), i32> = HashMap::new();
        for f in &self.faces {
            let v = f.map(|i| ids[i as usize]);
            for k in 0..3 {
                let (a, b) = (v[k], v[(k + 1) % 3]);
                if a == b {
                    return false;
                }
                *directed.entry((a, b)).or_insert(0) += 1;
            }
        }
        directed
            .iter()
            .all(|(&(a, b), &n)| n == 1 && directed.get(&(b, a)) == Some(&1))
    }

    /// The mesh with every vertex mapped by `f`.
    pub fn map_vertices(&self, f: impl Fn(&Vec3) -> Vec3) -> Mesh {
        Mesh {
            vertices: self.vertices.iter().map(f).collect(),
            faces: self.faces.clone(),
        }
    }

    /// A content hash of the exact geometry, used as a cache key.
    pub fn content_hash(&self) -> String {
        let mut h = Sha256::new();
        h.update((self.vertices.len() as u64).to_le_bytes());
        for v in &self.vertices {
            for c in v {
                h.update(c.to_le_bytes());
            }
        }
        for f in &self.faces {
            for i in f {
                h.update(i.to_le_bytes());
            }
        }
        hex(&h.finalize())
    }
}

/// `a - b`.
#[inline]
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
/// `a + b`.
#[inline]
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
/// `a` times `s`.
#[inline]
pub fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
/// Dot product.
#[inline]
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
/// Cross product `a x b`.
#[inline]
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
/// Euclidean length.
#[inline]
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}
