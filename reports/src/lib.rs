//! Turning results into tables and pictures. Reads result files only, never recomputes
//! a metric.

pub mod export;
pub mod hand_view;
pub mod html;
pub mod load;
pub mod plot;
pub mod raster;
pub mod regress;

use harness::pipeline::RunSummary;

/// The Markdown table of one run, as `eval` and `demo` print it, with the ranking
/// score's validity when its grasps carry a score.
pub fn markdown_summary(s: &RunSummary) -> String {
    use export::Exporter;
    let mut text = export::Markdown.export(&export::tables(&[(s.inputs.object_set(), s)]));
    text.push_str(&validity_markdown(&[s]));
    text
}

/// How well each method's ranking `score` predicts the physics (`summary.json`'s
/// `validity`), one Markdown table per run that has any; empty when none has.
pub fn validity_markdown(runs: &[&RunSummary]) -> String {
    use std::fmt::Write as _;
    let num = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:.2}"));
    let mut out = String::new();
    for s in runs {
        let rows: Vec<_> = s
            .methods
            .iter()
            .filter_map(|(m, ms)| Some((m, ms.validity.as_ref()?)))
            .collect();
        if rows.is_empty() {
            continue;
        }
        let protocol = s
            .protocol
            .get("name")
            .and_then(|v| v.as_str())
            .unwrap_or("?");
        let _ = writeln!(
            out,
            "\nRanking score (lower = better) against `{protocol}` on {}: Spearman's rho with \
             each figure (positive = the score rises with it) and the AUROC for held vs \
             dropped (0.5 = chance).\n\n| method | scored | rho max depth | rho volume | \
             rho displacement | AUROC held | held / dropped |\n|---|---:|---:|---:|---:|---:|---:|",
            s.inputs.object_set()
        );
        for (m, v) in rows {
            let _ = writeln!(
                out,
                "| {m} | {} | {} | {} | {} | {} | {} / {} |",
                v.n_scored,
                num(v.spearman_max_depth_cm),
                num(v.spearman_volume_cm3),
                num(v.spearman_displacement_cm),
                num(v.auroc_held),
                v.n_held,
                v.n_dropped
            );
        }
    }
    out
}
