//! Contact maps: how often each hand vertex touches the object across a method's grasps,
//! painted on the hand in its template (flat) pose, from the palm and the thumb side,
//! as in G-HOP's Fig. 9.

use anyhow::{bail, Result};
use harness::hand::HandMesh;
use image::{Rgb, RgbImage};

use super::{draw_text, Anchor};
use crate::hand_view::VIEWS;
use crate::load::Results;
use crate::raster::{render, tile, Colour, Shape};

/// Stops of the colour ramp (probability, colour), linear in between: light grey for
/// never in contact, through yellow and orange, to dark red for always (ColorBrewer's
/// YlOrRd, with grey at 0 so untouched skin reads as neutral).
const RAMP: [(f64, [u8; 3]); 5] = [
    (0.0, [225, 225, 225]),
    (0.25, [254, 217, 118]),
    (0.5, [253, 141, 60]),
    (0.75, [227, 26, 28]),
    (1.0, [128, 0, 38]),
];

/// The colour of a contact probability (clamped to [0, 1]; NaN is 0).
pub fn ramp(p: f64) -> [u8; 3] {
    let p = if p.is_nan() { 0.0 } else { p.clamp(0.0, 1.0) };
    for w in RAMP.windows(2) {
        let ((p0, c0), (p1, c1)) = (w[0], w[1]);
        if p <= p1 {
            let t = (p - p0) / (p1 - p0);
            return [0, 1, 2]
                .map(|k| (c0[k] as f64 + t * (c1[k] as f64 - c0[k] as f64)).round() as u8);
        }
    }
    RAMP[RAMP.len() - 1].1
}

/// Each vertex's colour by [`ramp`].
pub fn contact_colours(probability: &[f64]) -> Vec<[u8; 3]> {
    probability.iter().map(|&p| ramp(p)).collect()
}

/// Per-vertex contact probability of one method.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactProbability {
    /// Fraction of the grasps whose contact set holds the vertex.
    pub probability: Vec<f64>,
    /// Grasps counted: the method's ok grasps.
    pub n_grasps: usize,
}

/// The fraction of `method`'s ok grasps whose `contact_vertices` hold each of the hand's
/// `n_vertices` vertices (a vertex listed twice in one grasp counts once).
///
/// Errors, naming the folder, when the method has no ok grasp, when a grasp carries no
/// contact vertices (only the `strict` protocol keeps them), or when an index is not a
/// vertex of the hand.
pub fn contact_probability(
    results: &Results,
    method: &str,
    n_vertices: usize,
) -> Result<ContactProbability> {
    let dir = results.dir.display();
    let grasps: Vec<_> = results
        .grasps
        .iter()
        .filter(|r| r.is_ok() && r.method == method)
        .collect();
    if grasps.is_empty() {
        let mut methods: Vec<&str> = results.grasps.iter().map(|r| r.method.as_str()).collect();
        methods.sort_unstable();
        methods.dedup();
        bail!(
            "{dir}: method `{method}` has no scored grasp (methods: {})",
            methods.join(", ")
        );
    }
    let mut counts = vec![0usize; n_vertices];
    let mut seen = vec![usize::MAX; n_vertices];
    for (g, r) in grasps.iter().enumerate() {
        let Some(list) = r.figures.as_ref().and_then(|f| f.contact_vertices.as_ref()) else {
            bail!(
                "{dir}: grasp `{}` carries no contact map (protocol `{}`; only the `strict` protocol keeps contact_vertices)",
                r.id,
                results.protocol()
            );
        };
        for &v in list {
            let v = v as usize;
            if v >= n_vertices {
                bail!(
                    "{dir}: grasp `{}` lists contact vertex {v}, but the hand has {n_vertices} vertices (another hand model?)",
                    r.id
                );
            }
            if seen[v] != g {
                seen[v] = g;
                counts[v] += 1;
            }
        }
    }
    let n = grasps.len();
    Ok(ContactProbability {
        probability: counts.iter().map(|&c| c as f64 / n as f64).collect(),
        n_grasps: n,
    })
}

/// Side of each hand view, pixels.
const VIEW_SIZE: u32 = 320;
const TITLE_H: u32 = 30;
const BAR_STRIP_H: u32 = 64;

/// The contact map of `method` (see [`contact_probability`]) painted on `hand` (give it
/// in its template/flat pose, e.g. the open hand's `flat` pose), from the palm and from
/// the thumb side ([`crate::hand_view::VIEWS`]), with a title (method, n, protocol,
/// version) above and a colour bar (probability 0 to 1) below.
///
/// Write it with [`super::encode_image`] (PNG, or SVG embedding the PNG).
pub fn contact_map(results: &Results, method: &str, hand: &HandMesh) -> Result<RgbImage> {
    let cp = contact_probability(results, method, hand.vertices.len())?;
    let colours = contact_colours(&cp.probability);
    let views: Vec<RgbImage> = VIEWS
        .iter()
        .map(|view| {
            let shape = Shape {
                vertices: &hand.vertices,
                faces: &hand.closed_faces,
                colour: Colour::PerVertex(&colours),
            };
            render(&[shape], *view, VIEW_SIZE, VIEW_SIZE)
        })
        .collect();
    let body = tile(&views, views.len());
    let width = body.width();
    let height = TITLE_H + body.height() + BAR_STRIP_H;
    let mut out = RgbImage::from_pixel(width, height, Rgb([255, 255, 255]));
    image::imageops::replace(&mut out, &body, 0, TITLE_H as i64);

    let title = format!(
        "contact map · {method} (n={}) · {}",
        cp.n_grasps,
        super::provenance(std::slice::from_ref(results))
    );
    draw_text(
        &mut out,
        &title,
        (width as i32 / 2, 7),
        16,
        Anchor::TopCentre,
    );
    draw_text(&mut out, "palm", (8, TITLE_H as i32), 13, Anchor::TopLeft);
    draw_text(
        &mut out,
        "thumb side",
        ((width / 2 + 8) as i32, TITLE_H as i32),
        13,
        Anchor::TopLeft,
    );

    // Colour bar: probability 0 at the left end to 1 at the right, with ticks.
    let y0 = TITLE_H + body.height() + 6;
    let (x0, x1) = (width / 8, width - width / 8);
    let bar_h = 14;
    for x in x0..=x1 {
        let p = (x - x0) as f64 / (x1 - x0) as f64;
        for y in y0..y0 + bar_h {
            out.put_pixel(x, y, Rgb(ramp(p)));
        }
    }
    for k in 0..=4 {
        let x = x0 + (x1 - x0) * k / 4;
        for y in y0 + bar_h..y0 + bar_h + 4 {
            out.put_pixel(x, y, Rgb([0, 0, 0]));
        }
        let label = format!("{}", k as f64 / 4.0);
        draw_text(
            &mut out,
            &label,
            (x as i32, (y0 + bar_h + 5) as i32),
            12,
            Anchor::TopCentre,
        );
    }
    draw_text(
        &mut out,
        "contact probability (fraction of grasps touching the vertex)",
        (width as i32 / 2, (y0 + bar_h + 22) as i32),
        12,
        Anchor::TopCentre,
    );
    Ok(out)
}

/// The hand contact maps are painted on: the open right hand in its flat (template)
/// pose, whose vertex indices the open-hand results' `contact_vertices` use.
pub fn flat_open_hand() -> harness::Result<HandMesh> {
    let spec = harness::hand::poses::named("flat", "open", harness::hand::mano::Side::Right)
        .expect("the open hand has a flat pose");
    harness::hand::hand_model("open")?.build(&spec, &harness::hand::HandContext::default())
}
