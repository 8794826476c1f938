//! Replay of a recording as the sensor stage: parameters and their checks. The pacing is in
//! [`crate::pacing`], the decoding in [`crate::recording`]; `node.rs` puts them together.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::check_range;
use predator_runtime::ParamError;

/// Parameters of `source = "aedat"`: replay a recording, AEDAT 2.0 (jAER, as PRED18 ships),
/// 3.1 or 4.0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplayParams {
    /// The recording; relative paths are taken from the launch config's folder. Required.
    pub path: PathBuf,
    /// What paces the replay. Default [`Pacing::Recording`].
    pub pacing: Pacing,
    /// Playback speed with [`Pacing::Recording`]: 1 = real time, 2 = twice as fast. Default 1.0.
    pub speed: f64,
    /// With [`Pacing::Recording`]: the longest gap between consecutive timestamps waited out,
    /// in seconds of recording time, `0.001..=86400`; a longer gap (a paused camera, a corrupt
    /// timestamp hours ahead) and any step back in time is logged once and skipped, never
    /// slept. Default 2.0.
    pub max_gap_s: f64,
    /// With [`Pacing::Pipeline`]: batches that may be published past the slowest stage reading
    /// them, `1..=16` (below a reader's 32-batch buffer, so none is lost). Default 4.
    pub max_in_flight_batches: u64,
    /// Recording time to skip at the start, in seconds. Default 0.
    pub start_offset_s: f64,
    /// Start again at the end (with `start_offset_s`; a file cut short ends at the cut),
    /// instead of ending the stream. A decode error ends the stream whatever this says.
    /// Default false.
    pub loop_playback: bool,
    /// Most events in one published batch. Default 8192 (the message's limit).
    pub max_events_per_batch: usize,
    /// Longest time span of one batch, in ms of recording time. Default 1.0.
    pub max_batch_span_ms: f64,
    /// Hold the replay until this many readers (stages, probes) are connected to the event
    /// output, so a replay is reproducible: the stages see it from its first event. 0 = start
    /// at once. Default 1.
    pub wait_for_readers: usize,
    /// Start anyway after this many seconds of waiting for readers. Default 10.
    pub wait_timeout_s: f64,
    /// TargetLabeler file published as ground truth beside the events (relative to the launch
    /// config's folder). Default: `<recording>-targets.txt` beside the recording, if it exists.
    pub labels: Option<PathBuf>,
}

impl Default for ReplayParams {
    fn default() -> Self {
        Self {
            path: PathBuf::new(),
            pacing: Pacing::Recording,
            speed: 1.0,
            max_gap_s: 2.0,
            max_in_flight_batches: 4,
            start_offset_s: 0.0,
            loop_playback: false,
            max_events_per_batch: predator_messages::MAX_EVENTS_PER_BATCH,
            max_batch_span_ms: 1.0,
            wait_for_readers: 1,
            wait_timeout_s: 10.0,
            labels: None,
        }
    }
}

/// What paces a replay.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pacing {
    /// The recording's timestamps, at `speed` times real time.
    #[default]
    Recording,
    /// As fast as the pipeline takes it: the next batch goes when every stage reading the events
    /// (each publishes how far it has got on `dvs/credit`) is at most `max_in_flight_batches`
    /// behind. Probes do not count. Nothing is lost, whatever the machine's speed.
    Pipeline,
}

/// Why a path parameter is refused.
#[derive(Debug, Clone, Copy, thiserror::Error)]
#[non_exhaustive]
pub enum PathProblem {
    /// No path was given.
    #[error("a recording to replay is required")]
    Required,
    /// Nothing is there, or it is not a file.
    #[error("no such file")]
    Missing,
}

impl ReplayParams {
    /// [`Self::max_gap_s`] in µs.
    pub fn max_gap_us(&self) -> i64 {
        (self.max_gap_s * 1e6).round() as i64
    }

    /// Checks the numbers.
    pub fn validate(&self) -> Result<(), ParamError> {
        check_range("speed", self.speed, 0.001, 1000.0)?;
        check_range("max_gap_s", self.max_gap_s, 0.001, 86_400.0)?;
        check_range(
            "max_in_flight_batches",
            self.max_in_flight_batches as f64,
            1.0,
            16.0,
        )?;
        check_range("start_offset_s", self.start_offset_s, 0.0, 1e9)?;
        check_range(
            "max_events_per_batch",
            self.max_events_per_batch as f64,
            1.0,
            predator_messages::MAX_EVENTS_PER_BATCH as f64,
        )?;
        check_range("max_batch_span_ms", self.max_batch_span_ms, 0.001, 1000.0)?;
        check_range("wait_for_readers", self.wait_for_readers as f64, 0.0, 8.0)?;
        check_range("wait_timeout_s", self.wait_timeout_s, 0.0, 3600.0)
    }

    /// Checks that the recording (and a labels file, when named) exists, resolving a relative
    /// `path` against `base` (the launch config's folder); the resolved paths replace them.
    pub fn resolve(&mut self, base: &Path) -> Result<(), ParamError> {
        if self.path.as_os_str().is_empty() {
            return Err(ParamError::unusable("path", "\"\"", PathProblem::Required));
        }
        self.path = predator_runtime::resolve_file("path", base, &self.path)?;
        self.labels = match &self.labels {
            Some(l) => Some(predator_runtime::resolve_file("labels", base, l)?),
            None => crate::labels::beside(&self.path),
        };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_replay_needs_an_existing_recording_and_sane_numbers() {
        let dir = std::env::temp_dir().join(format!("predator-replay-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("r.aedat"), b"#!AER-DAT2.0\r\n").unwrap();
        let mut p = ReplayParams::default();
        let e = p.resolve(&dir).unwrap_err();
        assert_eq!(
            e.to_string(),
            "path = \"\": a recording to replay is required"
        );
        p.path = "nope.aedat".into();
        let e = p.resolve(&dir).unwrap_err();
        assert!(e.to_string().ends_with("nope.aedat: no such file"), "{e}");
        p.path = "r.aedat".into();
        type Set = fn(&mut ReplayParams);
        let table: [(Set, &str); 5] = [
            (|p| p.speed = 0.0, "speed"),
            (|p| p.max_gap_s = 0.0, "max_gap_s"),
            (|p| p.max_gap_s = f64::NAN, "max_gap_s"),
            (|p| p.max_in_flight_batches = 0, "max_in_flight_batches"),
            (|p| p.max_in_flight_batches = 17, "max_in_flight_batches"),
        ];
        for (set, parameter) in table {
            let mut bad = p.clone();
            set(&mut bad);
            assert_eq!(bad.validate().unwrap_err().parameter(), parameter);
        }
        p.validate().unwrap();
        p.resolve(&dir).unwrap();
        assert!(p.path.is_absolute());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
