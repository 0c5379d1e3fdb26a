//! A small software rasteriser for triangle meshes, for pictures of hands (and hand+object
//! thumbnails) in docs and reports. Plain CPU code with no GPU or system libraries, so it runs
//! anywhere the tests run, and deterministic, so the same input always gives the same PNG bytes.

use std::path::Path;

use image::{ImageError, ImageFormat, Rgb, RgbImage};

/// A point or direction; the same type as `harness::mesh::Vec3`, so meshes pass in unconverted.
pub type Vec3 = [f64; 3];

/// One mesh to draw: positions, triangle faces, and a colour per vertex (or one colour).
pub struct Shape<'a> {
    pub vertices: &'a [Vec3],
    pub faces: &'a [[u32; 3]],
    pub colour: Colour<'a>,
}

/// How a [`Shape`] is coloured. Per-vertex colours are interpolated across each face; a face
/// with a vertex that has no colour in the slice is skipped like one with a bad index.
pub enum Colour<'a> {
    Uniform([u8; 3]),
    PerVertex(&'a [[u8; 3]]),
}

/// An orthographic view: the camera looks along `forward`, with `up` pointing up on the image.
/// Neither needs to be unit length, and `up` need not be exactly perpendicular to `forward`.
#[derive(Clone, Copy, Debug)]
pub struct View {
    pub forward: Vec3,
    pub up: Vec3,
}

/// Fraction of the image's limiting dimension left blank on each side of the fitted shapes.
const MARGIN: f64 = 0.05;
/// Supersampling factor per axis (2x2 samples per output pixel) for anti-aliasing.
const SS: u32 = 2;
/// Ambient light, so faces turned away from the light stay readable.
const AMBIENT: f64 = 0.25;
/// White padding between tiles, in pixels.
const TILE_PADDING: u32 = 8;

/// Renders the shapes into a `width x height` RGB image with a white background; the view
/// is fitted to the shapes' combined bounds (with a margin of 5%), keeping aspect ratio.
///
/// The bounds are those of all finite vertices projected onto the image plane; the margin is 5%
/// of the image's size on each side in the limiting dimension, so the shapes span 90% of it.
/// Faces of zero projected area, with out-of-range indices or with non-finite vertices are
/// skipped; no input panics. A zero `forward` gives a blank (white) image.
pub fn render(shapes: &[Shape], view: View, width: u32, height: u32) -> RgbImage {
    let mut out = RgbImage::from_pixel(width, height, Rgb([255, 255, 255]));
    let Some(cam) = Camera::new(view) else {
        return out;
    };
    if width == 0 || height == 0 {
        return out;
    }
    let (sw, sh) = (width * SS, height * SS);
    let (w, h) = (sw as usize, sh as usize);

    // Fit: centre the projected bounds and scale the larger relative extent to 90% of the image.
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for s in shapes {
        for v in s.vertices {
            let p = cam.project(v);
            if p.iter().all(|c| c.is_finite()) {
                for k in 0..2 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
        }
    }
    if lo[0] > hi[0] {
        return out; // no finite vertex at all
    }
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let usable = 1.0 - 2.0 * MARGIN;
    let sx = if hi[0] > lo[0] {
        usable * sw as f64 / (hi[0] - lo[0])
    } else {
        f64::INFINITY
    };
    let sy = if hi[1] > lo[1] {
        usable * sh as f64 / (hi[1] - lo[1])
    } else {
        f64::INFINITY
    };
    let scale = match sx.min(sy) {
        s if s.is_finite() => s,
        _ => 1.0, // a single point: any scale works
    };
    let to_screen = |v: &Vec3| -> [f64; 3] {
        let p = cam.project(v);
        [
            sw as f64 / 2.0 + (p[0] - centre[0]) * scale,
            sh as f64 / 2.0 - (p[1] - centre[1]) * scale,
            p[2],
        ]
    };

    let mut depth = vec![f64::INFINITY; w * h];
    let mut colour = vec![[1.0f64; 3]; w * h];

    for shape in shapes {
        let screen: Vec<[f64; 3]> = shape.vertices.iter().map(to_screen).collect();
        for face in shape.faces {
            let idx = face.map(|i| i as usize);
            if idx.iter().any(|&i| i >= screen.len()) {
                continue;
            }
            let cols: [[f64; 3]; 3] = match shape.colour {
                Colour::Uniform(c) => [unit_rgb(c); 3],
                Colour::PerVertex(cs) => {
                    if idx.iter().any(|&i| i >= cs.len()) {
                        continue;
                    }
                    idx.map(|i| unit_rgb(cs[i]))
                }
            };
            let p = idx.map(|i| screen[i]);
            if p.iter().flatten().any(|c| !c.is_finite()) {
                continue;
            }
            let world = idx.map(|i| shape.vertices[i]);
            let n = cross(sub(world[1], world[0]), sub(world[2], world[0]));
            let Some(n) = normalize(n) else {
                continue;
            };
            let light = AMBIENT + (1.0 - AMBIENT) * dot(n, cam.light).abs();
            let cols = cols.map(|c| c.map(|x| x * light));
            raster_triangle(p, cols, w, h, &mut depth, &mut colour);
        }
    }

    // Box-filter the supersampled buffer down to the output size.
    for (x, y, px) in out.enumerate_pixels_mut() {
        let mut acc = [0.0f64; 3];
        for dy in 0..SS {
            for dx in 0..SS {
                let i = (y * SS + dy) as usize * w + (x * SS + dx) as usize;
                for k in 0..3 {
                    acc[k] += colour[i][k];
                }
            }
        }
        let n = (SS * SS) as f64;
        *px = Rgb(acc.map(|a| (a / n * 255.0).round().clamp(0.0, 255.0) as u8));
    }
    out
}

/// Lays images out left to right, in rows of `columns` images (a `columns` of 0 is taken as 1),
/// with 8 px of white padding between them. Every cell is as large as the largest image, and
/// smaller images are centred in theirs, so the grid stays regular.
pub fn tile(images: &[RgbImage], columns: usize) -> RgbImage {
    if images.is_empty() {
        return RgbImage::new(0, 0);
    }
    let cols = columns.clamp(1, images.len());
    let rows = images.len().div_ceil(cols);
    let cw = images.iter().map(|i| i.width()).max().unwrap_or(0);
    let ch = images.iter().map(|i| i.height()).max().unwrap_or(0);
    let span = |n: usize, cell: u32| n as u32 * cell + (n as u32 - 1) * TILE_PADDING;
    let mut out = RgbImage::from_pixel(span(cols, cw), span(rows, ch), Rgb([255, 255, 255]));
    for (k, img) in images.iter().enumerate() {
        let (c, r) = ((k % cols) as u32, (k / cols) as u32);
        let x0 = c * (cw + TILE_PADDING) + (cw - img.width()) / 2;
        let y0 = r * (ch + TILE_PADDING) + (ch - img.height()) / 2;
        for (x, y, px) in img.enumerate_pixels() {
            out.put_pixel(x0 + x, y0 + y, *px);
        }
    }
    out
}

/// Writes `img` as a PNG. Errors are `io::Error`s naming the path, so callers can just `?` them.
pub fn save_png(img: &RgbImage, path: &Path) -> std::io::Result<()> {
    img.save_with_format(path, ImageFormat::Png).map_err(|e| {
        let msg = format!("writing PNG {}: {e}", path.display());
        match e {
            ImageError::IoError(io) => std::io::Error::new(io.kind(), msg),
            _ => std::io::Error::other(msg),
        }
    })
}

/// The camera's orthonormal frame, plus the light direction (towards the light) in world space.
struct Camera {
    right: Vec3,
    up: Vec3,
    forward: Vec3,
    light: Vec3,
}

impl Camera {
    fn new(view: View) -> Option<Camera> {
        let forward = normalize(view.forward)?;
        // An `up` parallel to `forward` (or zero) still gets a picture: borrow another axis.
        let right = [view.up, [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
            .into_iter()
            .find_map(|u| {
                let r = cross(forward, u);
                let parallel = dot(r, r).sqrt() <= 1e-9 * dot(u, u).sqrt();
                if parallel {
                    None
                } else {
                    normalize(r)
                }
            })?;
        let up = cross(right, forward);
        // Headlight: from the camera, a little from above-left, so shapes read as solid.
        let light = normalize(add(
            scale(forward, -1.0),
            add(scale(up, 0.35), scale(right, -0.35)),
        ))?;
        Some(Camera {
            right,
            up,
            forward,
            light,
        })
    }

    /// Image-plane x (right), y (up) and depth (larger is farther) of a world point.
    fn project(&self, v: &Vec3) -> [f64; 3] {
        [dot(*v, self.right), dot(*v, self.up), dot(*v, self.forward)]
    }
}

/// Fills one screen-space triangle (x, y in supersampled pixels, z = depth) into the buffers.
fn raster_triangle(
    p: [[f64; 3]; 3],
    cols: [[f64; 3]; 3],
    w: usize,
    h: usize,
    depth: &mut [f64],
    colour: &mut [[f64; 3]],
) {
    // Edge i is opposite vertex i; its function is positive on vertex i's side for a
    // counter-clockwise (in y-down terms, area > 0) triangle.
    let edges = [(p[1], p[2]), (p[2], p[0]), (p[0], p[1])];
    let area = edge(p[1], p[2], [p[0][0], p[0][1]]);
    if area.is_nan() || area.abs() <= 1e-12 {
        return; // degenerate (or NaN) in screen space: invisible
    }
    let sign = area.signum();
    let min_x = p.iter().map(|q| q[0]).fold(f64::INFINITY, f64::min);
    let max_x = p.iter().map(|q| q[0]).fold(f64::NEG_INFINITY, f64::max);
    let min_y = p.iter().map(|q| q[1]).fold(f64::INFINITY, f64::min);
    let max_y = p.iter().map(|q| q[1]).fold(f64::NEG_INFINITY, f64::max);
    // Pixel centres at (i + 0.5, j + 0.5) inside the triangle's bounding box.
    let x0 = (min_x - 0.5).ceil().max(0.0) as usize;
    let y0 = (min_y - 0.5).ceil().max(0.0) as usize;
    let x1 = ((max_x - 0.5).floor().min(w as f64 - 1.0)).max(-1.0);
    let y1 = ((max_y - 0.5).floor().min(h as f64 - 1.0)).max(-1.0);
    if x1 < 0.0 || y1 < 0.0 {
        return;
    }
    let (x1, y1) = (x1 as usize, y1 as usize);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let c = [x as f64 + 0.5, y as f64 + 0.5];
            let wts = edges.map(|(a, b)| sign * edge(a, b, c));
            if wts.iter().any(|&e| e < 0.0) {
                continue;
            }
            let sum = wts[0] + wts[1] + wts[2];
            if sum <= 0.0 {
                continue;
            }
            let l = wts.map(|e| e / sum);
            let z = l[0] * p[0][2] + l[1] * p[1][2] + l[2] * p[2][2];
            let i = y * w + x;
            if z < depth[i] {
                depth[i] = z;
                colour[i] = [0, 1, 2].map(|k| {
                    (l[0] * cols[0][k] + l[1] * cols[1][k] + l[2] * cols[2][k]).clamp(0.0, 1.0)
                });
            }
        }
    }
}

/// Edge function of the directed edge a->b at point c (twice the signed area of a, b, c).
/// It is computed from the endpoints in a canonical order and negated when reversed, so the
/// two triangles sharing an edge get exactly opposite values: no cracks, no gaps.
fn edge(a: [f64; 3], b: [f64; 3], c: [f64; 2]) -> f64 {
    let (a2, b2) = ([a[0], a[1]], [b[0], b[1]]);
    if (a2[0], a2[1]) <= (b2[0], b2[1]) {
        edge_raw(a2, b2, c)
    } else {
        -edge_raw(b2, a2, c)
    }
}

fn edge_raw(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn unit_rgb(c: [u8; 3]) -> [f64; 3] {
    c.map(|x| x as f64 / 255.0)
}

fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn scale(a: Vec3, s: f64) -> Vec3 {
    a.map(|x| x * s)
}

fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The unit vector along `a`, or `None` for a zero or non-finite vector.
fn normalize(a: Vec3) -> Option<Vec3> {
    let len = dot(a, a).sqrt();
    (len > 0.0 && len.is_finite()).then(|| scale(a, 1.0 / len))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two triangles sharing a diagonal must leave no unfilled sample along it.
    #[test]
    fn shared_edge_has_no_cracks() {
        let v = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        // An awkward diagonal direction: a skewed quad.
        let v = v.map(|p| [p[0] * 1.37 + p[1] * 0.29, p[1] * 0.83 - p[0] * 0.11, 0.0]);
        let f = [[0, 1, 2], [0, 2, 3]];
        let cam = Camera::new(View {
            forward: [0.0, 0.0, -1.0],
            up: [0.0, 1.0, 0.0],
        })
        .unwrap();
        // Rasterise directly so no supersample mixing hides a crack.
        let (w, h) = (97usize, 83usize);
        let s = |q: Vec3| {
            let p = cam.project(&q);
            [10.0 + p[0] * 50.0, 70.0 - p[1] * 50.0, p[2]]
        };
        let mut depth = vec![f64::INFINITY; w * h];
        let mut colour = vec![[1.0; 3]; w * h];
        for face in f {
            let p = face.map(|i| s(v[i]));
            raster_triangle(p, [[0.0; 3]; 3], w, h, &mut depth, &mut colour);
        }
        // Every sample strictly inside the quad (by the two half-planes of the quad's outer
        // edges) must be filled.
        let q = v.map(s);
        let mut inside = 0;
        for y in 0..h {
            for x in 0..w {
                let c = [x as f64 + 0.5, y as f64 + 0.5];
                let e = [(0, 1), (1, 2), (2, 3), (3, 0)]
                    .map(|(a, b)| edge_raw([q[a][0], q[a][1]], [q[b][0], q[b][1]], c));
                if e.iter().all(|&x| x < -1e-9) || e.iter().all(|&x| x > 1e-9) {
                    inside += 1;
                    assert!(depth[y * w + x].is_finite(), "crack at ({x}, {y})");
                }
            }
        }
        assert!(inside > 1000);
    }

    #[test]
    fn edge_is_antisymmetric_exactly() {
        let a = [0.1234, 7.77, 0.0];
        let b = [9.87, 0.333, 0.0];
        for c in [[1.0, 2.0], [5.5, 3.25], [0.3, 0.7]] {
            assert_eq!(edge(a, b, c), -edge(b, a, c));
        }
    }
}
