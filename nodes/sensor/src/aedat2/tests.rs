//! Round trips through the writer, packet limits, and garbage that must never panic.

use crate::test_support::Rng;
use std::io::{self, Read};

use predator_messages::{ApsFrame, DvsEvent, Stamp, APS_MAX_PIXELS};

use super::*;
use crate::packet::{ImuSample, Packet, SpecialEvent};

/// Everything a reader gave out, and how it ended.
#[derive(Debug, Default)]
pub(super) struct Collected {
    pub events: Vec<DvsEvent>,
    pub frames: Vec<Box<ApsFrame>>,
    pub imu: Vec<ImuSample>,
    pub special: Vec<SpecialEvent>,
    pub error: Option<Aedat2Error>,
    pub stats: Aedat2Stats,
}

/// Drains `reader`, `max_events` at a time.
pub(super) fn drain<R: Read>(mut reader: Aedat2Reader<R>, max_events: usize) -> Collected {
    let mut all = Collected::default();
    let mut packet = Packet::default();
    loop {
        match reader.next_packet(max_events, &mut packet) {
            Ok(true) => {
                assert!(packet.frames.len() <= 1);
                assert!(
                    packet.events.len() + packet.imu.len() + packet.special.len()
                        <= max_events.max(1)
                );
                all.events.extend_from_slice(&packet.events);
                all.frames.append(&mut packet.frames);
                all.imu.extend_from_slice(&packet.imu);
                all.special.extend_from_slice(&packet.special);
            }
            Ok(false) => break,
            Err(error) => {
                all.error = Some(error);
                assert!(
                    !reader.next_packet(max_events, &mut packet).unwrap(),
                    "ends after an error"
                );
                break;
            }
        }
    }
    all.stats = *reader.stats();
    all
}

/// Reads `bytes` completely.
pub(super) fn read_all(bytes: &[u8]) -> (Aedat2Header, Collected) {
    let reader = Aedat2Reader::new(bytes).expect("header");
    let header = reader.header().clone();
    (header, drain(reader, 1000))
}

/// A frame of `chip` whose pixels follow `value(x, y)`.
fn frame_of(chip: Chip, times: [i64; 4], value: impl Fn(usize, usize) -> u16) -> Box<ApsFrame> {
    let (w, h) = (usize::from(chip.width()), usize::from(chip.height()));
    let mut frame = Box::new(ApsFrame {
        stamp: Stamp::default(),
        frame_start_t_us: times[0],
        exposure_start_t_us: times[1],
        exposure_end_t_us: times[2],
        frame_end_t_us: times[3],
        width: chip.width(),
        height: chip.height(),
        reserved: 0,
        pixels: [0; APS_MAX_PIXELS],
    });
    for y in 0..h {
        for x in 0..w {
            frame.pixels[y * w + x] = value(x, y);
        }
    }
    frame
}

fn assert_same_frame(a: &ApsFrame, b: &ApsFrame) {
    assert_eq!((a.width, a.height), (b.width, b.height));
    assert_eq!(
        (
            a.frame_start_t_us,
            a.exposure_start_t_us,
            a.exposure_end_t_us,
            a.frame_end_t_us
        ),
        (
            b.frame_start_t_us,
            b.exposure_start_t_us,
            b.exposure_end_t_us,
            b.frame_end_t_us
        )
    );
    let n = usize::from(a.width) * usize::from(a.height);
    assert!(a.pixels[..n] == b.pixels[..n], "pixels differ");
}

#[test]
fn dvs_events_round_trip() {
    let events: Vec<DvsEvent> = (0..5000u32)
        .map(|i| {
            DvsEvent::new(
                i64::from(i) * 3,
                (i * 7 % 240) as u16,
                (i * 13 % 180) as u16,
                i % 3 == 0,
            )
        })
        .chain([
            DvsEvent::new(20_000, 0, 0, true),
            DvsEvent::new(20_001, 239, 179, false),
        ])
        .collect();
    let mut writer = Aedat2Writer::new(Vec::new()).unwrap();
    writer.write_events(&events).unwrap();
    assert_eq!(writer.records_written(), events.len() as u64);
    let bytes = writer.finish().unwrap();
    let (header, all) = read_all(&bytes);
    assert_eq!(
        (
            header.chip,
            header.width,
            header.height,
            header.version.as_str()
        ),
        (Chip::Davis240, 240, 180, "2.0")
    );
    assert_eq!(header.chip_name, "eu.seebetter.ini.chips.davis.DAVIS240C");
    assert!(header.has_end_line);
    assert_eq!(header.lines, 7);
    assert_eq!(header.body_offset as usize, bytes.len() - events.len() * 8);
    assert_eq!(all.events, events);
    assert!(all.error.is_none());
    assert_eq!(all.stats.dvs_events, events.len() as u64);
    assert_eq!(all.stats.records, events.len() as u64);
    assert_eq!(all.stats.bytes_read, bytes.len() as u64);
    assert_eq!(all.stats.skipped.total(), 0);
    assert_eq!(all.stats.backwards_timestamps, 0);
}

#[test]
fn aps_frames_imu_and_special_events_round_trip() {
    let first = frame_of(Chip::Davis240, [1000, 1500, 9000, 9800], |x, y| {
        ((x * 31 + y * 17) % 1024) as u16
    });
    let second = frame_of(Chip::Davis240, [20_000, 20_000, 20_000, 20_000], |x, y| {
        if (x + y) % 2 == 0 {
            0
        } else {
            1023
        }
    });
    let imu = [
        ImuSample::from_raw(500, [8192, -8192, 100, -340, 655, -655, 32767]),
        ImuSample::from_raw(15_000, [i16::MIN, 0, 1, 2, 3, 4, 5]),
    ];
    let special = SpecialEvent {
        t_us: 600,
        address: address::SPECIAL_BIT | 0x2A,
    };
    let mut writer = Aedat2Writer::new(Vec::new()).unwrap();
    writer.write_event(&DvsEvent::new(100, 1, 2, true)).unwrap();
    writer.write_imu(&imu[0]).unwrap();
    writer.write_special(&special).unwrap();
    writer.write_frame(&first).unwrap();
    writer
        .write_event(&DvsEvent::new(10_000, 3, 4, false))
        .unwrap();
    writer.write_imu(&imu[1]).unwrap();
    writer.write_frame(&second).unwrap();
    let bytes = writer.finish().unwrap();
    let (_, all) = read_all(&bytes);
    assert!(all.error.is_none(), "{:?}", all.error);
    assert_eq!(
        all.events,
        [
            DvsEvent::new(100, 1, 2, true),
            DvsEvent::new(10_000, 3, 4, false)
        ]
    );
    assert_eq!(all.imu, imu);
    assert_eq!(all.special, [special]);
    assert_eq!(all.frames.len(), 2);
    assert_same_frame(&all.frames[0], &first);
    assert_same_frame(&all.frames[1], &second);
    assert_eq!(all.frames[0].stamp.origin_t_us, 9800);
    assert_eq!(all.stats.frames, 2);
    assert_eq!(all.stats.imu_samples, 2);
    assert_eq!(all.stats.special_events, 1);
    assert_eq!(all.stats.skipped.total(), 0);
    assert_eq!(all.stats.incomplete_frames, 0);
}

#[test]
fn davis346_round_trip() {
    let frame = frame_of(Chip::Davis346, [0, 10, 20, 30], |x, y| {
        ((x + 2 * y) % 1000) as u16
    });
    let mut writer = Aedat2Writer::with_chip(Vec::new(), Chip::Davis346).unwrap();
    writer
        .write_event(&DvsEvent::new(5, 345, 259, true))
        .unwrap();
    writer.write_frame(&frame).unwrap();
    let (header, all) = read_all(&writer.finish().unwrap());
    assert_eq!(
        (header.chip, header.width, header.height),
        (Chip::Davis346, 346, 260)
    );
    assert_eq!(all.events, [DvsEvent::new(5, 345, 259, true)]);
    assert_same_frame(&all.frames[0], &frame);
}

#[test]
fn timestamps_wrapping_across_2_pow_31_round_trip() {
    let base = i64::from(i32::MAX) - 2_000;
    let mut events: Vec<DvsEvent> = (0..100)
        .map(|i| DvsEvent::new(base + i * 50, 1, 1, true))
        .collect();
    // Past the next wrap too (2^31 + 2^32), in steps below 2^31.
    for t in [
        base + 1_500_000_000,
        base + 3_000_000_000,
        base + (1 << 32) + 10,
        base + (1 << 32) + 2_500,
    ] {
        events.push(DvsEvent::new(t, 2, 2, false));
    }
    let mut writer = Aedat2Writer::new(Vec::new()).unwrap();
    writer.write_events(&events).unwrap();
    let (_, all) = read_all(&writer.finish().unwrap());
    assert_eq!(all.events, events);
    assert_eq!(all.stats.timestamp_wraps, 2);
    assert_eq!(all.stats.backwards_timestamps, 0);
}

#[test]
fn packets_respect_their_limits() {
    let frame = frame_of(Chip::Davis240, [0, 0, 0, 0], |_, _| 7);
    let mut writer = Aedat2Writer::new(Vec::new()).unwrap();
    for i in 0..10 {
        writer.write_event(&DvsEvent::new(i, 0, 0, true)).unwrap();
    }
    writer.write_frame(&frame).unwrap();
    writer.write_frame(&frame).unwrap();
    writer.write_imu(&ImuSample::from_raw(20, [0; 7])).unwrap();
    let bytes = writer.finish().unwrap();
    let mut reader = Aedat2Reader::new(&bytes[..]).unwrap();
    let mut packet = Packet::default();
    let mut sizes = Vec::new();
    while reader.next_packet(4, &mut packet).unwrap() {
        sizes.push((packet.events.len(), packet.frames.len(), packet.imu.len()));
    }
    assert_eq!(
        sizes,
        [(4, 0, 0), (4, 0, 0), (2, 1, 0), (0, 1, 0), (0, 0, 1)]
    );
    assert!(packet.is_empty());
    assert!(!reader.next_packet(4, &mut packet).unwrap());
    // max_events = 0 counts as 1.
    let all = drain(Aedat2Reader::new(&bytes[..]).unwrap(), 0);
    assert_eq!(
        (all.events.len(), all.frames.len(), all.imu.len()),
        (10, 2, 1)
    );
}

/// Hands out one byte per read.
struct OneByte<'a>(&'a [u8]);

impl Read for OneByte<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let Some((&first, rest)) = self.0.split_first() else {
            return Ok(0);
        };
        match buf.first_mut() {
            Some(slot) => {
                *slot = first;
                self.0 = rest;
                Ok(1)
            }
            None => Ok(0),
        }
    }
}

#[test]
fn a_reader_that_gives_one_byte_at_a_time_reads_the_same() {
    let mut writer = Aedat2Writer::new(Vec::new()).unwrap();
    let events: Vec<_> = (0..300)
        .map(|i| DvsEvent::new(i, (i % 240) as u16, 5, true))
        .collect();
    writer.write_events(&events).unwrap();
    let bytes = writer.finish().unwrap();
    let all = drain(Aedat2Reader::new(OneByte(&bytes)).unwrap(), 64);
    assert_eq!(all.events, events);
}

#[test]
fn the_writer_refuses_what_it_cannot_write() {
    let mut writer = Aedat2Writer::new(Vec::new()).unwrap();
    let err = writer
        .write_event(&DvsEvent::new(0, 240, 0, true))
        .unwrap_err();
    assert!(matches!(
        err,
        Aedat2WriteError::CoordinateOutOfRange {
            x: 240,
            y: 0,
            width: 240,
            height: 180
        }
    ));
    assert!(writer.write_event(&DvsEvent::new(0, 0, 180, true)).is_err());
    let mut small = frame_of(Chip::Davis240, [0; 4], |_, _| 0);
    small.width = 100;
    assert!(matches!(
        writer.write_frame(&small).unwrap_err(),
        Aedat2WriteError::FrameSize { width: 100, .. }
    ));
    let bright = frame_of(Chip::Davis240, [0; 4], |x, y| {
        if (x, y) == (5, 6) {
            1024
        } else {
            0
        }
    });
    let err = writer.write_frame(&bright).unwrap_err();
    assert!(
        matches!(
            err,
            Aedat2WriteError::PixelOutOfRange {
                x: 5,
                y: 6,
                value: 1024,
                max: 1023
            }
        ),
        "{err}"
    );
    let wild = ImuSample {
        accel_g: [0.0, 0.0, 4.5],
        ..ImuSample::default()
    };
    assert!(matches!(
        writer.write_imu(&wild).unwrap_err(),
        Aedat2WriteError::ImuOutOfRange {
            quantity: "accel_z",
            ..
        }
    ));
    for address in [0, address::APS_FLAG | address::SPECIAL_BIT] {
        let err = writer
            .write_special(&SpecialEvent { t_us: 0, address })
            .unwrap_err();
        assert!(matches!(err, Aedat2WriteError::SpecialAddress { .. }));
    }
    assert_eq!(
        writer.records_written(),
        0,
        "nothing of a refused item is written"
    );
}

/// Drains any bytes as a reader would, checking what comes out.
fn check_garbage(bytes: &[u8], options: Aedat2Options) {
    let Ok(reader) = Aedat2Reader::with_options(bytes, options) else {
        return;
    };
    let (w, h) = (reader.header().width, reader.header().height);
    let all = drain(reader, 97);
    assert!(all
        .events
        .iter()
        .all(|e| e.x < w && e.y < h && e.polarity <= 1));
    assert!(all.frames.iter().all(|f| (f.width, f.height) == (w, h)));
    assert!(all.stats.bytes_read <= bytes.len() as u64);
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let header = b"#!AER-DAT2.0\r\n# AEChip: DAVIS240C\r\n";
    let chip = Aedat2Options {
        chip: Some(Chip::Davis240),
        ..Aedat2Options::default()
    };
    for round in 0..2000 {
        let len = (rng.next() % 600) as usize;
        let mut body: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
        // Bias some buffers towards the interesting words: APS, IMU, '#', line ends.
        if round % 3 == 0 {
            for (i, byte) in body.iter_mut().enumerate() {
                if i % 8 == 0 {
                    *byte = [0x80, 0x8F, 0xC0, b'#', 0x23, b'\r', b'\n', 0xFF]
                        [(rng.next() % 8) as usize];
                }
            }
        }
        check_garbage(&body, Aedat2Options::default());
        check_garbage(&body, chip);
        let mut with_header = header.to_vec();
        with_header.extend_from_slice(&body);
        check_garbage(&with_header, Aedat2Options::default());
    }
}

#[test]
fn whole_frames_of_random_reads_never_panic() {
    let mut rng = Rng(42);
    let mut bytes = b"#!AER-DAT2.0\r\n# AEChip: DAVIS240C\r\n#End Of ASCII Header\r\n".to_vec();
    for _ in 0..200_000 {
        let x = (rng.next() % 250) as u16;
        let y = (rng.next() % 190) as u16;
        let word = match rng.next() % 8 {
            0 => address::aps_word(0, 179, address::READOUT_RESET, 900),
            1 => address::aps_word(239, 0, address::READOUT_SIGNAL, 100),
            2 => address::imu_word((rng.next() % 8) as u8, rng.next() as i16),
            3 => address::dvs_word(x, y, true),
            _ => address::aps_word(x, y, (rng.next() % 4) as u32, rng.next() as u16),
        };
        bytes.extend_from_slice(&word.to_be_bytes());
        bytes.extend_from_slice(&(rng.next() as i32).to_be_bytes());
    }
    let (_, all) = read_all(&bytes);
    assert!(all.error.is_none());
    assert!(
        all.stats.frames > 0 && all.stats.skipped.total() > 0 && all.stats.backwards_timestamps > 0
    );
}
