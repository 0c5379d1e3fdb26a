//! Progress bars on a terminal, nothing in a pipe (indicatif hides itself when stderr
//! is not a terminal); warnings always go to stderr.

use indicatif::{ProgressBar, ProgressStyle};

pub struct Bar {
    bar: ProgressBar,
}

impl Bar {
    pub fn new(label: &str) -> Bar {
        let bar = ProgressBar::hidden();
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix} {bar:40} {pos}/{len} grasps {per_sec} eta {eta}",
            )
            .expect("valid template"),
        );
        bar.set_prefix(label.to_string());
        Bar { bar }
    }
}

impl harness::pipeline::Progress for Bar {
    fn start(&self, total: u64, done: u64) {
        self.bar
            .set_draw_target(indicatif::ProgressDrawTarget::stderr());
        self.bar.set_length(total);
        self.bar.set_position(done);
    }

    fn advance(&self, n: u64) {
        self.bar.inc(n);
    }

    fn warn(&self, message: &str) {
        self.bar.suspend(|| eprintln!("warning: {message}"));
    }

    fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
