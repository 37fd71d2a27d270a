//! Progress display on stderr: a bar on a terminal, or plain lines a batch job's log
//! can keep (`--progress auto|bar|plain|none`).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{IsTerminal, Write};
use std::time::Duration;

/// Shows anything only once a render is expected to take more than this.
const SHOW_AFTER: Duration = Duration::from_millis(800);

/// Seconds between two plain progress lines.
const PLAIN_EVERY: Duration = Duration::from_secs(5);

/// How progress is shown (`--progress`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// A bar when stderr is a terminal, plain lines otherwise.
    Auto,
    /// An updating bar.
    Bar,
    /// One line every few seconds: samples done, rate and ETA.
    Plain,
    /// Nothing.
    None,
}

impl Mode {
    /// Parses a `--progress` value.
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "auto" => Mode::Auto,
            "bar" => Mode::Bar,
            "plain" => Mode::Plain,
            "none" => Mode::None,
            _ => return None,
        })
    }

    /// `Auto` decided for this process's stderr.
    fn resolved(self) -> Self {
        match self {
            Mode::Auto if std::io::stderr().is_terminal() => Mode::Bar,
            Mode::Auto => Mode::Plain,
            m => m,
        }
    }
}

/// Progress over samples per pixel, shown lazily.
pub struct Progress {
    mode: Mode,
    bar: Option<ProgressBar>,
    total: u64,
    /// When the last plain line was written (`None`: none yet).
    last_line: Option<Duration>,
}

impl Progress {
    /// Progress towards `total` samples per pixel, shown as `mode` says.
    pub fn new(total: u32, mode: Mode) -> Self {
        Self {
            mode: mode.resolved(),
            bar: None,
            total: total as u64,
            last_line: None,
        }
    }

    /// Reports `done` samples after `elapsed`; shows progress once the whole render is
    /// expected to take more than a moment.
    pub fn update(&mut self, done: u32, elapsed: Duration) {
        let rate = done as f64 / elapsed.as_secs_f64().max(1e-9);
        let remaining = Duration::try_from_secs_f64(
            (self.total.saturating_sub(done as u64)) as f64 / rate.max(1e-9),
        )
        .unwrap_or(Duration::MAX);
        match self.mode {
            Mode::None | Mode::Auto => {}
            Mode::Bar => {
                if self.bar.is_none() {
                    if elapsed.saturating_add(remaining) < SHOW_AFTER {
                        return;
                    }
                    let bar = ProgressBar::with_draw_target(
                        Some(self.total),
                        ProgressDrawTarget::stderr(),
                    );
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
            Mode::Plain => {
                let due = match self.last_line {
                    None => elapsed.saturating_add(remaining) >= SHOW_AFTER,
                    Some(t) => elapsed >= t + PLAIN_EVERY,
                };
                if due && (done as u64) < self.total {
                    self.last_line = Some(elapsed);
                    let line = plain_line(done, self.total, elapsed, rate, remaining);
                    let _ = writeln!(std::io::stderr(), "{line}");
                }
            }
        }
    }

    /// Removes the bar.
    pub fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

/// `progress: 12/64 spp (18%), 3.10 spp/s, 4.0 s elapsed, eta 17 s`.
fn plain_line(done: u32, total: u64, elapsed: Duration, rate: f64, eta: Duration) -> String {
    let percent = 100.0 * done as f64 / total.max(1) as f64;
    format!(
        "progress: {done}/{total} spp ({percent:.0}%), {rate:.2} spp/s, {:.1} s elapsed, eta {:.0} s",
        elapsed.as_secs_f64(),
        eta.as_secs_f64()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_lines_say_done_rate_and_eta() {
        let line = plain_line(12, 64, Duration::from_secs(4), 3.0, Duration::from_secs(17));
        assert_eq!(
            line,
            "progress: 12/64 spp (19%), 3.00 spp/s, 4.0 s elapsed, eta 17 s"
        );
        assert_eq!(Mode::parse("plain"), Some(Mode::Plain));
        assert_eq!(Mode::parse("loud"), None);
        assert_eq!(Mode::Bar.resolved(), Mode::Bar);
    }
}
