//! LaTeX with booktabs, laid out as G-HOP's Tab. 2: object set and method columns, a
//! column per figure with its unit and an arrow for the better direction, the best
//! value per object set in bold, the protocol and version in the caption.

use super::{mean_text, Exporter, Table};
use harness::figures::Better;

pub struct Latex;

impl Exporter for Latex {
    fn export(&self, tables: &[Table]) -> String {
        let mut out = String::from("% graspbench report; needs \\usepackage{booktabs}\n");
        for t in tables {
            let sets = t.many_sets();
            let lead = if sets { "ll" } else { "l" };
            out.push_str("\\begin{table}[t]\n\\centering\n");
            out.push_str(&format!(
                "\\caption{{Protocol \\texttt{{{}}} version {} ({}): mean over grasps; best per object set in bold; $\\downarrow$ lower is better, $\\uparrow$ higher is better.}}\n",
                escape(&t.protocol),
                t.protocol_version,
                escape(&t.provenance())
            ));
            // One label per table: a report may hold two versions or engines of a protocol.
            let engine = t
                .engine
                .as_ref()
                .map(|e| format!("-{}", label(e)))
                .unwrap_or_default();
            out.push_str(&format!(
                "\\label{{tab:graspbench-{}-v{}{engine}}}\n",
                label(&t.protocol),
                t.protocol_version
            ));
            out.push_str(&format!(
                "\\begin{{tabular}}{{{lead}r{}}}\n\\toprule\n",
                "r".repeat(t.columns.len())
            ));
            let mut head = Vec::new();
            if sets {
                head.push("Object set".to_string());
            }
            head.push("Method".into());
            head.push("$n$".into());
            for c in &t.columns {
                let arrow = match c.better {
                    Better::Lower => "$\\downarrow$",
                    Better::Higher => "$\\uparrow$",
                };
                let unit = if c.unit.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", unit(c.unit))
                };
                head.push(format!("{}{unit} {arrow}", escape(c.label)));
            }
            out.push_str(&head.join(" & "));
            out.push_str(" \\\\\n\\midrule\n");
            let mut last_set: Option<&str> = None;
            for r in &t.rows {
                let mut cells = Vec::new();
                if sets {
                    if last_set.is_some() && last_set != Some(r.object_set.as_str()) {
                        out.push_str("\\midrule\n");
                    }
                    cells.push(if last_set == Some(r.object_set.as_str()) {
                        String::new()
                    } else {
                        escape(&r.object_set)
                    });
                    last_set = Some(&r.object_set);
                }
                cells.push(escape(&r.method));
                cells.push(r.n.to_string());
                for (i, c) in t.columns.iter().enumerate() {
                    let v = mean_text(&r.cells[i], c);
                    cells.push(if r.best[i] {
                        format!("\\textbf{{{v}}}")
                    } else {
                        v
                    });
                }
                out.push_str(&cells.join(" & "));
                out.push_str(" \\\\\n");
            }
            out.push_str("\\bottomrule\n\\end{tabular}\n\\end{table}\n");
        }
        out
    }
}

/// Text with LaTeX's special characters escaped.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '\\' => out.push_str("\\textbackslash{}"),
            '&' | '%' | '$' | '#' | '_' | '{' | '}' => {
                out.push('\\');
                out.push(ch);
            }
            '~' => out.push_str("\\textasciitilde{}"),
            '^' => out.push_str("\\textasciicircum{}"),
            _ => out.push(ch),
        }
    }
    out
}

/// `cm^3` as LaTeX.
fn unit(u: &str) -> String {
    match u.split_once('^') {
        Some((base, exp)) => format!("{}$^{}$", escape(base), exp),
        None => escape(u),
    }
}

fn label(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect()
}
