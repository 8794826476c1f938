//! A progress bar on stderr for long work: drawn only when stderr is a terminal, at most five
//! times a second, and cleared at the end.

use std::io::{IsTerminal, Write};
use std::time::Instant;

/// One bar.
pub struct ProgressBar {
    label: String,
    shown: bool,
    last: Option<Instant>,
}

impl ProgressBar {
    /// A bar titled `label`; silent when stderr is not a terminal (scripts, CI).
    pub fn new(label: impl Into<String>) -> Self {
        Self {
            label: label.into(),
            shown: std::io::stderr().is_terminal(),
            last: None,
        }
    }

    /// `done` of `total` with a note after the bar (nothing is drawn more often than 5 Hz).
    pub fn set(&mut self, done: f64, total: f64, note: &str) {
        if !self.shown || self.last.is_some_and(|t| t.elapsed().as_millis() < 200) {
            return;
        }
        self.last = Some(Instant::now());
        let fraction = if total > 0.0 {
            (done / total).clamp(0.0, 1.0)
        } else {
            0.0
        };
        const WIDTH: usize = 30;
        let filled = (fraction * WIDTH as f64).round() as usize;
        let bar: String = "#".repeat(filled) + &" ".repeat(WIDTH - filled);
        let _ = write!(
            std::io::stderr(),
            "\r{} [{bar}] {:5.1}% {note}\x1b[K",
            self.label,
            100.0 * fraction
        );
    }

    /// Clears the bar.
    pub fn finish(&mut self) {
        if self.shown && self.last.is_some() {
            let _ = write!(std::io::stderr(), "\r\x1b[K");
        }
        self.last = None;
    }
}
