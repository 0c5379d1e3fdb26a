//! Per-method distributions of one figure as box plots (Tukey whiskers), one box per
//! method and results folder.

use std::collections::BTreeMap;
use std::ops::Range;

use anyhow::{anyhow, bail, Result};
use harness::figures::by_key;
use image::RgbImage;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::load::{figure, Results};

use super::*;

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
        by_key(key).map(|c| c.label).unwrap_or(key),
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

pub(super) fn draw_boxes<DB: DrawingBackend>(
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
