//! Progress bars on stderr (indicatif), hidden with `--quiet` or when stderr is not a terminal.

use indicatif::{ProgressBar, ProgressStyle};

/// A progress bar over `total` units (points, frames, settings) with a message.
pub fn bar(total: u64, message: &str, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template(
            "{msg:>12} [{elapsed_precise}] {wide_bar} {human_pos}/{human_len} ({per_sec}, eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_message(message.to_string());
    // Only draw for work longer than a second.
    pb.enable_steady_tick(std::time::Duration::from_millis(1000));
    pb
}

/// Terminal bars for the library's [`orchard::progress::Progress`] reports.
pub struct Bars {
    quiet: bool,
}

impl Bars {
    /// Bars on stderr, or nothing when `quiet`.
    pub fn new(quiet: bool) -> Self {
        Bars { quiet }
    }
}

impl orchard::progress::Progress for Bars {
    fn stage(&self, total: u64, label: &str) -> Box<dyn orchard::progress::ProgressStage> {
        Box::new(BarStage(bar(total, label, self.quiet)))
    }
}

/// One bar, cleared when the stage ends.
struct BarStage(ProgressBar);

impl orchard::progress::ProgressStage for BarStage {
    fn advance(&self, units: u64) {
        self.0.inc(units);
    }
}

impl Drop for BarStage {
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}
