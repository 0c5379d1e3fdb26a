//! JSON (`graspbench.report/v1`): the tables with every statistic of every cell.

use super::{Exporter, Table};

pub const REPORT_SCHEMA: &str = "graspbench.report/v1";

pub struct Json;

impl Exporter for Json {
    fn export(&self, tables: &[Table]) -> String {
        let doc = serde_json::json!({ "schema": REPORT_SCHEMA, "tables": tables });
        let mut s = serde_json::to_string_pretty(&doc).expect("tables serialise");
        s.push('\n');
        s
    }
}
