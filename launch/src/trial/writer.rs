//! The MCAP file of a trial: one JSON channel per recorded service (its schema from the layout),
//! a `sensor_msgs/msg/Image` channel beside each service that holds pictures, the launch config
//! as an attachment, and per channel the messages, bytes and the samples lost before the
//! recorder saw them (gaps in each publisher's `seq`, as the runtime counts them). Chunks are
//! closed and flushed to the file at least every `flush_every`, so a recorder killed with
//! `kill -9` leaves a file that readers take up to its last complete chunk. No IPC here: the
//! command feeds it samples as bytes.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::io::{Seek, Write};
use std::time::Duration;

use predator_runtime::stats::SeqTracker;
use serde::Serialize;

use super::image::{Picture, IMAGE_SCHEMA, IMAGE_SCHEMA_NAME};
use super::json::{Shape, TopicJson};

/// The metadata record's name, and its `clock` value.
pub const METADATA_NAME: &str = "predator";

/// How the file is written.
#[derive(Debug, Clone, Copy)]
pub struct TrialOptions {
    /// Target uncompressed size of a chunk.
    pub chunk_bytes: u64,
    /// Longest time between two chunk ends (what a `kill -9` can lose).
    pub flush_every: Duration,
    /// zstd level (1 is fast; 0 is zstd's default).
    pub zstd_level: u32,
}

impl Default for TrialOptions {
    fn default() -> Self {
        Self {
            chunk_bytes: 4 * 1024 * 1024,
            flush_every: Duration::from_secs(1),
            zstd_level: 1,
        }
    }
}

/// What one channel holds.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// Messages written.
    pub messages: u64,
    /// Bytes of message data written (before compression).
    pub bytes: u64,
    /// Samples the publishers sent that the recorder never saw (gaps in `seq`).
    pub drops: u64,
    /// Samples seen but not written (malformed: shorter than their type, ragged slices, an image
    /// out of range).
    pub rejected: u64,
}

/// One channel in the summary.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ChannelSummary {
    /// The MCAP topic (the service's topic; `.../image` for pictures).
    pub topic: String,
    /// The schema's name.
    pub schema: String,
    /// The message encoding (`json`, `cdr`).
    pub encoding: String,
    /// What it holds.
    #[serde(flatten)]
    pub counts: Counts,
}

struct Channel {
    topic: String,
    schema: String,
    encoding: &'static str,
    id: u16,
    counts: Counts,
}

struct Recorded {
    json: TopicJson,
    channel: usize,
    picture: Option<(Picture, usize)>,
    publishers: HashMap<u128, SeqTracker>,
}

/// A channel the recorder writes itself: the launcher's log, the ROS 2 topics it heard.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogChannel(usize);

/// A sample to record.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// Which publisher sent it (its seq counts apart from the others').
    pub publisher: u128,
    /// Host time it was received (ns, `CLOCK_MONOTONIC`): the MCAP log time.
    pub received_ns: u64,
    /// The user header's bytes (empty when none).
    pub header: &'a [u8],
    /// The payload's bytes.
    pub payload: &'a [u8],
}

/// An MCAP trial being written to `W`.
pub struct TrialWriter<W: Write + Seek> {
    mcap: mcap::Writer<W>,
    options: TrialOptions,
    channels: Vec<Channel>,
    recorded: Vec<Recorded>,
    last_flush_ns: Option<u64>,
    bounds: Option<(u64, u64)>,
    scratch: Vec<u8>,
}

impl<W: Write + Seek> TrialWriter<W> {
    /// Starts the file.
    pub fn new(w: W, options: TrialOptions) -> Result<Self, mcap::McapError> {
        let mcap = mcap::WriteOptions::new()
            .profile("")
            .library(concat!("predator ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(options.zstd_level)
            // Compress on the recorder's own thread: no helper threads beside the stages.
            .compression_threads(0)
            .chunk_size(Some(options.chunk_bytes))
            .create(w)?;
        Ok(Self {
            mcap,
            options,
            channels: Vec::new(),
            recorded: Vec::new(),
            last_flush_ns: None,
            bounds: None,
            scratch: Vec::new(),
        })
    }

    fn channel(
        &mut self,
        topic: &str,
        schema: &str,
        schema_encoding: &str,
        schema_data: &[u8],
        encoding: &'static str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<usize, mcap::McapError> {
        let schema_id = self.mcap.add_schema(schema, schema_encoding, schema_data)?;
        let id = self
            .mcap
            .add_channel(schema_id, topic, encoding, metadata)?;
        self.channels.push(Channel {
            topic: topic.to_string(),
            schema: schema.to_string(),
            encoding,
            id,
            counts: Counts::default(),
        });
        Ok(self.channels.len() - 1)
    }

    /// Adds the service `topic` whose samples `json` encodes (and its image channel when its
    /// type holds a picture); returns its index for [`Self::record`].
    pub fn add_topic(&mut self, topic: &str, json: TopicJson) -> Result<usize, mcap::McapError> {
        let schema = serde_json::to_vec(&json.schema()).map_err(std::io::Error::other)?;
        let mut metadata = BTreeMap::new();
        metadata.insert("iceoryx2_type".to_string(), json.type_name.clone());
        let slice = matches!(json.shape, Shape::Slice { .. });
        metadata.insert("slice".to_string(), slice.to_string());
        let channel = self.channel(
            topic,
            &json.type_name,
            "jsonschema",
            &schema,
            "json",
            &metadata,
        )?;
        let picture = match &json.shape {
            Shape::Fixed(plan) => Picture::of(&json.type_name, plan),
            Shape::Slice { .. } => None,
        };
        let picture = match picture {
            Some(p) => {
                let image = self.channel(
                    &format!("{topic}/image"),
                    IMAGE_SCHEMA_NAME,
                    "ros2msg",
                    IMAGE_SCHEMA.as_bytes(),
                    "cdr",
                    &metadata,
                )?;
                Some((p, image))
            }
            None => None,
        };
        self.recorded.push(Recorded {
            json,
            channel,
            picture,
            publishers: HashMap::new(),
        });
        Ok(self.recorded.len() - 1)
    }

    /// Adds a JSON channel of the recorder's own (the launcher's log) with the JSON Schema
    /// `schema`; returns its channel for [`Self::log`].
    pub fn add_log(
        &mut self,
        topic: &str,
        schema: &serde_json::Value,
    ) -> Result<LogChannel, mcap::McapError> {
        let data = serde_json::to_vec(schema).map_err(std::io::Error::other)?;
        let name = schema["title"].as_str().unwrap_or(topic).to_string();
        let c = self.channel(topic, &name, "jsonschema", &data, "json", &BTreeMap::new())?;
        Ok(LogChannel(c))
    }

    /// Adds a channel of ROS 2 messages heard on a robot link, as rosbag2 writes one: the
    /// `ros2msg` schema `schema` of the type `schema_name`, CDR messages. Written with
    /// [`Self::log`].
    pub fn add_ros(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &str,
    ) -> Result<LogChannel, mcap::McapError> {
        let c = self.channel(
            topic,
            schema_name,
            "ros2msg",
            schema.as_bytes(),
            "cdr",
            &BTreeMap::new(),
        )?;
        Ok(LogChannel(c))
    }

    /// Counts `n` messages of `channel` that the recorder heard but could not keep up with.
    pub fn count_drops(&mut self, channel: LogChannel, n: u64) {
        self.channels[channel.0].counts.drops += n;
    }

    /// Writes one message (JSON, or CDR on a ROS 2 channel) on a channel of the recorder's
    /// own, logged and published at `now_ns`.
    pub fn log(
        &mut self,
        channel: LogChannel,
        now_ns: u64,
        message: &[u8],
    ) -> Result<(), mcap::McapError> {
        let sequence = self.channels[channel.0].counts.messages as u32;
        self.write(channel.0, sequence, now_ns, now_ns, message)
    }

    /// Attaches a file (the launch config) as it was at `now_ns`.
    pub fn attach(
        &mut self,
        name: &str,
        media_type: &str,
        data: &[u8],
        now_ns: u64,
    ) -> Result<(), mcap::McapError> {
        self.mcap.attach(&mcap::Attachment {
            log_time: now_ns,
            create_time: now_ns,
            name: name.to_string(),
            media_type: media_type.to_string(),
            data: Cow::Borrowed(data),
        })
    }

    /// Writes a metadata record.
    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), mcap::McapError> {
        self.mcap.write_metadata(&mcap::records::Metadata {
            name: name.to_string(),
            metadata: entries,
        })
    }

    fn write(
        &mut self,
        channel: usize,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<(), mcap::McapError> {
        let c = &mut self.channels[channel];
        self.mcap.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: c.id,
                sequence,
                log_time,
                publish_time,
            },
            data,
        )?;
        c.counts.messages += 1;
        c.counts.bytes += data.len() as u64;
        self.bounds = Some(match self.bounds {
            None => (log_time, log_time),
            Some((a, b)) => (a.min(log_time), b.max(log_time)),
        });
        Ok(())
    }

    /// Records one sample of the service `index`: its JSON message (and its picture), log time
    /// the receive time, publish time the sample's origin host time. Gaps in its publisher's
    /// `seq` are counted as drops; a malformed sample is counted as rejected.
    pub fn record(&mut self, index: usize, s: Sample<'_>) -> Result<(), mcap::McapError> {
        let r = &mut self.recorded[index];
        let stamp = r.json.stamp(s.header, s.payload);
        let (seq, origin_ns) = stamp.unwrap_or((0, s.received_ns));
        if stamp.is_some() {
            let gap = r.publishers.entry(s.publisher).or_default().observe(seq);
            self.channels[r.channel].counts.drops += gap;
            if let Some((_, image)) = r.picture {
                self.channels[image].counts.drops += gap;
            }
        }
        let mut out = std::mem::take(&mut self.scratch);
        out.clear();
        let channel = r.channel;
        let picture = r.picture;
        let encoded = r.json.encode(s.header, s.payload, &mut out);
        let result = match encoded {
            Ok(()) => self.write(channel, seq as u32, s.received_ns, origin_ns, &out),
            Err(e) => {
                tracing::debug!(error = %e, topic = %self.channels[channel].topic, "sample rejected");
                self.channels[channel].counts.rejected += 1;
                Ok(())
            }
        };
        self.scratch = out;
        result?;
        if let Some((picture, image)) = picture {
            match picture.encode(s.payload, origin_ns, &self.channels[channel].topic) {
                Some(cdr) => self.write(image, seq as u32, s.received_ns, origin_ns, &cdr)?,
                None => self.channels[image].counts.rejected += 1,
            }
        }
        self.tick(s.received_ns)
    }

    /// Ends the chunk and flushes the file when `flush_every` has passed since the last time.
    pub fn tick(&mut self, now_ns: u64) -> Result<(), mcap::McapError> {
        let last = *self.last_flush_ns.get_or_insert(now_ns);
        if now_ns.saturating_sub(last) >= self.options.flush_every.as_nanos() as u64 {
            self.mcap.flush()?;
            self.last_flush_ns = Some(now_ns);
        }
        Ok(())
    }

    /// What each channel holds so far.
    pub fn channels(&self) -> Vec<ChannelSummary> {
        self.channels
            .iter()
            .map(|c| ChannelSummary {
                topic: c.topic.clone(),
                schema: c.schema.clone(),
                encoding: c.encoding.to_string(),
                counts: c.counts.clone(),
            })
            .collect()
    }

    /// Log times of the first and the last message.
    pub fn bounds(&self) -> Option<(u64, u64)> {
        self.bounds
    }

    /// Writes the summary and the footer: the file is complete. Returns what each channel
    /// holds, and the stream.
    pub fn finish(mut self) -> Result<(Vec<ChannelSummary>, W), mcap::McapError> {
        self.mcap.finish()?;
        let channels = self.channels();
        Ok((channels, self.mcap.into_inner()))
    }

    /// The stream as a killed recorder leaves it: no summary, no footer, the open chunk not
    /// closed.
    #[cfg(test)]
    pub fn abandon(self) -> W {
        self.mcap.into_inner()
    }
}

#[cfg(test)]
#[path = "writer_tests.rs"]
mod tests;
