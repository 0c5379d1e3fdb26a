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

/// The Markdown table of one run, as `eval` and `demo` print it.
pub fn markdown_summary(s: &RunSummary) -> String {
    use export::Exporter;
    export::Markdown.export(&export::tables(&[(s.inputs.object_set(), s)]))
}
