use core::mem::{offset_of, size_of};
use std::io::Cursor;

use predator_messages::{topic, CnnInput, CnnOutput, Stamp};

use super::*;

const SECOND: u64 = 1_000_000_000;

fn output_bytes(seq: u64, origin_ns: u64) -> Vec<u8> {
    let mut b = vec![0u8; size_of::<CnnOutput>()];
    let stamp = offset_of!(CnnOutput, stamp);
    b[stamp + offset_of!(Stamp, seq)..][..8].copy_from_slice(&seq.to_ne_bytes());
    b[stamp + offset_of!(Stamp, origin_host_ns)..][..8].copy_from_slice(&origin_ns.to_ne_bytes());
    b
}

fn input_bytes(seq: u64, side: u16) -> Vec<u8> {
    let mut b = vec![0u8; size_of::<CnnInput>()];
    let stamp = offset_of!(CnnInput, stamp);
    b[stamp + offset_of!(Stamp, seq)..][..8].copy_from_slice(&seq.to_ne_bytes());
    b[offset_of!(CnnInput, side)..][..2].copy_from_slice(&side.to_ne_bytes());
    b
}

fn topic_json(name: &str) -> TopicJson {
    let t = topic::info(name).unwrap();
    TopicJson::new(t.name, t.payload_type, t.header_type, t.slice).unwrap()
}

fn writer() -> TrialWriter<Cursor<Vec<u8>>> {
    TrialWriter::new(Cursor::new(Vec::new()), TrialOptions::default()).unwrap()
}

fn sample<'a>(publisher: u128, received_ns: u64, payload: &'a [u8]) -> Sample<'a> {
    Sample {
        publisher,
        received_ns,
        header: &[],
        payload,
    }
}

#[test]
fn gaps_in_each_publishers_seq_are_counted_as_drops_of_its_channel() {
    let mut w = writer();
    let out = w.add_topic("cnn/output", topic_json("cnn/output")).unwrap();
    // Publisher 1 sends 0, 1, 4 (2 lost); publisher 2 sends 10, 11 (none lost) and then
    // restarts at 0 (a restart, not a loss).
    for (publisher, seq) in [(1, 0), (1, 1), (2, 10), (1, 4), (2, 11), (2, 0)] {
        let b = output_bytes(seq, 5);
        w.record(out, sample(publisher, SECOND + seq, &b)).unwrap();
    }
    let (channels, _) = w.finish().unwrap();
    assert_eq!(channels.len(), 1);
    assert_eq!(channels[0].topic, "cnn/output");
    assert_eq!(channels[0].counts.messages, 6);
    assert_eq!(channels[0].counts.drops, 2);
    assert_eq!(channels[0].counts.rejected, 0);
}

#[test]
fn a_finished_trial_holds_schemas_channels_times_and_the_attachment() {
    let mut w = writer();
    let out = w.add_topic("cnn/output", topic_json("cnn/output")).unwrap();
    let input = w.add_topic("cnn/input", topic_json("cnn/input")).unwrap();
    w.attach("launch.toml", "application/toml", b"name = \"x\"\n", 1)
        .unwrap();
    w.metadata(
        METADATA_NAME,
        BTreeMap::from([("instance".into(), "x".into())]),
    )
    .unwrap();
    for k in 0..5u64 {
        w.record(out, sample(1, 2 * SECOND + k, &output_bytes(k, 77 + k)))
            .unwrap();
        w.record(input, sample(1, 2 * SECOND + k, &input_bytes(k, 36)))
            .unwrap();
    }
    // A side out of range: the JSON channel keeps it, the image channel counts it rejected.
    w.record(input, sample(1, 3 * SECOND, &input_bytes(5, 999)))
        .unwrap();
    // A sample shorter than its type is rejected, not written.
    w.record(out, sample(1, 3 * SECOND, &[0u8; 16])).unwrap();
    let (channels, _) = w.finish().unwrap();
    let by_topic = |t: &str| channels.iter().find(|c| c.topic == t).unwrap().clone();
    assert_eq!(by_topic("cnn/output").counts.messages, 5);
    assert_eq!(by_topic("cnn/output").counts.rejected, 1);
    assert_eq!(by_topic("cnn/input").counts.messages, 6);
    let image = by_topic("cnn/input/image");
    assert_eq!((image.counts.messages, image.counts.rejected), (5, 1));
    assert_eq!(
        (image.schema.as_str(), image.encoding.as_str()),
        ("sensor_msgs/msg/Image", "cdr")
    );
}

#[test]
fn the_file_reads_back_with_its_summary_and_every_message() {
    let mut w = writer();
    let out = w.add_topic("cnn/output", topic_json("cnn/output")).unwrap();
    w.attach("launch.toml", "application/toml", b"name = \"x\"\n", 1)
        .unwrap();
    for k in 0..5u64 {
        w.record(out, sample(1, 2 * SECOND + k, &output_bytes(k, 77 + k)))
            .unwrap();
    }
    let bytes = w.finish().unwrap().1.into_inner();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let stats = summary.stats.unwrap();
    assert_eq!(stats.message_count, 5);
    assert_eq!(stats.attachment_count, 1);
    let channel = summary.channels.values().next().unwrap();
    assert_eq!(channel.topic, "cnn/output");
    assert_eq!(channel.message_encoding, "json");
    let schema = channel.schema.as_ref().unwrap();
    assert_eq!(schema.encoding, "jsonschema");
    let schema: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
    assert_eq!(schema["title"], "predator::v1::CnnOutput");
    let messages: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert_eq!(messages.len(), 5);
    for (k, m) in messages.iter().enumerate() {
        assert_eq!(m.log_time, 2 * SECOND + k as u64, "log time: received");
        assert_eq!(
            m.publish_time,
            77 + k as u64,
            "publish time: origin host time"
        );
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        assert_eq!(v["stamp"]["seq"], k as u64);
    }
}

/// Reads messages of a file with no footer until the first record that is not whole, as a
/// reader of a killed recording does.
fn readable(bytes: &[u8]) -> (Vec<u64>, bool) {
    let stream =
        mcap::MessageStream::new_with_options(bytes, mcap::read::Options::IgnoreEndMagic.into())
            .unwrap();
    let mut seqs = Vec::new();
    for m in stream {
        match m {
            Ok(m) => seqs.push(u64::from(m.sequence)),
            Err(_) => return (seqs, true),
        }
    }
    (seqs, false)
}

#[test]
fn a_killed_recorder_leaves_every_chunk_closed_before_its_last_flush_readable() {
    let mut w = writer();
    let out = w.add_topic("cnn/output", topic_json("cnn/output")).unwrap();
    // 100 samples a second for 3.5 s: chunks close at 1, 2 and 3 s; the last half second is
    // in an open chunk when the recorder dies.
    for k in 0..350u64 {
        let b = output_bytes(k, k);
        w.record(out, sample(1, SECOND + k * SECOND / 100, &b))
            .unwrap();
    }
    let bytes = w.abandon().into_inner();
    let (seqs, cut) = readable(&bytes);
    assert!(cut, "the open chunk is not whole");
    // The flush at 3 s comes with the sample of 3 s (k = 300), which is already in the
    // chunk it closes.
    assert_eq!(seqs, (0..=300).collect::<Vec<_>>());
}
