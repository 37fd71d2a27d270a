//! Progress display: a bar on stderr for renders longer than a moment.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::time::Duration;

/// Shows a bar only once a render is expected to take more than this.
const SHOW_AFTER: Duration = Duration::from_millis(800);

/// A lazily shown progress bar over samples per pixel.
pub struct Progress {
    bar: Option<ProgressBar>,
    total: u64,
    quiet: bool,
}

impl Progress {
    /// A bar for `total` samples per pixel; `quiet` suppresses it.
    pub fn new(total: u32, quiet: bool) -> Self {
        Self {
            bar: None,
            total: total as u64,
            quiet,
        }
    }

    /// Reports `done` samples after `elapsed`; shows the bar when the remaining time
    /// estimate exceeds a moment.
    pub fn update(&mut self, done: u32, elapsed: Duration) {
        if self.quiet {
            return;
        }
        if self.bar.is_none() {
            let remaining =
                elapsed.mul_f64((self.total as f64 / done.max(1) as f64 - 1.0).max(0.0));
            if elapsed + remaining < SHOW_AFTER {
                return;
            }
            let bar = ProgressBar::with_draw_target(Some(self.total), ProgressDrawTarget::stderr());
            bar.set_style(
                ProgressStyle::with_template(
                    "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} spp (eta {eta})",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            self.bar = Some(bar);
        }
        if let Some(b) = &self.bar {
            b.set_position(done as u64);
        }
    }

    /// Removes the bar.
    pub fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}
