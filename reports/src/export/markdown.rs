//! Markdown (GitHub pipe tables): best value per object set in bold, arrows for the
//! better direction, units in the header, protocol and version in the caption line.

use super::{mean_text, Exporter, Table};

pub struct Markdown;

impl Exporter for Markdown {
    fn export(&self, tables: &[Table]) -> String {
        let mut out = String::new();
        for (k, t) in tables.iter().enumerate() {
            if k > 0 {
                out.push('\n');
            }
            let sets = t.many_sets();
            out.push_str(&t.caption());
            out.push_str("\n\n|");
            if sets {
                out.push_str(" object set |");
            }
            out.push_str(" method | n | failed |");
            for c in &t.columns {
                out.push_str(&format!(" {} {} |", c.header(), c.better.arrow()));
            }
            out.push_str(if sets {
                "\n|---|---|---:|---:|"
            } else {
                "\n|---|---:|---:|"
            });
            out.push_str(&"---:|".repeat(t.columns.len()));
            out.push('\n');
            for r in &t.rows {
                out.push('|');
                if sets {
                    out.push_str(&format!(" {} |", cell(&r.object_set)));
                }
                out.push_str(&format!(
                    " {} | {} | {} |",
                    cell(&r.method),
                    r.n,
                    r.n_failed
                ));
                for (i, c) in t.columns.iter().enumerate() {
                    let v = mean_text(&r.cells[i], c);
                    if r.best[i] {
                        out.push_str(&format!(" **{v}** |"));
                    } else {
                        out.push_str(&format!(" {v} |"));
                    }
                }
                out.push('\n');
            }
        }
        out
    }
}

/// A name safe inside a pipe table.
fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}
