//! What `predator recording info` says of an MCAP trial: its channels with their schemas and
//! message counts, its time span, its attachments and metadata, and, for a file that lost its
//! end (a recorder killed with `kill -9`), how far it reads. No IPC here.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::Serialize;

/// The magic every MCAP file starts with.
pub const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Whether `head` (a file's first bytes) starts an MCAP file.
pub fn is_mcap(head: &[u8]) -> bool {
    head.starts_with(MAGIC)
}

/// One channel of an MCAP file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ChannelInfo {
    /// The topic.
    pub topic: String,
    /// The schema's name (empty when none).
    pub schema: String,
    /// The schema's encoding (`jsonschema`, `ros2msg`).
    pub schema_encoding: String,
    /// The messages' encoding (`json`, `cdr`).
    pub message_encoding: String,
    /// Messages on it.
    pub messages: u64,
}

/// What an MCAP file holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct McapInfo {
    /// The file.
    pub path: String,
    /// `mcap`.
    pub format: &'static str,
    /// Messages in all.
    pub messages: u64,
    /// Log time of the first message, ns.
    pub start_ns: Option<u64>,
    /// Log time of the last message, ns.
    pub end_ns: Option<u64>,
    /// From the first message to the last, s.
    pub duration_s: f64,
    /// The channels, by topic.
    pub channels: Vec<ChannelInfo>,
    /// Names of the attachments (the launch config).
    pub attachments: Vec<String>,
    /// The metadata records, by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// For a file without its summary and footer (cut short): where reading stopped, and why.
    pub truncated: Option<String>,
}

/// Reads what the MCAP file `bytes` (named `path`) holds: from its summary when it has one,
/// else by reading every record up to the first one that is not whole.
pub fn read(path: &str, bytes: &[u8]) -> Result<McapInfo, mcap::McapError> {
    if !is_mcap(bytes) {
        return Err(mcap::McapError::BadMagic);
    }
    match mcap::Summary::read(bytes) {
        Ok(Some(summary)) if summary.stats.is_some() => from_summary(path, bytes, &summary),
        _ => Ok(by_scan(path, bytes)),
    }
}

fn channel_info(c: &mcap::Channel<'_>, messages: u64) -> ChannelInfo {
    let (schema, schema_encoding) = c
        .schema
        .as_ref()
        .map(|s| (s.name.clone(), s.encoding.clone()))
        .unwrap_or_default();
    ChannelInfo {
        topic: c.topic.clone(),
        schema,
        schema_encoding,
        message_encoding: c.message_encoding.clone(),
        messages,
    }
}

fn from_summary(
    path: &str,
    bytes: &[u8],
    summary: &mcap::Summary,
) -> Result<McapInfo, mcap::McapError> {
    let stats = summary.stats.clone().unwrap_or_default();
    let mut channels: Vec<ChannelInfo> = summary
        .channels
        .values()
        .map(|c| {
            let n = stats
                .channel_message_counts
                .get(&c.id)
                .copied()
                .unwrap_or(0);
            channel_info(c, n)
        })
        .collect();
    channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    let mut metadata = BTreeMap::new();
    for index in &summary.metadata_indexes {
        let m = mcap::read::metadata(bytes, index)?;
        metadata.insert(m.name, m.metadata);
    }
    let span =
        (stats.message_count > 0).then_some((stats.message_start_time, stats.message_end_time));
    Ok(McapInfo {
        path: path.to_string(),
        format: "mcap",
        messages: stats.message_count,
        start_ns: span.map(|s| s.0),
        end_ns: span.map(|s| s.1),
        duration_s: span.map_or(0.0, |(a, b)| b.saturating_sub(a) as f64 / 1e9),
        channels,
        attachments: summary
            .attachment_indexes
            .iter()
            .map(|a| a.name.clone())
            .collect(),
        metadata,
        truncated: None,
    })
}

fn by_scan(path: &str, bytes: &[u8]) -> McapInfo {
    let options = mcap::read::Options::IgnoreEndMagic.into();
    let mut counts: BTreeMap<String, (ChannelInfo, u64)> = BTreeMap::new();
    let mut span: Option<(u64, u64)> = None;
    let mut truncated = None;
    let mut messages = 0u64;
    match mcap::MessageStream::new_with_options(bytes, options) {
        Ok(stream) => {
            for m in stream {
                match m {
                    Ok(m) => {
                        messages += 1;
                        span = Some(span.map_or((m.log_time, m.log_time), |(a, b)| {
                            (a.min(m.log_time), b.max(m.log_time))
                        }));
                        counts
                            .entry(m.channel.topic.clone())
                            .or_insert_with(|| (channel_info(&m.channel, 0), 0))
                            .1 += 1;
                    }
                    Err(e) => {
                        truncated = Some(e.to_string());
                        break;
                    }
                }
            }
        }
        Err(e) => truncated = Some(e.to_string()),
    }
    let mut attachments = Vec::new();
    let mut metadata = BTreeMap::new();
    if let Ok(records) = mcap::read::LinearReader::new_with_options(bytes, options) {
        for r in records {
            match r {
                Ok(mcap::records::Record::Attachment { header, .. }) => {
                    attachments.push(header.name.clone())
                }
                Ok(mcap::records::Record::Metadata(m)) => {
                    metadata.insert(m.name, m.metadata);
                }
                Ok(_) => {}
                Err(_) => break,
            }
        }
    }
    // A file that read to its end without a summary is whole, only unindexed.
    McapInfo {
        path: path.to_string(),
        format: "mcap",
        messages,
        start_ns: span.map(|s| s.0),
        end_ns: span.map(|s| s.1),
        duration_s: span.map_or(0.0, |(a, b)| b.saturating_sub(a) as f64 / 1e9),
        channels: counts
            .into_values()
            .map(|(mut c, n)| {
                c.messages = n;
                c
            })
            .collect(),
        attachments,
        metadata,
        truncated: truncated.or_else(|| Some("no summary or footer".to_string())),
    }
}

/// The text `recording info` prints.
pub fn text(i: &McapInfo) -> String {
    let mut out = String::new();
    // Writing to a String cannot fail.
    let _ = write_text(&mut out, i);
    out
}

fn write_text(out: &mut String, i: &McapInfo) -> std::fmt::Result {
    writeln!(out, "{}: MCAP", i.path)?;
    writeln!(
        out,
        "  {} messages in {} channels over {:.3} s",
        i.messages,
        i.channels.len(),
        i.duration_s
    )?;
    if let Some(why) = &i.truncated {
        writeln!(out, "  cut short (read up to the last whole chunk): {why}")?;
    }
    writeln!(
        out,
        "  {:<24} {:>9}  {:<10} {:<32} SCHEMA ENCODING",
        "TOPIC", "MESSAGES", "ENCODING", "SCHEMA"
    )?;
    for c in &i.channels {
        writeln!(
            out,
            "  {:<24} {:>9}  {:<10} {:<32} {}",
            c.topic, c.messages, c.message_encoding, c.schema, c.schema_encoding
        )?;
    }
    if !i.attachments.is_empty() {
        writeln!(out, "  attachments: {}", i.attachments.join(", "))?;
    }
    for (name, entries) in &i.metadata {
        let list: Vec<String> = entries.iter().map(|(k, v)| format!("{k}={v}")).collect();
        writeln!(out, "  metadata {name}: {}", list.join(" "))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::io::Cursor;

    use super::super::json::TopicJson;
    use super::super::writer::{Sample, TrialOptions, TrialWriter};
    use super::*;

    fn trial(samples: u64, finish: bool) -> Vec<u8> {
        let mut w = TrialWriter::new(Cursor::new(Vec::new()), TrialOptions::default()).unwrap();
        let t = predator_messages::topic::info("cnn/output").unwrap();
        let json = TopicJson::new(t.name, t.payload_type, None, false).unwrap();
        let out = w.add_topic("cnn/output", json).unwrap();
        w.attach("launch.toml", "application/toml", b"x = 1\n", 0)
            .unwrap();
        let payload = vec![0u8; core::mem::size_of::<predator_messages::CnnOutput>()];
        for k in 0..samples {
            let s = Sample {
                publisher: 1,
                received_ns: 1_000_000_000 + k * 10_000_000,
                header: &[],
                payload: &payload,
            };
            w.record(out, s).unwrap();
        }
        if finish {
            w.finish().unwrap().1.into_inner()
        } else {
            w.abandon().into_inner()
        }
    }

    #[test]
    fn info_of_a_whole_trial_comes_from_its_summary() {
        let bytes = trial(201, true);
        let i = read("t.mcap", &bytes).unwrap();
        assert_eq!(i.messages, 201);
        assert_eq!(i.duration_s, 2.0);
        assert_eq!(i.channels.len(), 1);
        assert_eq!(i.channels[0].messages, 201);
        assert_eq!(i.channels[0].schema, "predator::v1::CnnOutput");
        assert_eq!(i.channels[0].schema_encoding, "jsonschema");
        assert_eq!(i.attachments, ["launch.toml"]);
        assert!(i.truncated.is_none());
        assert!(text(&i).contains("cnn/output"));
    }

    #[test]
    fn info_of_a_killed_trial_reads_up_to_its_last_whole_chunk() {
        // Chunks close every second: samples up to 2 s (k = 100) are in whole chunks.
        let bytes = trial(150, false);
        let i = read("t.mcap", &bytes).unwrap();
        assert_eq!(i.messages, 101);
        assert_eq!(i.channels[0].messages, 101);
        assert!(i.truncated.is_some());
        assert_eq!(i.attachments, ["launch.toml"]);
        assert!(text(&i).contains("cut short"), "{}", text(&i));
        assert!(read("x", b"not an mcap").is_err());
    }
}
