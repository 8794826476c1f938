//! Hand-built AEDAT 3.1 files (dv-processing cannot write them): every packet type, every
//! error, and random bytes and mutated files that must never panic.

use predator_messages::{ApsFrame, DvsEvent};

use super::*;
use crate::packet::{ImuSample, Packet, SpecialEvent};

/// The header lines cAER writes for a DAVIS240C, without the magic and end lines.
pub(crate) const DAVIS240: &[&str] = &[
    "#Format: RAW",
    "#Source 1: DAVIS240C",
    "#Start-Time: 2017-03-13 15:43:12 (TZ+0100)",
];

/// A header of the magic line, `lines` and the end line.
pub(crate) fn header(lines: &[&str]) -> Vec<u8> {
    let mut out = b"#!AER-DAT3.1\r\n".to_vec();
    for line in lines {
        out.extend_from_slice(line.as_bytes());
        out.extend_from_slice(b"\r\n");
    }
    out.extend_from_slice(b"#!END-HEADER\r\n");
    out
}

/// A packet of `events` (each `size` bytes) of `event_type` with `overflow`.
pub(crate) fn packet(event_type: i16, size: usize, overflow: i32, events: &[Vec<u8>]) -> Vec<u8> {
    let n = events.len() as i32;
    let mut out = Vec::new();
    out.extend_from_slice(&event_type.to_le_bytes());
    out.extend_from_slice(&1i16.to_le_bytes());
    for field in [size as i32, 4, overflow, n, n, n] {
        out.extend_from_slice(&field.to_le_bytes());
    }
    for event in events {
        assert_eq!(event.len(), size);
        out.extend_from_slice(event);
    }
    out
}

fn words(words: &[u32]) -> Vec<u8> {
    words.iter().flat_map(|w| w.to_le_bytes()).collect()
}

pub(crate) fn polarity(t: i32, x: u32, y: u32, on: bool, valid: bool) -> Vec<u8> {
    words(&[
        x << 17 | y << 2 | u32::from(on) << 1 | u32::from(valid),
        t as u32,
    ])
}

fn imu6(t: i32, values: [f32; 7]) -> Vec<u8> {
    let mut out = words(&[1, t as u32]);
    out.extend(values.iter().flat_map(|v| v.to_le_bytes()));
    out
}

/// A frame event of `room` pixel bytes holding `w` x `h` pixels of `channels` 16-bit samples.
fn frame(
    times: [i32; 4],
    (w, h): (i32, i32),
    channels: u32,
    samples: &[u16],
    room: usize,
) -> Vec<u8> {
    let mut out = words(&[1 | channels << 1]);
    for field in times.into_iter().chain([w, h, 3, 4]) {
        out.extend_from_slice(&field.to_le_bytes());
    }
    out.extend(samples.iter().flat_map(|v| v.to_le_bytes()));
    out.resize(36 + room, 0);
    out
}

/// One packet of each type, with overflow and skipped events.
pub(crate) fn sample_file() -> Vec<u8> {
    let mut out = header(DAVIS240);
    out.extend(packet(
        1,
        8,
        0,
        &[
            polarity(5, 0, 0, true, true),
            polarity(6, 239, 179, false, true),
            polarity(7, 1, 1, true, false),
            polarity(8, 240, 0, true, true),
        ],
    ));
    out.extend(packet(1, 8, 3, &[polarity(9, 10, 20, false, true)]));
    out.extend(packet(
        0,
        8,
        0,
        &[words(&[2 << 1 | 1 | 0xAB << 8, 11]), words(&[0, 12])],
    ));
    out.extend(packet(
        3,
        36,
        0,
        &[imu6(13, [0.5, -1.0, 0.25, 1.0, 2.0, 3.0, 36.5])],
    ));
    // 3x2 grey, rows from the top: [1 2 3] [4 5 6] (10-bit values << 6), in a 4x2-sized event.
    let grey: Vec<u16> = (1..=6).map(|v| v << 6).collect();
    let rgb: Vec<u16> = [30u16, 60, 90, 3, 3, 0].iter().map(|v| v << 6).collect();
    out.extend(packet(
        2,
        36 + 16,
        0,
        &[
            frame([100, 200, 110, 190], (3, 2), 1, &grey, 16),
            frame([1, 2, 3, 4], (2, 1), 3, &rgb, 16),
        ],
    ));
    out.extend(packet(5, 4, 0, &[words(&[7])]));
    out
}

/// Everything a reader hands out.
#[derive(Debug, Default)]
struct All {
    events: Vec<DvsEvent>,
    frames: Vec<Box<ApsFrame>>,
    imu: Vec<ImuSample>,
    special: Vec<SpecialEvent>,
    errors: Vec<Aedat3Error>,
}

fn read_all(bytes: &[u8]) -> (All, Aedat3Stats) {
    let mut reader = Aedat3Reader::new(bytes).unwrap();
    let mut all = All::default();
    let mut packet = Packet::default();
    loop {
        match reader.next_packet(&mut packet) {
            Ok(true) => {
                all.events.extend_from_slice(&packet.events);
                all.frames.extend(packet.frames.iter().cloned());
                all.imu.extend_from_slice(&packet.imu);
                all.special.extend_from_slice(&packet.special);
            }
            Ok(false) => break,
            Err(e) => {
                assert!(packet.is_empty());
                all.errors.push(e);
            }
        }
    }
    (all, *reader.stats())
}

#[test]
fn every_packet_type() {
    let bytes = sample_file();
    let reader = Aedat3Reader::new(&bytes[..]).unwrap();
    let h = reader.header();
    assert_eq!(
        (h.version.as_str(), h.format.as_str(), h.width, h.height),
        ("3.1", "RAW", 240, 180)
    );
    assert_eq!(h.sources, [(1, "DAVIS240C".to_owned())]);
    assert_eq!(
        h.start_time.as_deref(),
        Some("2017-03-13 15:43:12 (TZ+0100)")
    );
    assert_eq!(h.body_offset, header(DAVIS240).len() as u64);

    let (all, stats) = read_all(&bytes);
    assert!(all.errors.is_empty(), "{:?}", all.errors);
    assert_eq!(
        all.events,
        [
            DvsEvent::new(5, 0, 179, true),
            DvsEvent::new(6, 239, 0, false),
            DvsEvent::new(3 << 31 | 9, 10, 159, false)
        ]
    );
    assert_eq!(
        all.special,
        [SpecialEvent {
            t_us: 11,
            address: 0xAB << 8 | 2 << 1 | 1
        }]
    );
    assert_eq!(
        all.imu,
        [ImuSample {
            t_us: 13,
            accel_g: [0.5, -1.0, 0.25],
            gyro_dps: [1.0, 2.0, 3.0],
            temperature_c: 36.5
        }]
    );
    assert_eq!(all.frames.len(), 2);
    let f = &all.frames[0];
    assert_eq!(
        (
            f.width,
            f.height,
            f.frame_start_t_us,
            f.exposure_start_t_us,
            f.exposure_end_t_us,
            f.frame_end_t_us
        ),
        (3, 2, 100, 110, 190, 200)
    );
    assert_eq!(
        &f.pixels[..6],
        &[4, 5, 6, 1, 2, 3],
        "row 0 is the bottom one"
    );
    assert_eq!(f.stamp.origin_t_us, 200);
    assert_eq!(
        &all.frames[1].pixels[..2],
        &[60, 2],
        "colour: the mean of three samples"
    );
    assert_eq!(
        stats.skipped,
        Aedat3Skips {
            invalid_events: 2,
            events_out_of_range: 1,
            packets_other_type: 1,
            ..Default::default()
        }
    );
    assert_eq!(
        (
            stats.packets,
            stats.dvs_events,
            stats.frames,
            stats.imu_samples,
            stats.special_events
        ),
        (6, 3, 2, 1, 1)
    );
    assert_eq!(stats.bytes_read, bytes.len() as u64);
}

#[test]
fn header_errors_and_size() {
    let open = |bytes: &[u8]| Aedat3Reader::new(bytes).unwrap_err();
    assert!(matches!(
        open(b"GIF89a and more bytes"),
        Aedat3Error::NotAedat3 { offset: 0, .. }
    ));
    assert!(matches!(
        open(b""),
        Aedat3Error::Truncated {
            what: "magic line",
            ..
        }
    ));
    assert!(matches!(
        open(b"#!AER-DAT3"),
        Aedat3Error::Truncated {
            what: "magic line",
            ..
        }
    ));
    for version in ["2.0", "4.0"] {
        let e = open(format!("#!AER-DAT{version}\r\n").as_bytes());
        assert!(
            matches!(&e, Aedat3Error::UnsupportedVersion { version: v, .. } if v == version),
            "{e}"
        );
    }
    let no_end = b"#!AER-DAT3.1\r\n#Format: RAW\r\n#Source 1: DAVIS240C\r\n";
    assert!(matches!(
        open(no_end),
        Aedat3Error::Truncated {
            offset: 50,
            packet: None,
            ..
        }
    ));
    let e = open(&header(&["#Format: RAW", "Source 1: DAVIS240C"]));
    assert!(
        matches!(e, Aedat3Error::InvalidHeaderLine { offset: 28 }),
        "{e}"
    );
    let e = open(&header(&["#Format: SerializedTS", "#Source 1: DAVIS240C"]));
    assert!(
        matches!(&e, Aedat3Error::UnsupportedFormat { format, offset: 14 } if format == "SerializedTS"),
        "{e}"
    );
    let unknown = header(&["#Source 1: DVXplorer"]);
    assert!(
        matches!(open(&unknown), Aedat3Error::MissingSize { offset } if offset == unknown.len() as u64)
    );
    let options = Aedat3Options {
        size: Some((640, 480)),
        ..Default::default()
    };
    let reader = Aedat3Reader::with_options(&unknown[..], options).unwrap();
    assert_eq!((reader.header().width, reader.header().height), (640, 480));
    let davis346 = header(&["#Source 2: DAVIS346B"]);
    assert_eq!(
        Aedat3Reader::new(&davis346[..]).unwrap().header().width,
        346
    );
    let mut long = b"#!AER-DAT3.1\r\n#".to_vec();
    long.resize(MAX_HEADER_BYTES as usize + 10, b'x');
    assert!(matches!(
        open(&long),
        Aedat3Error::HeaderTooLong { offset: 14, .. }
    ));
}

#[test]
fn packet_errors_name_the_packet_and_offset() {
    let base = header(DAVIS240);
    let good = packet(1, 8, 0, &[polarity(5, 1, 2, true, true)]);
    let second = (base.len() + good.len()) as u64;
    let with = |bad: &[u8]| [&base[..], &good, bad].concat();
    let first_error = |bytes: &[u8], options: Aedat3Options| {
        let mut reader = Aedat3Reader::with_options(bytes, options).unwrap();
        let mut packet = Packet::default();
        assert!(reader.next_packet(&mut packet).unwrap());
        let e = reader.next_packet(&mut packet).unwrap_err();
        assert!(!reader.next_packet(&mut packet).unwrap(), "ends after {e}");
        e
    };
    let e = first_error(&with(&[1, 0, 1, 0, 8]), Aedat3Options::default());
    assert!(
        matches!(
            e,
            Aedat3Error::Truncated {
                packet: Some(1),
                what: "packet header",
                available: 5,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(e.offset(), second);
    let mut cut = packet(1, 8, 0, &vec![polarity(5, 1, 2, true, true); 3]);
    cut.truncate(28 + 20);
    let e = first_error(&with(&cut), Aedat3Options::default());
    assert!(
        matches!(
            e,
            Aedat3Error::Truncated {
                packet: Some(1),
                what: "packet",
                needed: 52,
                available: 48,
                ..
            }
        ),
        "{e}"
    );
    let mut negative = packet(1, 8, 0, &[]);
    negative[16..20].copy_from_slice(&(-1i32).to_le_bytes());
    let e = first_error(&with(&negative), Aedat3Options::default());
    assert!(
        matches!(e, Aedat3Error::InvalidPacketHeader { packet: 1, .. }),
        "{e}"
    );
    let mut more = packet(1, 8, 0, &[]);
    more[20..24].copy_from_slice(&5i32.to_le_bytes());
    let e = first_error(&with(&more), Aedat3Options::default());
    assert!(
        e.to_string()
            .contains("eventNumber 5 exceeds eventCapacity 0"),
        "{e}"
    );
    let big = packet(1, 8, 0, &vec![polarity(1, 1, 1, true, true); 20]);
    let options = Aedat3Options {
        max_packet_bytes: 100,
        ..Default::default()
    };
    let e = first_error(&with(&big), options);
    assert!(
        matches!(
            e,
            Aedat3Error::PacketTooLarge {
                packet: 1,
                size: 160,
                limit: 100,
                event_type: 1,
                ..
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains(&format!("packet 1 at byte {second}")),
        "{e}"
    );
}

#[test]
fn invalid_packets_are_skipped() {
    let mut bytes = header(DAVIS240);
    bytes.extend(packet(1, 4, 0, &[words(&[1])]));
    bytes.extend(packet(3, 8, 0, &[words(&[1, 2])]));
    bytes.extend(packet(2, 40, 0, &[frame([0; 4], (3, 2), 1, &[], 4)]));
    bytes.extend(packet(
        2,
        36,
        0,
        &[
            frame([0; 4], (0, 2), 1, &[], 0),
            frame([0; 4], (1, 1), 2, &[], 0),
        ],
    ));
    // One frame more than a packet may hold, each 1x1: refused, not 17 full frames in memory.
    let tiny = vec![frame([0; 4], (1, 1), 1, &[64], 2); MAX_FRAMES_PER_PACKET + 1];
    bytes.extend(packet(2, 38, 0, &tiny));
    bytes.extend(packet(1, 8, 0, &[polarity(5, 1, 2, true, true)]));
    let (all, stats) = read_all(&bytes);
    assert_eq!(all.errors.len(), 4, "{:?}", all.errors);
    // Packet 3 is read: its frames are skipped, counted.
    for (e, packet) in all.errors.iter().zip([0, 1, 2, 4]) {
        assert!(
            matches!(e, Aedat3Error::InvalidPacket { .. }) && e.packet() == Some(packet),
            "{e}"
        );
    }
    assert!(
        all.errors[2]
            .to_string()
            .contains("does not fit its 40-byte event"),
        "{}",
        all.errors[2]
    );
    assert!(
        all.errors[3]
            .to_string()
            .contains("17 frames in one packet"),
        "{}",
        all.errors[3]
    );
    assert!(all.frames.is_empty());
    assert_eq!(all.events.len(), 1);
    assert_eq!(
        (
            stats.invalid_packets,
            stats.skipped.frames_bad_size,
            stats.skipped.frames_unsupported_channels
        ),
        (4, 1, 1)
    );
}
