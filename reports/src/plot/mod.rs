//! Plots of results folders: per-method distributions of a figure (box plots), a
//! histogram of the drop test's displacement, per-vertex contact maps on the hand, and
//! thumbnails of the best and worst grasps by a column.
//!
//! Every function here is pure: it reads [`Results`] (and, for thumbnails, the grasp
//! records and objects the run used) and returns bytes or an image; nothing prints and
//! nothing reads the clock, so the same inputs give the same bytes. Charts are drawn with
//! `plotters` on its pure-Rust backends (bitmap for PNG, SVG), text with the bundled
//! DejaVu Sans (the `dejavu` crate) through `ab_glyph`, so no system font library is
//! needed.

mod contact;
mod thumbs;

pub use boxplot::{box_stats, distribution, groups, quantile_sorted, BoxStats, Group};
pub use contact::{
    contact_colours, contact_map, contact_probability, flat_open_hand, ramp, ContactProbability,
};
pub use histogram::{
    displacement_bin, displacement_counts, displacement_histogram, DISPLACEMENT_BINS_CM,
};
pub use loss::loss_curve;
pub use thumbs::{rank, thumbnails, Ranked, ThumbnailOptions, THUMBNAIL_VIEW};

use std::io::Cursor;
use std::ops::Range;
use std::path::Path;
use std::sync::Once;

use anyhow::{anyhow, bail, Context, Result};
use harness::figures::{by_key, FIGURES};
use image::{ImageFormat, RgbImage};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::load::Results;

/// An output format for a chart.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Png,
    Svg,
}

impl Format {
    /// The format named by a file's extension (`.png` or `.svg`, any case).
    pub fn from_path(path: &Path) -> Result<Format> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref()
        {
            Some("png") => Ok(Format::Png),
            Some("svg") => Ok(Format::Svg),
            _ => bail!(
                "{}: cannot tell the plot format from the extension: use .png or .svg",
                path.display()
            ),
        }
    }

    pub fn extension(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }
}

/// The font family every chart uses; registered with the bundled DejaVu Sans.
const FONT: &str = "sans-serif";

/// Registers the bundled font with plotters (once per process).
pub(crate) fn ensure_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bundled bytes are a valid TrueType font; a failure here is a build defect.
        if plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_err()
        {
            panic!("the bundled DejaVu Sans font could not be parsed");
        }
    });
}

/// Distinct series colours (Tableau 10), in order of the sorted series labels.
pub const PALETTE: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

fn palette(i: usize) -> RGBColor {
    let [r, g, b] = PALETTE[i % PALETTE.len()];
    RGBColor(r, g, b)
}

fn set_prefixes(sets: &[Results]) -> Vec<Option<String>> {
    // A protocol by its name, or by name and version where two versions of it meet:
    // their grasps are never pooled.
    let versions_differ = sets.iter().any(|a| {
        sets.iter()
            .any(|b| a.protocol() == b.protocol() && a.protocol_version() != b.protocol_version())
    });
    let keys: Vec<(String, String)> = sets
        .iter()
        .map(|s| {
            (
                s.summary.inputs.object_set().to_string(),
                if versions_differ {
                    s.protocol_label()
                } else {
                    s.protocol().to_string()
                },
            )
        })
        .collect();
    let first = keys.first();
    let sets_differ = keys.iter().any(|k| Some(&k.0) != first.map(|f| &f.0));
    let protocols_differ = keys.iter().any(|k| Some(&k.1) != first.map(|f| &f.1));
    keys.iter()
        .map(|(os, proto)| match (sets_differ, protocols_differ) {
            (true, true) => Some(format!("{os}/{proto}")),
            (true, false) => Some(os.clone()),
            (false, true) => Some(proto.clone()),
            // Same protocol and object set everywhere: pool by method.
            (false, false) => None,
        })
        .collect()
}

/// `protocol strict v3 · rapier3d 0.36.1 · graspbench 0.1.0` (several protocols,
/// engines or versions are listed, sorted, comma-separated; no engine when nothing was
/// simulated).
pub fn provenance(sets: &[Results]) -> String {
    use std::collections::BTreeSet;
    let protocols: BTreeSet<String> = sets.iter().map(|s| s.protocol_label()).collect();
    let engines: BTreeSet<&str> = sets.iter().filter_map(|s| s.engine()).collect();
    let versions: BTreeSet<&str> = sets.iter().map(|s| s.summary.version.as_str()).collect();
    let plural = if protocols.len() > 1 {
        "protocols"
    } else {
        "protocol"
    };
    let engines = if engines.is_empty() {
        String::new()
    } else {
        format!(" · {}", engines.into_iter().collect::<Vec<_>>().join(", "))
    };
    format!(
        "{plural} {}{engines} · graspbench {}",
        protocols.into_iter().collect::<Vec<_>>().join(", "),
        versions.into_iter().collect::<Vec<_>>().join(", ")
    )
}

fn folders(sets: &[Results]) -> String {
    sets.iter()
        .map(|s| s.dir.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

fn plot_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing the plot: {e}")
}

/// Runs `draw` on a `width x height` drawing area of the format's backend and returns
/// the encoded bytes.
macro_rules! render_chart {
    ($format:expr, $w:expr, $h:expr, |$root:ident| $draw:expr) => {{
        ensure_font();
        let (w, h): (u32, u32) = ($w, $h);
        match $format {
            Format::Png => {
                let mut buf = vec![255u8; w as usize * h as usize * 3];
                {
                    let $root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
                    $draw?;
                    $root.present().map_err(plot_err)?;
                }
                let img = RgbImage::from_raw(w, h, buf)
                    .ok_or_else(|| anyhow!("internal: bitmap size mismatch"))?;
                png_bytes(&img)
            }
            Format::Svg => {
                let mut s = String::new();
                {
                    let $root = SVGBackend::with_string(&mut s, (w, h)).into_drawing_area();
                    $draw?;
                    $root.present().map_err(plot_err)?;
                }
                Ok(s.into_bytes())
            }
        }
    }};
}

// After `render_chart!`, which they use (a macro is visible below its definition).
mod boxplot;
mod histogram;
mod loss;

/// PNG bytes of an image (deterministic: the encoder's default settings, no metadata).
pub fn png_bytes(img: &RgbImage) -> Result<Vec<u8>> {
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, ImageFormat::Png)
        .context("encoding PNG")?;
    Ok(out.into_inner())
}

/// An image as PNG bytes, or as an SVG document embedding that PNG (base64).
pub fn encode_image(img: &RgbImage, format: Format) -> Result<Vec<u8>> {
    let png = png_bytes(img)?;
    match format {
        Format::Png => Ok(png),
        Format::Svg => {
            let (w, h) = img.dimensions();
            Ok(format!(
                "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n<image width=\"{w}\" height=\"{h}\" href=\"data:image/png;base64,{}\"/>\n</svg>\n",
                base64(&png)
            )
            .into_bytes())
        }
    }
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// A padded value range for an axis: 5% each side, at least ±0.5 (or ±5% of the value)
/// around a single value.
fn padded(lo: f64, hi: f64) -> Range<f64> {
    if hi > lo {
        let pad = 0.05 * (hi - lo);
        lo - pad..hi + pad
    } else {
        let pad = if lo == 0.0 { 0.5 } else { 0.05 * lo.abs() };
        lo - pad..hi + pad
    }
}

/// Axis label of a column key: its header with the unit, or the key itself.
fn axis_label(key: &str) -> String {
    by_key(key)
        .map(|c| c.header())
        .unwrap_or_else(|| key.to_string())
}

fn known_key(key: &str) -> Result<()> {
    if by_key(key).is_none() {
        bail!(
            "unknown figure `{key}`: use one of {}",
            FIGURES.iter().map(|c| c.key).collect::<Vec<_>>().join(", ")
        );
    }
    Ok(())
}

/// Category labels under the x axis: a tick and a centred label below each given
/// point (backend pixels on the axis).
fn x_labels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    at: &[(i32, i32)],
    labels: &[String],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let style = TextStyle::from((FONT, 13).into_font())
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Top));
    for (&(x, y), label) in at.iter().zip(labels) {
        root.draw(&PathElement::new(vec![(x, y), (x, y + 5)], BLACK))
            .map_err(plot_err)?;
        root.draw_text(label, &style, (x, y + 8))
            .map_err(plot_err)?;
    }
    Ok(())
}

/// `text`, or its end after a leading `…` when it is wider than `max` pixels (ids and
/// labels differ most at their ends).
fn fit_width<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    text: &str,
    style: &TextStyle,
    max: u32,
) -> String {
    let width = |t: &str| root.estimate_text_size(t, style).map(|s| s.0).unwrap_or(0);
    if width(text) <= max {
        return text.to_string();
    }
    let chars: Vec<char> = text.chars().collect();
    for skip in 1..chars.len() {
        let t: String = std::iter::once('…')
            .chain(chars[skip..].iter().copied())
            .collect();
        if width(&t) <= max {
            return t;
        }
    }
    "…".into()
}

/// Where a text's `(x, y)` anchor sits on it.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Anchor {
    TopLeft,
    TopCentre,
}

/// Draws `text` (black, `size` px, the bundled font) onto an RGB image.
pub(crate) fn draw_text(
    img: &mut RgbImage,
    text: &str,
    (x, y): (i32, i32),
    size: u32,
    anchor: Anchor,
) {
    ensure_font();
    let (w, h) = img.dimensions();
    let root = BitMapBackend::with_buffer(img.as_mut(), (w, h)).into_drawing_area();
    let pos = match anchor {
        Anchor::TopLeft => Pos::new(HPos::Left, VPos::Top),
        Anchor::TopCentre => Pos::new(HPos::Center, VPos::Top),
    };
    let style = TextStyle::from((FONT, size).into_font())
        .color(&BLACK)
        .pos(pos);
    let text = fit_width(&root, text, &style, w.saturating_sub(4));
    // Text is clipped at the image's edges; drawing cannot fail otherwise.
    let _ = root.draw_text(&text, &style, (x, y));
    let _ = root.present();
}
