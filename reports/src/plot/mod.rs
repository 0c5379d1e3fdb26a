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

pub use contact::{
    contact_colours, contact_map, contact_probability, flat_open_hand, ramp, ContactProbability,
};
pub use thumbs::{rank, thumbnails, Ranked, ThumbnailOptions, THUMBNAIL_VIEW};

use std::collections::BTreeMap;
use std::io::Cursor;
use std::ops::Range;
use std::path::Path;
use std::sync::Once;

use anyhow::{anyhow, bail, Context, Result};
use image::{ImageFormat, RgbImage};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::columns::{column, COLUMNS};
use crate::load::{figure, Results};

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

/// Box-plot statistics of a sample.
///
/// Quartiles use linear interpolation between order statistics (numpy's default,
/// Hyndman & Fan type 7): the `p`-quantile of the sorted `x[0..n]` is
/// `x[f] + (h - f) * (x[f+1] - x[f])` with `h = (n - 1) p` and `f = floor(h)`.
/// Whiskers (Tukey) reach the most extreme values within 1.5 IQR of the box; the values
/// beyond are outliers.
#[derive(Clone, Debug, PartialEq)]
pub struct BoxStats {
    pub n: usize,
    pub q1: f64,
    pub median: f64,
    pub q3: f64,
    pub whisker_low: f64,
    pub whisker_high: f64,
    /// Values outside the whiskers, ascending.
    pub outliers: Vec<f64>,
}

/// The `p`-quantile (`0 <= p <= 1`) of an ascending, non-empty sample by linear
/// interpolation (see [`BoxStats`]).
pub fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let f = h.floor() as usize;
    if f + 1 >= sorted.len() {
        return sorted[sorted.len() - 1];
    }
    sorted[f] + (h - f as f64) * (sorted[f + 1] - sorted[f])
}

/// Box-plot statistics of the finite values of a sample; `None` when there are none.
pub fn box_stats(values: &[f64]) -> Option<BoxStats> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q1 = quantile_sorted(&v, 0.25);
    let median = quantile_sorted(&v, 0.5);
    let q3 = quantile_sorted(&v, 0.75);
    let iqr = q3 - q1;
    let (lo_fence, hi_fence) = (q1 - 1.5 * iqr, q3 + 1.5 * iqr);
    let inside: Vec<f64> = v
        .iter()
        .copied()
        .filter(|x| *x >= lo_fence && *x <= hi_fence)
        .collect();
    // The box itself always lies within the fences, so `inside` holds the quartile
    // neighbourhoods; fall back to the box for safety.
    let whisker_low = inside.first().copied().unwrap_or(q1).min(q1);
    let whisker_high = inside.last().copied().unwrap_or(q3).max(q3);
    let outliers = v
        .iter()
        .copied()
        .filter(|x| *x < lo_fence || *x > hi_fence)
        .collect();
    Some(BoxStats {
        n: v.len(),
        q1,
        median,
        q3,
        whisker_low,
        whisker_high,
        outliers,
    })
}

/// One plotted group: a label and the per-grasp values of one figure.
#[derive(Clone, Debug, PartialEq)]
pub struct Group {
    pub label: String,
    pub values: Vec<f64>,
}

/// The per-method values of a figure across result folders: only ok grasps that have
/// the figure, in file order. Groups are sorted by label.
///
/// Labels: `method` when every folder has the same protocol and object set (then the
/// folders are pooled, e.g. shards of one run); otherwise `set/method`, where `set` is
/// the object set's name, the protocol, or `object_set/protocol`, whichever parts
/// differ between the folders.
pub fn groups(sets: &[Results], key: &str) -> Vec<Group> {
    let prefixes = set_prefixes(sets);
    let mut map: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (set, prefix) in sets.iter().zip(&prefixes) {
        for r in set.grasps.iter().filter(|r| r.is_ok()) {
            let label = match prefix {
                Some(p) => format!("{p}/{}", r.method),
                None => r.method.clone(),
            };
            let entry = map.entry(label).or_default();
            if let Some(v) = figure(r, key).filter(|v| v.is_finite()) {
                entry.push(v);
            }
        }
    }
    map.into_iter()
        .filter(|(_, v)| !v.is_empty())
        .map(|(label, values)| Group { label, values })
        .collect()
}

fn object_set(r: &Results) -> String {
    r.summary
        .inputs
        .get("object_set")
        .and_then(|v| v.as_str())
        .unwrap_or("?")
        .to_string()
}

fn set_prefixes(sets: &[Results]) -> Vec<Option<String>> {
    let keys: Vec<(String, String)> = sets
        .iter()
        .map(|s| (object_set(s), s.protocol().to_string()))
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

/// `protocol strict · graspbench 0.1.0` (several protocols or versions are listed,
/// sorted, comma-separated).
pub fn provenance(sets: &[Results]) -> String {
    let protocols: std::collections::BTreeSet<&str> = sets.iter().map(|s| s.protocol()).collect();
    let versions: std::collections::BTreeSet<&str> =
        sets.iter().map(|s| s.summary.version.as_str()).collect();
    let plural = if protocols.len() > 1 {
        "protocols"
    } else {
        "protocol"
    };
    format!(
        "{plural} {} · graspbench {}",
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
    column(key)
        .map(|c| c.header())
        .unwrap_or_else(|| key.to_string())
}

fn known_key(key: &str) -> Result<()> {
    if column(key).is_none() {
        bail!(
            "unknown figure `{key}`: use one of {}",
            COLUMNS.iter().map(|c| c.key).collect::<Vec<_>>().join(", ")
        );
    }
    Ok(())
}

/// One box plot per method (see [`groups`] for the labels) of the per-grasp values of the
/// figure `key`; statistics by [`box_stats`]. The y axis is labelled with the column's
/// header and unit, the title names the figure, the protocol(s) and graspbench's
/// version. Errors when `key` is not a column or no grasp has the figure.
pub fn distribution(sets: &[Results], key: &str, format: Format) -> Result<Vec<u8>> {
    known_key(key)?;
    let groups = groups(sets, key);
    if groups.is_empty() {
        bail!(
            "no scored grasp has the figure `{key}` in {}",
            folders(sets)
        );
    }
    let stats: Vec<BoxStats> = groups
        .iter()
        .map(|g| box_stats(&g.values).expect("groups hold finite values"))
        .collect();
    let lo = stats
        .iter()
        .map(|s| {
            s.outliers
                .first()
                .copied()
                .unwrap_or(s.whisker_low)
                .min(s.whisker_low)
        })
        .fold(f64::INFINITY, f64::min);
    let hi = stats
        .iter()
        .map(|s| {
            s.outliers
                .last()
                .copied()
                .unwrap_or(s.whisker_high)
                .max(s.whisker_high)
        })
        .fold(f64::NEG_INFINITY, f64::max);
    let y_range = padded(lo, hi);
    let label = axis_label(key);
    let title = format!(
        "{} · {}",
        column(key).map(|c| c.label).unwrap_or(key),
        provenance(sets)
    );
    let n = groups.len();
    let width = (160 + 120 * n as u32).max(640);
    let height = 480;
    let names: Vec<String> = groups
        .iter()
        .map(|g| format!("{} (n={})", g.label, g.values.len()))
        .collect();

    render_chart!(format, width, height, |root| draw_boxes(
        &root,
        &title,
        &label,
        &names,
        &stats,
        y_range.clone()
    ))
}

fn draw_boxes<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    names: &[String],
    stats: &[BoxStats],
    y_range: Range<f64>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_err)?;
    let n = names.len();
    let y0 = y_range.start;
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(-0.5..n as f64 - 0.5, y_range)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc(y_label)
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .draw()
        .map_err(plot_err)?;
    let at: Vec<(f64, f64)> = (0..n).map(|i| (i as f64, y0)).collect();
    let at: Vec<(i32, i32)> = at.iter().map(|p| chart.backend_coord(p)).collect();
    x_labels(root, &at, names)?;
    let half = 0.3;
    for (i, s) in stats.iter().enumerate() {
        let x = i as f64;
        let c = palette(i);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x - half, s.q1), (x + half, s.q3)],
                c.mix(0.25).filled(),
            )))
            .map_err(plot_err)?;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x - half, s.q1), (x + half, s.q3)],
                c.stroke_width(2),
            )))
            .map_err(plot_err)?;
        let lines = [
            vec![(x - half, s.median), (x + half, s.median)],
            vec![(x, s.q3), (x, s.whisker_high)],
            vec![(x, s.q1), (x, s.whisker_low)],
            vec![
                (x - half / 2.0, s.whisker_high),
                (x + half / 2.0, s.whisker_high),
            ],
            vec![
                (x - half / 2.0, s.whisker_low),
                (x + half / 2.0, s.whisker_low),
            ],
        ];
        chart
            .draw_series(
                lines
                    .into_iter()
                    .map(|l| PathElement::new(l, c.stroke_width(2))),
            )
            .map_err(plot_err)?;
        chart
            .draw_series(
                s.outliers
                    .iter()
                    .map(|&y| Circle::new((x, y), 3, c.stroke_width(1))),
            )
            .map_err(plot_err)?;
    }
    Ok(())
}

/// Bin edges (cm) of [`displacement_histogram`]: bins are `[e[i], e[i+1])`, and a last
/// bin `[100, inf)` takes every larger value. Fixed, so charts of different runs compare.
/// The drop test moves a held object by millimetres and a dropped one by metres, hence
/// the roughly logarithmic edges; bins are drawn equally wide.
pub const DISPLACEMENT_BINS_CM: [f64; 9] = [0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0];

/// The bin of a displacement in [`DISPLACEMENT_BINS_CM`] (values below 0 go to the first
/// bin, values of 100 cm or more to the last, `DISPLACEMENT_BINS_CM.len() - 1`).
pub fn displacement_bin(v: f64) -> usize {
    DISPLACEMENT_BINS_CM
        .iter()
        .rposition(|&e| v >= e)
        .unwrap_or(0)
}

/// Labels of the displacement bins: `0-0.5`, ..., `>=100`.
fn bin_labels() -> Vec<String> {
    let e = DISPLACEMENT_BINS_CM;
    (0..e.len())
        .map(|i| {
            if i + 1 < e.len() {
                format!("{}-{}", e[i], e[i + 1])
            } else {
                format!("≥{}", e[i])
            }
        })
        .collect()
}

/// Counts of each group's displacements per bin of [`DISPLACEMENT_BINS_CM`].
pub fn displacement_counts(values: &[f64]) -> Vec<usize> {
    let mut counts = vec![0; DISPLACEMENT_BINS_CM.len()];
    for &v in values.iter().filter(|v| v.is_finite()) {
        counts[displacement_bin(v)] += 1;
    }
    counts
}

/// A histogram of `displacement_cm` (the drop test's object displacement) per method,
/// bars side by side within each bin of [`DISPLACEMENT_BINS_CM`], one colour a method
/// (see [`groups`] for the labels), with a legend; the y axis counts grasps. The title
/// names the protocol(s) and graspbench's version.
pub fn displacement_histogram(sets: &[Results], format: Format) -> Result<Vec<u8>> {
    let key = "displacement_cm";
    let groups = groups(sets, key);
    if groups.is_empty() {
        bail!(
            "no scored grasp has a displacement in {} (was the drop test run, i.e. not --no-sim?)",
            folders(sets)
        );
    }
    let counts: Vec<Vec<usize>> = groups
        .iter()
        .map(|g| displacement_counts(&g.values))
        .collect();
    let max = counts.iter().flatten().copied().max().unwrap_or(0).max(1);
    let names: Vec<String> = groups
        .iter()
        .map(|g| format!("{} (n={})", g.label, g.values.len()))
        .collect();
    let title = format!("displacement · {}", provenance(sets));
    let x_label = format!("{}, bins drawn equally wide", axis_label(key));
    render_chart!(format, 800, 480, |root| draw_histogram(
        &root, &title, &x_label, &names, &counts, max
    ))
}

fn draw_histogram<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    names: &[String],
    counts: &[Vec<usize>],
    max: usize,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_err)?;
    let bins = DISPLACEMENT_BINS_CM.len();
    let labels = bin_labels();
    let y_top = (max as f64 * 1.15).ceil();
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 18))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..bins as f64, 0.0..y_top)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        // At most one label per whole count, so no label repeats.
        .y_labels((y_top as usize + 1).min(11))
        .y_label_formatter(&|y: &f64| format!("{y:.0}"))
        .x_desc(x_label)
        .y_desc("grasps")
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .draw()
        .map_err(plot_err)?;
    let at: Vec<(f64, f64)> = (0..bins).map(|i| (i as f64 + 0.5, 0.0)).collect();
    let at: Vec<(i32, i32)> = at.iter().map(|p| chart.backend_coord(p)).collect();
    x_labels(root, &at, &labels)?;
    let m = counts.len();
    let inner = 0.8;
    for (j, (name, c)) in names.iter().zip(counts).enumerate() {
        let colour = palette(j);
        let bar = inner / m as f64;
        chart
            .draw_series(
                c.iter()
                    .enumerate()
                    .filter(|(_, n)| **n > 0)
                    .map(|(b, &n)| {
                        let x0 = b as f64 + (1.0 - inner) / 2.0 + j as f64 * bar;
                        Rectangle::new([(x0, 0.0), (x0 + bar, n as f64)], colour.filled())
                    }),
            )
            .map_err(plot_err)?
            .label(name.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font((FONT, 13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(plot_err)?;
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

/// A training loss curve: the per-step loss (thin, grey) and its moving mean over 50
/// steps, log-scaled y, written as PNG to `path`; the title names graspbench's version.
pub fn loss_curve(rows: &[(usize, f64)], path: &Path) -> Result<()> {
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .filter(|(_, l)| l.is_finite() && *l > 0.0)
        .map(|&(s, l)| (s as f64, l))
        .collect();
    if pts.is_empty() {
        bail!("no finite positive losses to plot");
    }
    let window = 50usize;
    let smooth: Vec<(f64, f64)> = (0..pts.len())
        .map(|i| {
            let lo = i.saturating_sub(window - 1);
            let s = &pts[lo..=i];
            (
                pts[i].0,
                s.iter().map(|p| p.1).sum::<f64>() / s.len() as f64,
            )
        })
        .collect();
    let (lo, hi) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(p.1), b.max(p.1))
    });
    let x_max = pts.last().map_or(1.0, |p| p.0).max(1.0);
    let title = format!(
        "G-HOP training loss (MSE of epsilon) · graspbench {}",
        env!("CARGO_PKG_VERSION")
    );
    let bytes = render_chart!(Format::Png, 800, 480, |root| draw_loss(
        &root,
        &title,
        &pts,
        &smooth,
        x_max,
        lo * 0.9..hi * 1.1
    ))?;
    std::fs::write(path, bytes).with_context(|| format!("{}: cannot write", path.display()))
}

fn draw_loss<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    pts: &[(f64, f64)],
    smooth: &[(f64, f64)],
    x_max: f64,
    y: Range<f64>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_err)?;
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..x_max, y.log_scale())
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc("step")
        .y_desc("loss (log scale)")
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .draw()
        .map_err(plot_err)?;
    chart
        .draw_series(LineSeries::new(
            pts.iter().copied(),
            RGBColor(190, 190, 190),
        ))
        .map_err(plot_err)?;
    chart
        .draw_series(LineSeries::new(
            smooth.iter().copied(),
            RGBColor(31, 119, 180).stroke_width(2),
        ))
        .map_err(plot_err)?;
    Ok(())
}
