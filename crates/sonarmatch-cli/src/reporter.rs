//! The command line's [`Reporter`]: progress bars on a terminal (hidden when stderr is
//! not one, or `SONARMATCH_NO_PROGRESS` is set) and messages on stderr.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use sonarmatch::progress::{Level, Progress, Reporter};

/// Bars and messages on stderr.
#[derive(Debug, Clone, Copy, Default)]
pub struct Terminal;

struct Bar(ProgressBar);

impl Progress for Bar {
    fn inc(&self, n: u64) {
        self.0.inc(n);
    }
    fn set_status(&self, status: &str) {
        self.0.set_message(status.to_string());
    }
}

impl Drop for Bar {
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}

impl Reporter for Terminal {
    fn progress(&self, label: &str, len: u64) -> Box<dyn Progress + '_> {
        let bar = ProgressBar::new(len);
        if std::env::var_os("SONARMATCH_NO_PROGRESS").is_some() {
            bar.set_draw_target(ProgressDrawTarget::hidden());
        }
        let style =
            ProgressStyle::with_template("{msg:>12} [{bar:30}] {pos}/{len} {per_sec} eta {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> ");
        bar.set_style(style);
        bar.set_message(label.to_string());
        Box::new(Bar(bar))
    }

    fn message(&self, level: Level, text: &str) {
        match level {
            Level::Info => eprintln!("{text}"),
            Level::Warning => eprintln!("warning: {text}"),
        }
    }
}
