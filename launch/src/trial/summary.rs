//! What `predator record` says when it ends: per channel the messages, bytes and drops, the
//! services it could not record and why; one JSON object for scripts. No IPC here.

use std::fmt::Write as _;

use serde::Serialize;

use super::writer::ChannelSummary;

/// Which services were asked for: the topics given, or every predator topic the instance has.
/// `services` are the instance's topics. Returns the topics to record, or the names given that
/// the instance does not have.
pub fn select(
    asked: &[String],
    services: &[String],
    known: &[&str],
) -> Result<Vec<String>, Vec<String>> {
    if asked.is_empty() {
        return Ok(known
            .iter()
            .filter(|t| services.iter().any(|s| s == *t))
            .map(|t| (*t).to_string())
            .collect());
    }
    let missing: Vec<String> = asked
        .iter()
        .filter(|a| !services.contains(a))
        .cloned()
        .collect();
    if !missing.is_empty() {
        return Err(missing);
    }
    let mut topics: Vec<String> = Vec::new();
    for a in asked {
        if !topics.contains(a) {
            topics.push(a.clone());
        }
    }
    Ok(topics)
}

/// A service that was not recorded.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct NotRecorded {
    /// Its topic.
    pub topic: String,
    /// Why.
    pub why: String,
}

/// The summary of one recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordSummary {
    /// The MCAP file.
    pub file: String,
    /// The instance recorded.
    pub instance: String,
    /// Seconds recorded.
    pub seconds: f64,
    /// Size of the file, bytes.
    pub file_bytes: u64,
    /// Messages in all channels.
    pub messages: u64,
    /// Samples lost in all channels (the recorder did not keep up, or joined a stream late).
    pub drops: u64,
    /// Why the recording ended (`signal`, `duration`, `instance stopped`).
    pub ended_by: String,
    /// Each channel.
    pub channels: Vec<ChannelSummary>,
    /// Services not recorded.
    pub not_recorded: Vec<NotRecorded>,
}

impl RecordSummary {
    /// The summary of `channels`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        file: &str,
        instance: &str,
        seconds: f64,
        file_bytes: u64,
        ended_by: &str,
        channels: Vec<ChannelSummary>,
        not_recorded: Vec<NotRecorded>,
    ) -> Self {
        Self {
            file: file.to_string(),
            instance: instance.to_string(),
            seconds,
            file_bytes,
            messages: channels.iter().map(|c| c.counts.messages).sum(),
            // An image channel repeats its service's drops: count each service once.
            drops: channels
                .iter()
                .filter(|c| c.encoding == "json")
                .map(|c| c.counts.drops)
                .sum(),
            ended_by: ended_by.to_string(),
            channels,
            not_recorded,
        }
    }

    /// The text for people.
    pub fn text(&self) -> String {
        let mut out = String::new();
        // Writing to a String cannot fail.
        let _ = self.write_text(&mut out);
        out
    }

    fn write_text(&self, out: &mut String) -> std::fmt::Result {
        writeln!(
            out,
            "record: {:.1} s of instance `{}` into {} ({:.2} MB), ended by {}",
            self.seconds,
            self.instance,
            self.file,
            self.file_bytes as f64 / 1e6,
            self.ended_by
        )?;
        writeln!(
            out,
            "  {:<24} {:>9} {:>12} {:>8} {:>8}",
            "CHANNEL", "MESSAGES", "BYTES", "DROPS", "REJECTED"
        )?;
        for c in &self.channels {
            writeln!(
                out,
                "  {:<24} {:>9} {:>12} {:>8} {:>8}",
                c.topic, c.counts.messages, c.counts.bytes, c.counts.drops, c.counts.rejected
            )?;
        }
        if self.drops > 0 {
            writeln!(
                out,
                "  {} samples were published that the recorder never saw (DROPS)",
                self.drops
            )?;
        }
        for n in &self.not_recorded {
            writeln!(out, "  not recorded: {}: {}", n.topic, n.why)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::writer::Counts;
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| (*x).to_string()).collect()
    }

    #[test]
    fn by_default_every_known_topic_the_instance_has_is_recorded_in_flow_order() {
        let services = s(&["cnn/output", "my/own", "dvs/events"]);
        let known = ["dvs/events", "aps/frames", "cnn/output"];
        assert_eq!(
            select(&[], &services, &known).unwrap(),
            s(&["dvs/events", "cnn/output"])
        );
        assert_eq!(
            select(&s(&["my/own", "my/own"]), &services, &known).unwrap(),
            s(&["my/own"])
        );
        assert_eq!(
            select(&s(&["cnn/output", "nope"]), &services, &known).unwrap_err(),
            s(&["nope"])
        );
    }

    #[test]
    fn the_summary_counts_each_services_drops_once_and_says_what_was_lost() {
        let channel = |topic: &str, encoding: &str, drops| ChannelSummary {
            topic: topic.into(),
            schema: "s".into(),
            encoding: encoding.into(),
            counts: Counts {
                messages: 10,
                bytes: 100,
                drops,
                rejected: 0,
            },
        };
        let summary = RecordSummary::new(
            "t.mcap",
            "sim",
            2.0,
            1000,
            "signal",
            vec![
                channel("cnn/input", "json", 3),
                channel("cnn/input/image", "cdr", 3),
                channel("cnn/output", "json", 1),
            ],
            vec![NotRecorded {
                topic: "x/y".into(),
                why: "no layout".into(),
            }],
        );
        assert_eq!((summary.messages, summary.drops), (30, 4));
        let text = summary.text();
        assert!(text.contains("4 samples were published"), "{text}");
        assert!(text.contains("not recorded: x/y: no layout"), "{text}");
        let json = serde_json::to_value(&summary).unwrap();
        assert_eq!(json["channels"][0]["drops"], 3);
        assert_eq!(json["channels"][1]["topic"], "cnn/input/image");
    }
}
