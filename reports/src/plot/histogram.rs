//! The drop test's displacement as a histogram over fixed bins (cm), per method.

use anyhow::{anyhow, bail, Result};
use image::RgbImage;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::load::Results;

use super::*;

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
pub(super) fn bin_labels() -> Vec<String> {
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

pub(super) fn draw_histogram<DB: DrawingBackend>(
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
