//! The progress line while the graph runs: a redrawn bar on a terminal, a
//! plain line every 5 s otherwise (logs of CI runs stay readable).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Interval of the plain progress lines when stdout is not a terminal.
pub const LINE_INTERVAL: Duration = Duration::from_secs(5);

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgressMode {
    /// Bar on a terminal, lines otherwise.
    Auto,
    /// Plain lines every [`LINE_INTERVAL`].
    Lines,
    /// Nothing but event lines.
    Off,
}

/// Progress display; event messages go through it so they do not tear the bar.
pub struct Progress {
    bar: Option<ProgressBar>,
    lines: bool,
    last_line: Option<Instant>,
    duration_s: f64,
}

impl Progress {
    /// A display for a run of `duration_s`.
    pub fn new(mode: ProgressMode, duration_s: f64) -> Self {
        let tty = std::io::stdout().is_terminal();
        let (bar, lines) = match mode {
            ProgressMode::Auto if tty => (Some(Self::make_bar(duration_s)), false),
            ProgressMode::Auto | ProgressMode::Lines => (None, true),
            ProgressMode::Off => (None, false),
        };
        Self {
            bar,
            lines,
            last_line: None,
            duration_s,
        }
    }

    fn make_bar(duration_s: f64) -> ProgressBar {
        let bar = ProgressBar::with_draw_target(
            Some((duration_s * 1000.0).round() as u64),
            ProgressDrawTarget::stdout(),
        );
        let style = ProgressStyle::with_template("{spinner} [{bar:30}] {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
        bar.set_style(style);
        bar
    }

    /// An event line (start, ready, restart, stop).
    pub fn println(&self, message: &str) {
        match &self.bar {
            Some(bar) if !bar.is_hidden() => bar.println(message),
            _ => println!("{message}"),
        }
    }

    /// Shows `elapsed` of the run plus `extra` (diagnostics from the hook).
    pub fn update(&mut self, elapsed: Duration, extra: Option<&str>) {
        let text = format!(
            "{:.1} / {:.1} s{}{}",
            elapsed.as_secs_f64(),
            self.duration_s,
            if extra.is_some() { "  " } else { "" },
            extra.unwrap_or("")
        );
        if let Some(bar) = &self.bar {
            bar.set_position((elapsed.as_secs_f64() * 1000.0) as u64);
            bar.set_message(text);
        } else if self.lines {
            let due = self.last_line.is_none_or(|t| t.elapsed() >= LINE_INTERVAL);
            if due {
                println!("[etna-deploy] {text}");
                self.last_line = Some(Instant::now());
            }
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
