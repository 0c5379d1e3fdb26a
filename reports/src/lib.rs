//! Turning results into tables and pictures. Reads result files only, never recomputes
//! a metric. (The table exporters of the reports work grow here behind one `Exporter`
//! trait.)

pub mod hand_view;
pub mod raster;

use harness::pipeline::RunSummary;

/// Columns of the summary table: (figure, header with units, decimals).
const COLUMNS: &[(&str, &str, usize)] = &[
    ("max_depth_cm", "max depth (cm)", 3),
    ("mean_depth_cm", "mean depth (cm)", 3),
    ("volume_cm3", "volume (cm^3)", 2),
    ("contact", "contact ratio", 2),
    ("contact_area_frac", "contact area", 3),
    ("displacement_cm", "displacement (cm)", 2),
    ("sim_success", "held", 2),
];

/// A Markdown table, one row per method, cells = mean over grasps, with a caption
/// naming the protocol and the version.
pub fn markdown_summary(s: &RunSummary) -> String {
    let protocol = s
        .protocol
        .get("name")
        .and_then(|v| v.as_str())
        .unwrap_or("?");
    let cols: Vec<&(&str, &str, usize)> = COLUMNS
        .iter()
        .filter(|(f, _, _)| s.methods.values().any(|m| m.figures.contains_key(*f)))
        .collect();
    let mut out = format!(
        "Protocol `{protocol}` (graspbench {}): mean over grasps; n = grasps scored, failed = grasps that could not be.\n\n",
        s.version
    );
    out.push_str("| method | n | failed |");
    for (_, h, _) in &cols {
        out.push_str(&format!(" {h} |"));
    }
    out.push_str("\n|---|---:|---:|");
    out.push_str(&"---:|".repeat(cols.len()));
    out.push('\n');
    for (name, m) in &s.methods {
        out.push_str(&format!(
            "| {name} | {} | {} |",
            m.n_grasps - m.n_failed,
            m.n_failed
        ));
        for (f, _, decimals) in &cols {
            let cell = m
                .figures
                .get(*f)
                .and_then(|st| st.mean)
                .map(|v| format!("{v:.decimals$}"))
                .unwrap_or_else(|| "-".into());
            out.push_str(&format!(" {cell} |"));
        }
        out.push('\n');
    }
    out
}
