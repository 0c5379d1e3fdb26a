//! The verdicts as JUnit XML, one test case per cell and figure, for CI dashboards.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use harness::figures::Better;

use super::*;

/// Escapes text for XML attributes and character data; drops characters XML 1.0 forbids.
pub(super) fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\t' => out.push_str("&#9;"),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => {}
            c => out.push(c),
        }
    }
    out
}

pub(super) fn failure_message(r: &Row) -> String {
    let col = r.column();
    let unit = if col.unit.is_empty() {
        String::new()
    } else {
        format!(" {}", col.unit)
    };
    let d = col.decimals;
    match (r.verdict, r.difference, r.ci95) {
        (Verdict::Worse, Some(x), Some([lo, hi])) => format!(
            "{} worse: {}{unit} [95% CI {}, {}] (baseline {:.d$}, current {:.d$}, tolerance {}{unit}, {} is better)",
            col.key,
            signed(x, d),
            signed(lo, d),
            signed(hi, d),
            r.baseline.as_ref().map_or(f64::NAN, |s| s.mean),
            r.current.as_ref().map_or(f64::NAN, |s| s.mean),
            r.tolerance,
            match col.better {
                Better::Lower => "lower",
                Better::Higher => "higher",
            }
        ),
        (Verdict::Missing, _, _) if r.method_absent => format!(
            "method `{}` is missing from the current results ({} was in the baseline)",
            r.method, col.key
        ),
        (Verdict::Missing, _, _) => format!(
            "figure {} is missing from the current results of method `{}`",
            col.key, r.method
        ),
        _ => r.verdict.as_str().to_string(),
    }
}

/// JUnit XML: `testsuites` > one `testsuite` per (protocol, object set, method), named
/// `protocol/object_set/method` > one `testcase` per figure, with a `failure` for worse
/// and missing.
pub fn junit(v: &Verdicts) -> String {
    let c = v.counts();
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        out,
        "<testsuites name=\"graspbench regress\" tests=\"{}\" failures=\"{}\" errors=\"0\">",
        c.total(),
        c.failures()
    );
    for g in &v.groups {
        let mut by_method: BTreeMap<&str, Vec<&Row>> = BTreeMap::new();
        for r in &g.rows {
            by_method.entry(r.method.as_str()).or_default().push(r);
        }
        for (method, rows) in by_method {
            let mc = count(rows.iter().copied());
            let suite = format!("{}/{}/{}", g.protocol, g.object_set, method);
            let _ = writeln!(
                out,
                "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{}\" errors=\"0\" skipped=\"0\">",
                xml_escape(&suite),
                mc.total(),
                mc.failures()
            );
            out.push_str("    <properties>\n");
            for (name, value) in [
                ("protocol", g.protocol.clone()),
                ("object_set", g.object_set.clone()),
                ("baseline_version", g.baseline_versions.join(", ")),
                ("current_version", g.current_versions.join(", ")),
            ] {
                let _ = writeln!(
                    out,
                    "      <property name=\"{name}\" value=\"{}\"/>",
                    xml_escape(&value)
                );
            }
            out.push_str("    </properties>\n");
            let classname = format!("graspbench.{}.{}.{}", g.protocol, g.object_set, method);
            for r in rows {
                let head = format!(
                    "    <testcase classname=\"{}\" name=\"{}\"",
                    xml_escape(&classname),
                    xml_escape(&r.figure)
                );
                if r.verdict.is_failure() {
                    let msg = failure_message(r);
                    let _ = writeln!(
                        out,
                        "{head}>\n      <failure message=\"{}\" type=\"{}\">{}</failure>\n    </testcase>",
                        xml_escape(&msg),
                        r.verdict.as_str(),
                        xml_escape(&msg)
                    );
                } else {
                    let detail = match (r.difference, r.ci95) {
                        (Some(x), Some([lo, hi])) => {
                            format!("{}: difference {x} [95% CI {lo}, {hi}]", r.verdict.as_str())
                        }
                        _ => r.verdict.as_str().to_string(),
                    };
                    let _ = writeln!(
                        out,
                        "{head}>\n      <system-out>{}</system-out>\n    </testcase>",
                        xml_escape(&detail)
                    );
                }
            }
            out.push_str("  </testsuite>\n");
        }
    }
    out.push_str("</testsuites>\n");
    out
}
