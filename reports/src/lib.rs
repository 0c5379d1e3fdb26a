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

/// The header of a validity table (`summary.json`'s `validity`).
pub const VALIDITY_HEADER: [&str; 7] = [
    "method",
    "scored",
    "rho max depth",
    "rho volume",
    "rho displacement",
    "AUROC held",
    "held / dropped",
];

/// What a validity table says of its values, for its caption.
pub const VALIDITY_CAPTION: &str = "Ranking score (lower = better) against the physics, \
    grasps paired within an object: Spearman's rho with each figure (positive = the score \
    rises with it), AUROC for held vs dropped (0.5 = chance)";

/// The validity table's rows of a run, one per method whose grasps carry a score and
/// give at least one defined figure (one grasp per object pairs nothing), as cells
/// under [`VALIDITY_HEADER`]; empty when none does.
pub fn validity_rows(s: &RunSummary) -> Vec<[String; 7]> {
    let num = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:.2}"));
    s.methods
        .iter()
        .filter_map(|(m, ms)| {
            let v = ms.validity.as_ref()?;
            let defined = [
                v.spearman_max_depth_cm,
                v.spearman_volume_cm3,
                v.spearman_displacement_cm,
                v.auroc_held,
            ];
            if defined.iter().all(Option::is_none) {
                return None;
            }
            Some([
                m.clone(),
                v.n_scored.to_string(),
                num(v.spearman_max_depth_cm),
                num(v.spearman_volume_cm3),
                num(v.spearman_displacement_cm),
                num(v.auroc_held),
                format!("{} / {}", v.n_held, v.n_dropped),
            ])
        })
        .collect()
}

/// The validity tables of the runs that have one, in Markdown.
pub fn validity_markdown(runs: &[&RunSummary]) -> String {
    let mut out = String::new();
    for s in runs {
        let rows = validity_rows(s);
        if rows.is_empty() {
            continue;
        }
        let protocol = s
            .protocol
            .get("name")
            .and_then(|v| v.as_str())
            .unwrap_or("?");
        out.push_str(&format!(
            "\n{VALIDITY_CAPTION}; protocol `{protocol}`, {}.\n\n| {} |\n|---|{}\n",
            s.inputs.object_set(),
            VALIDITY_HEADER.join(" | "),
            "---:|".repeat(VALIDITY_HEADER.len() - 1)
        ));
        for row in rows {
            out.push_str(&format!("| {} |\n", row.join(" | ")));
        }
    }
    out
}
