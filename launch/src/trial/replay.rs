//! What `predator replay` needs without IPC: which channels of a trial it republishes, and when
//! each message is due, paced by the recorded log times as the sensor paces a recording (a gap
//! longer than `max_gap` or a step back is skipped, never slept).

use std::time::Duration;

/// A channel of a trial that a replay can republish: a JSON channel written by `predator
/// record`, which names the iceoryx2 type in its metadata.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Replayable {
    /// The topic.
    pub topic: String,
    /// The iceoryx2 payload type name (the element's, for a slice).
    pub type_name: String,
    /// Whether samples are slices.
    pub slice: bool,
}

/// The replayable channel of `channel`, if it is one.
pub fn replayable(channel: &mcap::Channel<'_>) -> Option<Replayable> {
    if channel.message_encoding != "json" {
        return None;
    }
    Some(Replayable {
        topic: channel.topic.clone(),
        type_name: channel.metadata.get("iceoryx2_type")?.clone(),
        slice: channel.metadata.get("slice").is_some_and(|s| s == "true"),
    })
}

/// Topics a replay leaves out unless they are named: the runtime's own bookkeeping (each node's
/// counters, the readers' credits), which belongs to the processes that recorded it.
pub const NOT_BY_DEFAULT: &[&str] = &["runtime/stats", "dvs/credit"];

/// Which of the trial's replayable `channels` to replay: those `asked` (when none, all but
/// [`NOT_BY_DEFAULT`]), or the names asked for that the trial has not.
pub fn choose(asked: &[String], channels: &[Replayable]) -> Result<Vec<Replayable>, Vec<String>> {
    if asked.is_empty() {
        return Ok(channels
            .iter()
            .filter(|c| !NOT_BY_DEFAULT.contains(&c.topic.as_str()))
            .cloned()
            .collect());
    }
    let missing: Vec<String> = asked
        .iter()
        .filter(|a| !channels.iter().any(|c| &c.topic == *a))
        .cloned()
        .collect();
    if !missing.is_empty() {
        return Err(missing);
    }
    Ok(channels
        .iter()
        .filter(|c| asked.contains(&c.topic))
        .cloned()
        .collect())
}

/// When each message is due, from its log time.
#[derive(Debug, Clone)]
pub struct Pacer {
    speed: f64,
    max_gap_ns: u64,
    last_log_ns: Option<u64>,
    offset_ns: u64,
    /// Gaps longer than `max_gap`, and steps back, that were skipped.
    pub skipped_gaps: u64,
}

impl Pacer {
    /// A pacer at `speed` (1 is real time) that skips gaps longer than `max_gap`.
    pub fn new(speed: f64, max_gap: Duration) -> Self {
        Self {
            speed,
            max_gap_ns: max_gap.as_nanos() as u64,
            last_log_ns: None,
            offset_ns: 0,
            skipped_gaps: 0,
        }
    }

    /// Nanoseconds after the replay's start at which the message logged at `log_ns` is due.
    pub fn due(&mut self, log_ns: u64) -> u64 {
        let step = match self.last_log_ns {
            None => 0,
            Some(last) if log_ns < last || log_ns - last > self.max_gap_ns => {
                self.skipped_gaps += 1;
                0
            }
            Some(last) => log_ns - last,
        };
        self.last_log_ns = Some(log_ns);
        self.offset_ns += step;
        (self.offset_ns as f64 / self.speed) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn messages_are_due_at_their_log_times_scaled_by_the_speed_with_long_gaps_skipped() {
        let mut p = Pacer::new(2.0, Duration::from_secs(2));
        let due: Vec<u64> = [1000, 1010, 1030, 9000, 9010, 8000, 8020]
            .iter()
            .map(|ms| p.due(ms * MS))
            .collect();
        // 10 ms and 20 ms at 2x; the 7970 ms gap and the step back are not slept.
        assert_eq!(due, [0, 5, 15, 15, 20, 20, 30].map(|ms| ms * MS));
        assert_eq!(p.skipped_gaps, 2);
    }

    #[test]
    fn only_json_channels_of_the_recorder_are_replayed_and_unknown_names_are_refused() {
        let channel = |topic: &str, encoding: &str, ty: Option<&str>| mcap::Channel {
            id: 1,
            topic: topic.into(),
            schema: None,
            message_encoding: encoding.into(),
            metadata: ty
                .map(|t| [("iceoryx2_type".to_string(), t.to_string())].into())
                .unwrap_or_default(),
        };
        let a = replayable(&channel(
            "cnn/input",
            "json",
            Some("predator::v1::CnnInput"),
        ))
        .unwrap();
        assert!(!a.slice);
        assert!(replayable(&channel("cnn/input/image", "cdr", Some("x"))).is_none());
        assert!(replayable(&channel("other", "json", None)).is_none());
        let all = vec![
            a.clone(),
            Replayable {
                topic: "cnn/output".into(),
                type_name: "predator::v1::CnnOutput".into(),
                slice: false,
            },
        ];
        let mut with_stats = all.clone();
        with_stats.push(Replayable {
            topic: "runtime/stats".into(),
            type_name: "predator::v1::NodeStats".into(),
            slice: false,
        });
        assert_eq!(
            choose(&[], &with_stats).unwrap(),
            all,
            "no counters by default"
        );
        assert_eq!(
            choose(&["runtime/stats".into()], &with_stats)
                .unwrap()
                .len(),
            1
        );
        assert_eq!(choose(&["cnn/input".into()], &all).unwrap(), vec![a]);
        assert_eq!(
            choose(&["cnn/input".into(), "x/y".into()], &all).unwrap_err(),
            vec!["x/y".to_string()]
        );
    }
}
