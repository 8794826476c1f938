//! What the training loop reports while it runs, and a progress bar drawn on stderr.

use serde::{Deserialize, Serialize};
use std::io::Write;
use std::time::{Duration, Instant};

/// The state after one optimiser step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// The epoch, 1-based.
    pub epoch: usize,
    /// Epochs of the whole run.
    pub epochs: usize,
    /// Steps done in this epoch.
    pub step: usize,
    /// Steps of this epoch.
    pub steps: usize,
    /// Training throughput of this epoch so far (inputs per second).
    pub images_per_s: f64,
    /// Mean (class-weighted) loss of this epoch so far.
    pub loss: f64,
    /// Fraction of this epoch's inputs so far whose argmax was right, `0..=1`.
    pub accuracy: f64,
    /// The learning rate of the step.
    pub lr: f64,
}

/// The result of one epoch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpochReport {
    /// The epoch, 1-based.
    pub epoch: usize,
    /// Mean (class-weighted) training loss over the epoch.
    pub train_loss: f64,
    /// Training accuracy over the epoch (argmax while training), `0..=1`.
    pub train_accuracy: f64,
    /// Accuracy on the test split after the epoch, `0..=1`; `None` without a test split.
    pub test_accuracy: Option<f64>,
    /// Mean over the classes present in the test split of each class's accuracy, `0..=1`;
    /// `None` without a test split.
    pub test_balanced_accuracy: Option<f64>,
    /// Training throughput of the epoch (inputs per second).
    pub images_per_s: f64,
    /// Seconds the epoch's training took (without the test pass).
    pub seconds: f64,
}

/// Receives the training loop's reports.
pub trait Progress {
    /// After each optimiser step.
    fn step(&mut self, report: &StepReport);
    /// After each epoch (and its test pass).
    fn epoch(&mut self, report: &EpochReport);
}

/// Reports nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Progress for Silent {
    fn step(&mut self, _: &StepReport) {}
    fn epoch(&mut self, _: &EpochReport) {}
}

/// A one-line progress bar on stderr, redrawn at most every 200 ms, and one line per epoch.
#[derive(Debug)]
pub struct StderrBar {
    last: Option<Instant>,
}

impl Default for StderrBar {
    fn default() -> Self {
        Self::new()
    }
}

impl StderrBar {
    /// A bar that draws on the first step.
    pub fn new() -> Self {
        Self { last: None }
    }
}

/// Width of the bar in characters.
const BAR_WIDTH: usize = 24;

impl Progress for StderrBar {
    fn step(&mut self, r: &StepReport) {
        let now = Instant::now();
        if r.step < r.steps
            && self
                .last
                .is_some_and(|t| now.duration_since(t) < Duration::from_millis(200))
        {
            return;
        }
        self.last = Some(now);
        let filled = (r.step * BAR_WIDTH).checked_div(r.steps).unwrap_or(0);
        let bar: String = (0..BAR_WIDTH)
            .map(|i| if i < filled { '#' } else { '.' })
            .collect();
        let mut err = std::io::stderr().lock();
        // A failed write to stderr only loses the bar.
        let _ = write!(
            err,
            "\repoch {}/{} [{bar}] {}/{} {:.0} img/s loss {:.4} acc {:.1}% lr {:.2e} ",
            r.epoch,
            r.epochs,
            r.step,
            r.steps,
            r.images_per_s,
            r.loss,
            100.0 * r.accuracy,
            r.lr
        );
        let _ = err.flush();
    }

    fn epoch(&mut self, r: &EpochReport) {
        let test = match (r.test_accuracy, r.test_balanced_accuracy) {
            (Some(a), Some(b)) => {
                format!("test acc {:.1}% (balanced {:.1}%)", 100.0 * a, 100.0 * b)
            }
            _ => "no test split".to_owned(),
        };
        let _ = writeln!(
            std::io::stderr().lock(),
            "\repoch {} done: loss {:.4}, train acc {:.1}%, {test}, {:.0} img/s, {:.1} s{}",
            r.epoch,
            r.train_loss,
            100.0 * r.train_accuracy,
            r.images_per_s,
            r.seconds,
            " ".repeat(20)
        );
        self.last = None;
    }
}
