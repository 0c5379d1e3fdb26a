//! The verdicts as a Markdown report (what `graspbench regress` prints).

use std::fmt::Write as _;

use harness::summary::{BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED};

use super::*;

pub(super) fn md_escape(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

pub(super) fn list(v: &[String]) -> String {
    if v.is_empty() {
        "-".into()
    } else {
        v.join(", ")
    }
}

pub(super) fn counts_line(c: &Counts) -> String {
    format!(
        "{} worse, {} missing, {} better, {} same, {} new",
        c.worse, c.missing, c.better, c.same, c.new
    )
}

/// A Markdown summary for a CI log: a PASS/FAIL line with counts, then one table per
/// (protocol, object set) naming both sides' folders and graspbench versions.
pub fn markdown(v: &Verdicts) -> String {
    let c = v.counts();
    let mut out = format!(
        "**Regression check: {}** ({}; {} comparisons)\n\n",
        if v.regressed() { "FAIL" } else { "PASS" },
        counts_line(&c),
        c.total()
    );
    let _ = writeln!(
        out,
        "Difference = current − baseline with a 95% percentile-bootstrap interval \
         ({BOOTSTRAP_RESAMPLES} resamples of each side, seed {BOOTSTRAP_SEED:#x}). \
         worse/better = the whole interval beyond zero and the change beyond the tolerance \
         (for `failed`, the rate of grasps that could not be scored: the change beyond the \
         tolerance); missing (in the baseline, not in the current run) fails.\n"
    );
    if v.groups.is_empty() {
        out.push_str("Nothing to compare.\n");
    }
    for g in &v.groups {
        let _ = writeln!(
            out,
            "### Protocol `{}`, objects `{}`\n\nbaseline: graspbench {} ({})  \ncurrent: graspbench {} ({})  \n{}\n",
            g.protocol,
            g.object_set,
            list(&g.baseline_versions),
            list(&g.baseline_dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>()),
            list(&g.current_versions),
            list(&g.current_dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>()),
            counts_line(&count(g.rows.iter())),
        );
        out.push_str("| method | figure | baseline | current | difference [95% CI] | tolerance | verdict |\n");
        out.push_str("|---|---|---:|---:|---:|---:|---|\n");
        for r in &g.rows {
            let col = r.column();
            let d = col.decimals;
            let mean = |s: &Option<Side>| {
                s.as_ref()
                    .map(|s| format!("{:.d$}", s.mean))
                    .unwrap_or_else(|| "-".into())
            };
            let diff = match (r.difference, r.ci95) {
                (Some(x), Some([lo, hi])) => {
                    format!("{} [{}, {}]", signed(x, d), signed(lo, d), signed(hi, d))
                }
                _ if r.method_absent && r.verdict == Verdict::Missing => "method absent".into(),
                _ if r.method_absent => "new method".into(),
                _ => "-".into(),
            };
            let tol = if r.tolerance > 0.0 {
                format!("{:.d$}", r.tolerance, d = d.max(2))
            } else {
                "0".into()
            };
            let _ = writeln!(
                out,
                "| {} | {} {} | {} | {} | {} | {} | {} {} |",
                md_escape(&r.method),
                md_escape(&col.header()),
                col.better.arrow(),
                mean(&r.baseline),
                mean(&r.current),
                diff,
                tol,
                r.verdict.marker(),
                r.verdict.as_str()
            );
        }
        out.push('\n');
    }
    out
}
