//! A training loss curve (G-HOP's `ghop train`), loss against step on a log axis.

use std::ops::Range;
use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use image::RgbImage;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::*;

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

pub(super) fn draw_loss<DB: DrawingBackend>(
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
