//! predator's AEDAT 4.0 reader against files that dv-processing (iniVation's own library)
//! writes, in every compression: event for event, frame for frame, IMU sample and trigger.
//!
//! `tests/py/write_aedat4.py` writes the files and the data it gave dv-processing as JSON in
//! DV's conventions (origin top-left); this test converts those to jAER's itself and compares.

mod common;
// The decoders' mutation helpers (the crate keeps them private to its tests).
#[path = "../src/test_support.rs"]
#[allow(dead_code)]
mod test_support;

use std::ops::ControlFlow;

use common::{int, FrameData};
use predator_messages::DvsEvent;
use predator_sensor::aedat4::{Aedat4Reader, Compression, ParallelOptions, StreamKind};
use predator_sensor::{ImuSample, Packet, SpecialEvent};
use serde_json::Value;

/// What the script handed to dv-processing, turned to what predator should read.
struct Expected {
    width: u16,
    height: u16,
    events: Vec<DvsEvent>,
    /// (times: frame start, exposure start, exposure end, frame end; width; height; pixels in
    /// jAER order on the 10-bit scale).
    frames: Vec<FrameData>,
    imu: Vec<ImuSample>,
    triggers: Vec<SpecialEvent>,
}

fn float(v: &Value) -> f32 {
    v.as_f64().expect("a number") as f32
}

fn expected(json: &Value) -> Expected {
    let width = int(&json["width"]) as u16;
    let height = int(&json["height"]) as u16;
    let events = common::dv_events(&json["events"], height);
    let frames = common::dv_frames(&json["frames"]);
    let imu = json["imu"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| ImuSample {
            t_us: int(&s["t"]),
            accel_g: [0, 1, 2].map(|i| float(&s["accel"][i])),
            gyro_dps: [0, 1, 2].map(|i| float(&s["gyro"][i])),
            temperature_c: float(&s["temperature"]),
        })
        .collect();
    let triggers = json["triggers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| SpecialEvent {
            t_us: int(&t[0]),
            address: int(&t[1]) as u32,
        })
        .collect();
    Expected {
        width,
        height,
        events,
        frames,
        imu,
        triggers,
    }
}

/// Everything one read of a file gave.
#[derive(Default)]
struct Read {
    events: Vec<DvsEvent>,
    frames: Vec<FrameData>,
    imu: Vec<ImuSample>,
    triggers: Vec<SpecialEvent>,
}

impl Read {
    fn take(&mut self, packet: &Packet) {
        self.events.extend_from_slice(&packet.events);
        for f in &packet.frames {
            self.frames.push(common::frame_data(f));
            assert_eq!(f.stamp.origin_t_us, f.frame_end_t_us);
        }
        self.imu.extend_from_slice(&packet.imu);
        self.triggers.extend_from_slice(&packet.special);
    }
}

fn check(name: &str, got: &Read, want: &Expected) {
    common::check_events(name, &got.events, &want.events);
    common::check_frames(name, &got.frames, &want.frames);
    assert_eq!(got.imu, want.imu, "{name}: IMU samples");
    assert_eq!(got.triggers, want.triggers, "{name}: triggers");
}

#[test]
fn reads_what_dv_processing_writes() {
    let Some(python) = common::peer_python() else {
        return;
    };
    let dir = common::TempDir::new("dv-interop");
    let out = dir.0.to_str().expect("a UTF-8 temporary path");
    common::run_script(&python, &common::script("write_aedat4.py"), &[out]);
    let json: Value =
        serde_json::from_slice(&std::fs::read(dir.0.join("expected.json")).unwrap()).unwrap();
    let want = expected(&json);
    assert!(want.events.len() >= 5000 && want.frames.len() == 3 && want.imu.len() == 25);

    let files = [
        ("NONE", Compression::None),
        ("LZ4", Compression::Lz4),
        ("LZ4_HIGH", Compression::Lz4High),
        ("ZSTD", Compression::Zstd),
        ("ZSTD_HIGH", Compression::ZstdHigh),
    ];
    for (name, compression) in files {
        let bytes = std::fs::read(dir.0.join(format!("{name}.aedat4"))).unwrap();
        let mut reader = Aedat4Reader::new(&bytes[..]).unwrap();
        let header = reader.header().clone();
        assert_eq!(header.compression, compression, "{name}");
        let events = header
            .first_of(StreamKind::Events)
            .expect("an event stream");
        assert_eq!(events.size, Some((want.width, want.height)), "{name}");
        assert_eq!(events.source, "DAVIS346_test");
        assert!(header.first_of(StreamKind::Frames).is_some());
        assert!(
            header.data_table_position.is_some(),
            "{name}: dv-processing finishes the file"
        );

        let mut got = Read::default();
        let mut packet = Packet::default();
        while reader.next_packet(&mut packet).unwrap() {
            got.take(&packet);
        }
        check(name, &got, &want);
        let stats = *reader.stats();
        assert_eq!(stats.skipped.events_out_of_range, 0);
        assert_eq!(stats.invalid_packets, 0);
        assert_eq!(stats.bytes_read, header.data_table_position.unwrap());
        assert!(stats.packets > 10, "{name}: several packets per stream");

        // The file itself: its workers read the packets at their offsets.
        let file = std::fs::File::open(dir.0.join(format!("{name}.aedat4"))).unwrap();
        let mut reader = Aedat4Reader::new(file).unwrap();
        let mut parallel = Read::default();
        reader
            .for_each_parallel(
                ParallelOptions {
                    workers: 3,
                    ahead: 6,
                },
                |_, packet| {
                    parallel.take(packet);
                    ControlFlow::Continue(())
                },
            )
            .unwrap();
        check(&format!("{name} in parallel"), &parallel, &want);
        assert_eq!(*reader.stats(), stats, "{name}: the same stats in parallel");

        survive_mutations(&bytes, compression as u64);
    }
}

/// Reads 200 mutants of `bytes` (bytes changed, bits flipped, cut short) to their end: errors
/// are fine, panics are not.
fn survive_mutations(bytes: &[u8], seed: u64) {
    let mut rng = test_support::Rng(0x9E37_79B9_7F4A_7C15 ^ seed);
    for _ in 0..200 {
        let mut mutant = bytes.to_vec();
        test_support::mutate(&mut rng, &mut mutant);
        let Ok(mut reader) = Aedat4Reader::new(&mutant[..]) else {
            continue;
        };
        let mut packet = Packet::default();
        for _ in 0..100_000 {
            if let Ok(false) = reader.next_packet(&mut packet) {
                break;
            }
        }
    }
}
