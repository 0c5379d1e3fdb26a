//! Procedural meshes with known volumes: the `builtin:primitives` object set, and the
//! shapes the demo hands and the tests are made of. All closed, outward-oriented,
//! in metres.

use std::f64::consts::PI;

use crate::mesh::{Mesh, Vec3};

/// Icosahedron subdivided `subdivisions` times, projected to the sphere
/// (20 x 4^s faces: s = 4 gives 5120).
pub fn icosphere(radius: f64, subdivisions: u32) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<Vec3> = vec![
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let unit = |p: Vec3| {
        let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        p.map(|c| c / n)
    };
    v = v.into_iter().map(unit).collect();
    for _ in 0..subdivisions {
        let mut mids = std::collections::HashMap::new();
        let mut mid = |a: u32, b: u32, v: &mut Vec<Vec3>| {
            *mids.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let (p, q) = (v[a as usize], v[b as usize]);
                v.push(unit([
                    (p[0] + q[0]) / 2.0,
                    (p[1] + q[1]) / 2.0,
                    (p[2] + q[2]) / 2.0,
                ]));
                (v.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(f.len() * 4);
        for [a, b, c] in f {
            let (ab, bc, ca) = (mid(a, b, &mut v), mid(b, c, &mut v), mid(c, a, &mut v));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    oriented(Mesh::new(
        v.into_iter().map(|p| p.map(|c| c * radius)).collect(),
        f,
    ))
}

/// Axis-aligned box centred at the origin.
pub fn cuboid(extents: Vec3) -> Mesh {
    let h = extents.map(|e| e / 2.0);
    let v = (0..8)
        .map(|i| {
            [
                if i & 1 == 0 { -h[0] } else { h[0] },
                if i & 2 == 0 { -h[1] } else { h[1] },
                if i & 4 == 0 { -h[2] } else { h[2] },
            ]
        })
        .collect();
    let f = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    oriented(Mesh::new(v, f))
}

/// Axis-aligned box centred at the origin whose faces are grids of squares of side
/// at most `cell`: a slab-shaped hand with vertices all over its faces.
pub fn tessellated_box(extents: Vec3, cell: f64) -> Mesh {
    let n = extents.map(|e| ((e / cell).ceil() as i64).max(1));
    let mut index = std::collections::HashMap::new();
    let mut vertices = vec![];
    let mut id = |p: [i64; 3], vertices: &mut Vec<Vec3>| {
        *index.entry(p).or_insert_with(|| {
            vertices.push([0, 1, 2].map(|k| extents[k] * (p[k] as f64 / n[k] as f64 - 0.5)));
            (vertices.len() - 1) as u32
        })
    };
    let mut faces = vec![];
    // For each axis and side, a grid over the two other axes.
    for axis in 0..3 {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        for side in [0, n[axis]] {
            for i in 0..n[u] {
                for j in 0..n[v] {
                    let corner = |di: i64, dj: i64| {
                        let mut p = [0i64; 3];
                        p[axis] = side;
                        p[u] = i + di;
                        p[v] = j + dj;
                        p
                    };
                    let q = [corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)]
                        .map(|p| id(p, &mut vertices));
                    // Outward: counter-clockwise seen from outside on the far side.
                    if side == 0 {
                        faces.extend([[q[0], q[2], q[1]], [q[0], q[3], q[2]]]);
                    } else {
                        faces.extend([[q[0], q[1], q[2]], [q[0], q[2], q[3]]]);
                    }
                }
            }
        }
    }
    oriented(Mesh::new(vertices, faces))
}

/// Cylinder along z, centred at the origin.
pub fn cylinder(radius: f64, height: f64, segments: u32) -> Mesh {
    let z = height / 2.0;
    revolve(&[[0.0, -z], [radius, -z], [radius, z], [0.0, z]], segments)
}

/// Capsule along z, centred at the origin; `length` is the distance between the
/// centres of its two hemispheres. The straight part gets rings as close as those of
/// the caps, so that vertex-based metrics (contact, depth) see its whole side.
pub fn capsule(radius: f64, length: f64, segments: u32, rings: u32) -> Mesh {
    let mut profile = vec![];
    for i in 0..=rings {
        let a = -PI / 2.0 + (PI / 2.0) * i as f64 / rings as f64;
        profile.push([radius * a.cos(), -length / 2.0 + radius * a.sin()]);
    }
    let body = (length / (radius * PI / 2.0 / rings as f64)).ceil() as u32;
    for i in 1..body {
        profile.push([radius, -length / 2.0 + length * i as f64 / body as f64]);
    }
    for i in 0..=rings {
        let a = (PI / 2.0) * i as f64 / rings as f64;
        profile.push([radius * a.cos(), length / 2.0 + radius * a.sin()]);
    }
    profile[0][0] = 0.0;
    profile.last_mut().unwrap()[0] = 0.0;
    revolve(&profile, segments)
}

/// Torus around the z axis: tube of radius `minor` whose centre circle has radius `major`.
pub fn torus(major: f64, minor: f64, major_segments: u32, minor_segments: u32) -> Mesh {
    swept_tube(major, minor, 2.0 * PI, major_segments, minor_segments)
}

/// A mug: a cup (outer radius 4 cm, height 9 cm, walls 4 mm, floor 5 mm) standing on
/// the z = 0 plane, and a handle (a half-torus tube of radius 6 mm whose end discs stop
/// 1 mm short of the cup wall, so the two solids are disjoint and the volume is the
/// sum of the parts).
pub fn mug(segments: u32) -> Mesh {
    let (ro, ri, h, floor) = (MUG.outer_radius, MUG.inner_radius, MUG.height, MUG.floor);
    let mut cup = revolve(
        &[
            [0.0, 0.0],
            [ro, 0.0],
            [ro, h],
            [ri, h],
            [ri, floor],
            [0.0, floor],
        ],
        segments,
    );
    let handle = swept_tube(MUG.handle_radius, MUG.handle_tube, PI, segments / 2, 16);
    // The half-torus lies in the xy-plane for x >= 0 around the origin; stand it up in
    // the xz-plane, beside the cup at x = ro + gap.
    let handle = handle.map_vertices(|p| [ro + MUG.handle_gap + p[1], 0.0 + p[2], h / 2.0 + p[0]]);
    let base = cup.vertices.len() as u32;
    cup.vertices.extend(handle.vertices);
    cup.faces
        .extend(handle.faces.iter().map(|f| f.map(|i| i + base)));
    oriented(cup)
}

/// The mug's dimensions (m), for its analytic volume.
pub struct MugDims {
    /// Cup's outer radius.
    pub outer_radius: f64,
    /// Cavity's radius (the wall is the difference).
    pub inner_radius: f64,
    /// Cup's height, from the z = 0 plane.
    pub height: f64,
    /// Floor thickness under the cavity.
    pub floor: f64,
    /// Radius of the handle's centre circle.
    pub handle_radius: f64,
    /// Radius of the handle's tube.
    pub handle_tube: f64,
    /// Gap between the handle's end discs and the cup's wall, keeping the two solids disjoint.
    pub handle_gap: f64,
}

/// The dimensions [`mug`] is built with.
pub const MUG: MugDims = MugDims {
    outer_radius: 0.04,
    inner_radius: 0.036,
    height: 0.09,
    floor: 0.005,
    handle_radius: 0.028,
    handle_tube: 0.006,
    handle_gap: 0.001,
};

impl MugDims {
    /// Cup (outer cylinder minus the cavity) plus a half torus (Pappus: pi a^2 * pi R).
    pub fn volume(&self) -> f64 {
        let cup = PI * self.outer_radius.powi(2) * self.height
            - PI * self.inner_radius.powi(2) * (self.height - self.floor);
        cup + PI * self.handle_tube.powi(2) * PI * self.handle_radius
    }
}

/// Surface of revolution around z of a profile of (r, z) points; r = 0 at the ends
/// closes the surface at a pole.
pub fn revolve(profile: &[[f64; 2]], segments: u32) -> Mesh {
    let n = segments as usize;
    let mut vertices = vec![];
    let mut rings: Vec<Vec<u32>> = vec![];
    for &[r, z] in profile {
        if r == 0.0 {
            vertices.push([0.0, 0.0, z]);
            rings.push(vec![(vertices.len() - 1) as u32; n]);
        } else {
            let ring = (0..n)
                .map(|j| {
                    let a = 2.0 * PI * j as f64 / n as f64;
                    vertices.push([r * a.cos(), r * a.sin(), z]);
                    (vertices.len() - 1) as u32
                })
                .collect();
            rings.push(ring);
        }
    }
    let mut faces = vec![];
    for w in rings.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        for j in 0..n {
            let k = (j + 1) % n;
            if a[j] != a[k] {
                faces.push([a[j], a[k], b[j]]);
            }
            if b[j] != b[k] {
                faces.push([a[k], b[k], b[j]]);
            }
        }
    }
    oriented(Mesh::new(vertices, faces))
}

/// A tube of radius `minor` swept along a circle of radius `major` in the xy-plane over
/// `angle` radians from the +x axis; an open arc is closed by flat end discs.
fn swept_tube(major: f64, minor: f64, angle: f64, segments: u32, tube_segments: u32) -> Mesh {
    let full = (angle - 2.0 * PI).abs() < 1e-12;
    let n_rings = if full { segments } else { segments + 1 } as usize;
    let m = tube_segments as usize;
    let mut vertices = vec![];
    for i in 0..n_rings {
        let a = angle * i as f64 / segments as f64;
        let (s, c) = a.sin_cos();
        for j in 0..m {
            let b = 2.0 * PI * j as f64 / m as f64;
            let r = major + minor * b.cos();
            vertices.push([r * c, r * s, minor * b.sin()]);
        }
    }
    let idx = |i: usize, j: usize| ((i % n_rings) * m + j % m) as u32;
    let mut faces = vec![];
    for i in 0..segments as usize {
        for j in 0..m {
            faces.push([idx(i, j), idx(i + 1, j), idx(i, j + 1)]);
            faces.push([idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)]);
        }
    }
    if !full {
        for (i, a) in [(0usize, 0.0f64), (n_rings - 1, angle)] {
            let (s, c) = a.sin_cos();
            vertices.push([major * c, major * s, 0.0]);
            let centre = (vertices.len() - 1) as u32;
            for j in 0..m {
                let (p, q) = (idx(i, j), idx(i, j + 1));
                faces.push(if i == 0 {
                    [centre, p, q]
                } else {
                    [centre, q, p]
                });
            }
        }
    }
    oriented(Mesh::new(vertices, faces))
}

/// Flips every face when the mesh encloses negative volume.
fn oriented(mut m: Mesh) -> Mesh {
    if m.signed_volume() < 0.0 {
        for f in &mut m.faces {
            f.swap(1, 2);
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn volumes_approach_the_analytic_ones() {
        let r = 0.05;
        let s = icosphere(r, 4);
        assert_eq!(s.faces.len(), 5120);
        assert!(rel(s.signed_volume(), 4.0 / 3.0 * PI * r.powi(3)) < 0.005);
        assert!(rel(cuboid([0.1, 0.06, 0.04]).signed_volume(), 0.1 * 0.06 * 0.04) < 1e-12);
        assert!(
            rel(
                cylinder(0.03, 0.1, 128).signed_volume(),
                PI * 0.03f64.powi(2) * 0.1
            ) < 0.001
        );
        assert!(
            rel(
                torus(0.05, 0.02, 128, 64).signed_volume(),
                2.0 * PI * PI * 0.05 * 0.02f64.powi(2)
            ) < 0.005
        );
        let cap = capsule(0.01, 0.04, 64, 16);
        let want = PI * 0.01f64.powi(2) * 0.04 + 4.0 / 3.0 * PI * 0.01f64.powi(3);
        assert!(rel(cap.signed_volume(), want) < 0.005);
        assert!(rel(mug(128).signed_volume(), MUG.volume()) < 0.005);
    }

    #[test]
    fn primitives_are_watertight() {
        let slab = tessellated_box([0.02, 0.12, 0.12], 0.004);
        assert!(rel(slab.signed_volume(), 0.02 * 0.12 * 0.12) < 1e-12);
        for m in [
            slab,
            icosphere(0.05, 2),
            cuboid([0.1, 0.1, 0.1]),
            cylinder(0.03, 0.1, 32),
            torus(0.05, 0.02, 32, 16),
            capsule(0.01, 0.04, 16, 4),
            mug(64),
        ] {
            assert!(m.is_watertight());
            m.validate("primitive").unwrap();
        }
    }
}
