//! CSV: a row per (protocol, object set, method); per figure its mean, standard
//! deviation and 95% bootstrap interval, units in the column names (as `grasps.csv`).

use super::{Exporter, Table};

pub struct Csv;

impl Exporter for Csv {
    fn export(&self, tables: &[Table]) -> String {
        let mut keys: Vec<&'static str> = Vec::new();
        for t in tables {
            for c in &t.columns {
                if !keys.contains(&c.key) {
                    keys.push(c.key);
                }
            }
        }
        let mut w = csv::Writer::from_writer(Vec::new());
        let mut header: Vec<String> = [
            "protocol",
            "protocol_version",
            "object_set",
            "method",
            "n",
            "n_failed",
        ]
        .map(String::from)
        .to_vec();
        for k in &keys {
            for suffix in ["", "_std", "_ci95_lo", "_ci95_hi"] {
                header.push(format!("{k}{suffix}"));
            }
        }
        header.push("graspbench_version".into());
        w.write_record(&header).expect("in memory");
        let num = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
        for t in tables {
            for r in &t.rows {
                let mut rec = vec![
                    t.protocol.clone(),
                    t.protocol_version.to_string(),
                    r.object_set.clone(),
                    r.method.clone(),
                    r.n.to_string(),
                    r.n_failed.to_string(),
                ];
                for k in &keys {
                    let s = t
                        .columns
                        .iter()
                        .position(|c| c.key == *k)
                        .and_then(|i| r.cells[i].as_ref());
                    rec.push(num(s.and_then(|s| s.mean)));
                    rec.push(num(s.and_then(|s| s.std)));
                    rec.push(num(s.and_then(|s| s.ci95).map(|c| c[0])));
                    rec.push(num(s.and_then(|s| s.ci95).map(|c| c[1])));
                }
                rec.push(t.versions.join(" "));
                w.write_record(&rec).expect("in memory");
            }
        }
        String::from_utf8(w.into_inner().expect("in memory")).expect("utf-8")
    }
}
