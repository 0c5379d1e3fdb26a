//! The HTML report: one self-contained file (no external scripts, styles, fonts or
//! images) with the tables, the plots (inline SVG; the contact maps as embedded PNG),
//! every protocol's parameters and the provenance of each results folder.

use std::fmt::Write;

use anyhow::Result;

use crate::export::{mean_text, tables_of, Table};
use crate::load::Results;
use crate::plot;

/// The whole report of some results folders.
pub fn report(results: &[Results]) -> Result<String> {
    let version = results
        .first()
        .map(|r| r.summary.version.as_str())
        .unwrap_or(harness::VERSION);
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    let _ = writeln!(h, "<title>graspbench report</title>");
    h.push_str(STYLE);
    h.push_str("</head>\n<body>\n<h1>graspbench report</h1>\n");
    let _ = writeln!(
        h,
        "<p class=\"meta\">{} results folders; made by graspbench {}; every figure is a mean over the grasps scored, units in the headers; &darr; lower is better, &uarr; higher is better.</p>",
        results.len(),
        esc(version)
    );

    h.push_str("<h2 id=\"tables\">Tables</h2>\n");
    let tables = tables_of(results);
    for t in &tables {
        h.push_str(&table_html(t));
    }

    h.push_str("<h2 id=\"plots\">Plots</h2>\n");
    for t in &tables {
        let sets: Vec<Results> = results
            .iter()
            .filter(|r| r.protocol() == t.protocol && r.protocol_version() == t.protocol_version)
            .cloned()
            .collect();
        let _ = writeln!(
            h,
            "<h3>Protocol <code>{}</code> version {}</h3>\n<div class=\"plots\">",
            esc(&t.protocol),
            t.protocol_version
        );
        for c in &t.columns {
            if ["max_depth_cm", "volume_cm3", "displacement_cm"].contains(&c.key) {
                let svg = plot::distribution(&sets, c.key, plot::Format::Svg)?;
                h.push_str(&figure(
                    &svg_inline(&svg),
                    &format!("{} per method", c.header()),
                ));
            }
        }
        if t.columns.iter().any(|c| c.key == "displacement_cm") {
            let svg = plot::displacement_histogram(&sets, plot::Format::Svg)?;
            h.push_str(&figure(&svg_inline(&svg), "drop-test displacement"));
        }
        for r in &sets {
            h.push_str(&contact_maps(r)?);
        }
        h.push_str("</div>\n");
    }

    h.push_str("<h2 id=\"protocols\">Protocols and provenance</h2>\n");
    for r in results {
        let s = &r.summary;
        let _ = writeln!(
            h,
            "<h3><code>{}</code> · {} · protocol <code>{}</code></h3>",
            esc(&r.dir.display().to_string()),
            esc(s.inputs.object_set()),
            esc(r.protocol())
        );
        let _ = writeln!(
            h,
            "<p>graspbench {}; {} grasps, {} could not be scored; hand model: {}.</p>",
            esc(&s.version),
            s.n_grasps,
            s.n_failed,
            esc(&s.hand_model)
        );
        for (name, value) in [
            ("protocol", &s.protocol),
            ("simulation", &s.simulation),
            (
                "inputs",
                &serde_json::to_value(&s.inputs).expect("inputs serialise"),
            ),
            ("bootstrap", &s.bootstrap),
        ] {
            let _ = writeln!(
                h,
                "<details><summary>{name}</summary><pre>{}</pre></details>",
                esc(&serde_json::to_string_pretty(value).expect("json"))
            );
        }
        if !s.warnings.is_empty() {
            h.push_str("<details><summary>warnings</summary><ul>");
            for w in &s.warnings {
                let _ = write!(h, "<li>{}</li>", esc(w));
            }
            h.push_str("</ul></details>\n");
        }
        h.push_str(&validity_html(s));
    }
    h.push_str("</body>\n</html>\n");
    Ok(h)
}

/// The run's ranking-score validity (`summary.json`'s `validity`) as a table; empty when
/// no method's grasps carry a score.
fn validity_html(s: &harness::RunSummary) -> String {
    let rows = crate::validity_rows(s);
    if rows.is_empty() {
        return String::new();
    }
    let cells = |tag: &str, row: &[String]| -> String {
        row.iter()
            .map(|c| format!("<{tag}>{}</{tag}>", esc(c)))
            .collect()
    };
    let header: Vec<String> = crate::VALIDITY_HEADER
        .iter()
        .map(|h| h.to_string())
        .collect();
    let mut h = format!(
        "<table>\n<caption>{}</caption>\n<thead><tr>{}</tr></thead>\n<tbody>\n",
        esc(crate::VALIDITY_CAPTION),
        cells("th", &header)
    );
    for row in rows {
        let _ = writeln!(h, "<tr>{}</tr>", cells("td", &row));
    }
    h.push_str("</tbody>\n</table>\n");
    h
}

/// A table as HTML, best values in bold.
fn table_html(t: &Table) -> String {
    let sets = t.many_sets();
    let mut h = String::from("<table>\n");
    let _ = writeln!(h, "<caption>{}</caption>", esc(&t.caption()));
    h.push_str("<thead><tr>");
    if sets {
        h.push_str("<th>object set</th>");
    }
    h.push_str("<th>method</th><th>n</th><th>failed</th>");
    for c in &t.columns {
        let _ = write!(h, "<th>{} {}</th>", esc(&c.header()), c.better.arrow());
    }
    h.push_str("</tr></thead>\n<tbody>\n");
    for r in &t.rows {
        h.push_str("<tr>");
        if sets {
            let _ = write!(h, "<td>{}</td>", esc(&r.object_set));
        }
        let _ = write!(
            h,
            "<td>{}</td><td>{}</td><td>{}</td>",
            esc(&r.method),
            r.n,
            r.n_failed
        );
        for (i, c) in t.columns.iter().enumerate() {
            let v = esc(&mean_text(&r.cells[i], c));
            let ci = r.cells[i]
                .as_ref()
                .and_then(|s| s.ci95)
                .map(|[lo, hi]| {
                    format!(
                        " title=\"95% CI {lo:.*} to {hi:.*}\"",
                        c.decimals, c.decimals
                    )
                })
                .unwrap_or_default();
            if r.best[i] {
                let _ = write!(h, "<td{ci}><b>{v}</b></td>");
            } else {
                let _ = write!(h, "<td{ci}>{v}</td>");
            }
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</tbody>\n</table>\n");
    h
}

/// Contact maps of every method of a run that kept them (`strict`), on the open hand's
/// flat pose; nothing for runs without contact maps or with MANO hands (their mesh needs
/// the user's MANO files, which a report does not read).
fn contact_maps(r: &Results) -> Result<String> {
    let kept = r.grasps.iter().any(|g| {
        g.figures
            .as_ref()
            .is_some_and(|f| f.contact_vertices.is_some())
    });
    if !kept || r.summary.hand_model == "mano" || r.summary.hand_model == "mesh" {
        return Ok(String::new());
    }
    let hand = plot::flat_open_hand()?;
    let mut h = String::new();
    for method in r.summary.methods.keys() {
        // A method whose grasps are not open-hand grasps has indices beyond the hand.
        let Ok(img) = plot::contact_map(r, method, &hand) else {
            continue;
        };
        let png = plot::png_bytes(&img)?;
        let tag = format!(
            "<img alt=\"contact map of {m}\" src=\"data:image/png;base64,{}\">",
            plot::base64(&png),
            m = esc(method)
        );
        h.push_str(&figure(
            &tag,
            &format!(
                "contact probability of {} on the open hand ({})",
                method,
                r.summary.inputs.object_set()
            ),
        ));
    }
    Ok(h)
}

fn figure(inner: &str, caption: &str) -> String {
    format!(
        "<figure>{inner}<figcaption>{}</figcaption></figure>\n",
        esc(caption)
    )
}

/// An SVG document's `<svg>` element, for inlining.
fn svg_inline(svg: &[u8]) -> String {
    let s = String::from_utf8_lossy(svg);
    match s.find("<svg") {
        Some(i) => s[i..].to_string(),
        None => s.into_owned(),
    }
}

/// HTML-escaped text.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

const STYLE: &str = "<style>
body { font-family: 'DejaVu Sans', Helvetica, Arial, sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
table { border-collapse: collapse; margin: 1em 0 2em; }
caption { caption-side: top; text-align: left; font-size: 0.9em; padding-bottom: 0.4em; }
th, td { padding: 0.25em 0.7em; text-align: right; }
th:first-child, td:first-child { text-align: left; }
thead th { border-top: 2px solid #222; border-bottom: 1px solid #222; }
tbody tr:last-child td { border-bottom: 2px solid #222; }
.plots { display: flex; flex-wrap: wrap; gap: 1em; }
figure { margin: 0; }
figure svg, figure img { height: auto; border: 1px solid #ddd; }
figure svg { max-width: 100%; }
figure img { max-width: 580px; }
figcaption { font-size: 0.85em; color: #555; }
pre { background: #f6f6f6; padding: 0.6em; font-size: 0.8em; overflow-x: auto; }
.meta { color: #555; }
</style>
";
