//! Tiny valid files built by hand: every kind of packet, every compression, the parallel mode.

use std::io::{Cursor, Write};
use std::ops::ControlFlow;

use flatbuffers::{FlatBufferBuilder, WIPOffset};
use predator_messages::{ApsFrame, DvsEvent, APS_MAX_PIXELS};

use super::*;
use crate::packet::{ImuSample, Packet, SpecialEvent};

/// An IOHeader FlatBuffer (size-prefixed, identifier `IOHE`).
pub(crate) fn io_header(compression: i32, table: i64, xml: &str) -> Vec<u8> {
    let mut b = FlatBufferBuilder::new();
    let info = b.create_string(xml);
    let start = b.start_table();
    b.push_slot_always(4, compression);
    b.push_slot_always(6, table);
    b.push_slot_always(8, info);
    let root = b.end_table(start);
    b.finish_size_prefixed(root, Some("IOHE"));
    b.finished_data().to_vec()
}

/// A stream of a test file: id, type identifier, size.
pub(crate) type StreamSpec = (i32, &'static str, Option<(u16, u16)>);

/// DV's stream XML for `streams`.
pub(crate) fn stream_xml(streams: &[StreamSpec]) -> String {
    let mut xml =
        String::from("<dv version=\"2.0\">\n<node name=\"outInfo\" path=\"/outInfo/\">\n");
    for (id, type_id, size) in streams {
        xml += &format!(
            "<node name=\"{id}\" path=\"/outInfo/{id}/\">\n\
             <attr key=\"typeIdentifier\" type=\"string\">{type_id}</attr>\n\
             <attr key=\"originalOutputName\" type=\"string\">out&amp;{id}</attr>\n\
             <node name=\"info\" path=\"/outInfo/{id}/info/\">\n"
        );
        if let Some((x, y)) = size {
            xml += &format!(
                "<attr key=\"sizeX\" type=\"int\">{x}</attr>\n\
                 <attr key=\"sizeY\" type=\"int\">{y}</attr>\n"
            );
        }
        xml += "<attr key=\"source\" type=\"string\">TestCam</attr>\n</node>\n</node>\n";
    }
    xml + "</node>\n</dv>\n"
}

/// Finishes a size-prefixed packet FlatBuffer.
fn finish<T>(mut b: FlatBufferBuilder, root: WIPOffset<T>, ident: &str) -> Vec<u8> {
    b.finish_size_prefixed(root, Some(ident));
    b.finished_data().to_vec()
}

/// Finishes a size-prefixed packet FlatBuffer whose root table holds `elements` in slot 0.
fn finish_elements<T>(mut b: FlatBufferBuilder, elements: WIPOffset<T>, ident: &str) -> Vec<u8> {
    let start = b.start_table();
    b.push_slot_always(4, elements);
    let root = b.end_table(start);
    finish(b, root, ident)
}

/// An `EventPacket` of `(t, x, y, on)` in DV coordinates.
pub(crate) fn events_fb(events: &[(i64, i16, i16, bool)]) -> Vec<u8> {
    let mut b = FlatBufferBuilder::new();
    // A vector of 16-byte structs: aligned and filled as 2n u64 words, pushed back to front,
    // then closed with its element count n.
    b.start_vector::<u64>(2 * events.len());
    for &(t, x, y, on) in events.iter().rev() {
        let tail = u64::from(x as u16) | u64::from(y as u16) << 16 | u64::from(on) << 32;
        b.push(tail);
        b.push(t as u64);
    }
    let elements = b.end_vector::<u64>(events.len());
    finish_elements(b, elements, "EVTS")
}

/// A `Frame` with the given times (start/end of frame, start/end of exposure), size, format
/// and pixel bytes.
pub(super) fn frame_fb(times: [i64; 4], size: (i16, i16), format: i8, pixels: &[u8]) -> Vec<u8> {
    let mut b = FlatBufferBuilder::new();
    let pixels = b.create_vector(pixels);
    let start = b.start_table();
    b.push_slot(4, times[2], 0);
    for (slot, t) in [6, 8, 10, 12].into_iter().zip(times) {
        b.push_slot(slot, t, 0);
    }
    b.push_slot(14, format, 0);
    b.push_slot(16, size.0, 0);
    b.push_slot(18, size.1, 0);
    b.push_slot_always(24, pixels);
    let root = b.end_table(start);
    finish(b, root, "FRME")
}

/// An `IMUPacket` of samples.
pub(super) fn imu_fb(samples: &[ImuSample]) -> Vec<u8> {
    let mut b = FlatBufferBuilder::new();
    let tables: Vec<_> = samples
        .iter()
        .map(|s| {
            let start = b.start_table();
            b.push_slot(4, s.t_us, 0);
            b.push_slot(6, s.temperature_c, 0.0);
            for (i, v) in s.accel_g.iter().chain(&s.gyro_dps).enumerate() {
                b.push_slot(8 + 2 * i as u16, *v, 0.0);
            }
            b.push_slot(20, 99.0f32, 0.0); // magnetometer x: dropped
            b.end_table(start)
        })
        .collect();
    let elements = b.create_vector(&tables);
    finish_elements(b, elements, "IMUS")
}

/// A `TriggerPacket` of `(t, type)`.
pub(super) fn triggers_fb(triggers: &[(i64, i8)]) -> Vec<u8> {
    let mut b = FlatBufferBuilder::new();
    let tables: Vec<_> = triggers
        .iter()
        .map(|&(t, kind)| {
            let start = b.start_table();
            b.push_slot(4, t, 0);
            b.push_slot(6, kind, 0);
            b.end_table(start)
        })
        .collect();
    let elements = b.create_vector(&tables);
    finish_elements(b, elements, "TRIG")
}

/// `content` compressed as `compression` says.
pub(crate) fn compress(compression: Compression, content: &[u8]) -> Vec<u8> {
    match compression {
        Compression::None => content.to_vec(),
        Compression::Lz4 | Compression::Lz4High => {
            let mut encoder = lz4_flex::frame::FrameEncoder::new(Vec::new());
            encoder.write_all(content).unwrap();
            encoder.finish().unwrap()
        }
        Compression::Zstd | Compression::ZstdHigh => zstd::bulk::compress(content, 1).unwrap(),
    }
}

/// The streams of [`sample_file`]: events 0 (240x180), frames 1, IMU 2, triggers 3, pose 4.
pub(super) const STREAMS: &[StreamSpec] = &[
    (0, "EVTS", Some((240, 180))),
    (1, "FRME", Some((240, 180))),
    (2, "IMUS", None),
    (3, "TRIG", None),
    (4, "POSE", None),
];

/// A file of `packets` (stream id, uncompressed content); `finished` writes a data table.
pub(crate) fn file(
    compression: Compression,
    packets: &[(i32, Vec<u8>)],
    finished: bool,
) -> Vec<u8> {
    let value = compression as i32;
    let xml = stream_xml(STREAMS);
    let header_len = io_header(value, 0, &xml).len();
    let mut body = Vec::new();
    for (stream, content) in packets {
        let stored = compress(compression, content);
        body.extend_from_slice(&stream.to_le_bytes());
        body.extend_from_slice(&(stored.len() as i32).to_le_bytes());
        body.extend_from_slice(&stored);
    }
    let table = (14 + header_len + body.len()) as i64;
    let header = io_header(value, if finished { table } else { -1 }, &xml);
    assert_eq!(header.len(), header_len);
    let mut out = b"#!AER-DAT4.0\r\n".to_vec();
    out.extend_from_slice(&header);
    out.extend_from_slice(&body);
    if finished {
        out.extend_from_slice(b"\x10\0\0\0data table here!");
    }
    out
}

/// One of each kind of packet.
pub(crate) fn sample_packets() -> Vec<(i32, Vec<u8>)> {
    let pixels: Vec<u8> = (0..6u8).collect();
    vec![
        (
            0,
            events_fb(&[
                (10, 0, 0, true),
                (11, 239, 179, false),
                (12, 240, 5, true),
                (13, 5, -1, true),
            ]),
        ),
        (1, frame_fb([100, 200, 110, 190], (3, 2), 0, &pixels)),
        (
            2,
            imu_fb(&[ImuSample {
                t_us: 50,
                accel_g: [0.5, -1.0, 0.0],
                gyro_dps: [1.0, 2.0, 3.0],
                temperature_c: 30.5,
            }]),
        ),
        (3, triggers_fb(&[(60, 1), (61, 9)])),
        (4, b"not decoded".to_vec()),
        (0, events_fb(&[(1 << 40, 7, 8, false)])),
    ]
}

/// Everything a reader hands out.
#[derive(Debug, Default)]
pub(super) struct All {
    pub events: Vec<DvsEvent>,
    pub frames: Vec<Box<ApsFrame>>,
    pub imu: Vec<ImuSample>,
    pub special: Vec<SpecialEvent>,
    pub errors: Vec<Aedat4Error>,
    pub packets: usize,
}

impl All {
    fn take(&mut self, packet: &mut Packet) {
        self.packets += 1;
        self.events.extend_from_slice(&packet.events);
        self.frames.append(&mut packet.frames);
        self.imu.extend_from_slice(&packet.imu);
        self.special.extend_from_slice(&packet.special);
    }
}

/// Reads `bytes` to the end, collecting errors (at most 100).
pub(super) fn read_all(bytes: &[u8]) -> Result<(All, Aedat4Stats), Aedat4Error> {
    let mut reader = Aedat4Reader::new(bytes)?;
    let mut all = All::default();
    let mut packet = Packet::default();
    loop {
        match reader.next_packet(&mut packet) {
            Ok(true) => all.take(&mut packet),
            Ok(false) => break,
            Err(error) if all.errors.len() < 100 => all.errors.push(error),
            Err(_) => break,
        }
    }
    Ok((all, *reader.stats()))
}

#[test]
fn every_kind_of_packet_in_every_compression() {
    for compression in [
        Compression::None,
        Compression::Lz4,
        Compression::Lz4High,
        Compression::Zstd,
        Compression::ZstdHigh,
    ] {
        let bytes = file(compression, &sample_packets(), true);
        let reader = Aedat4Reader::new(&bytes[..]).unwrap();
        let header = reader.header();
        assert_eq!(header.compression, compression);
        assert_eq!(header.streams.len(), 5);
        let events = header.first_of(StreamKind::Events).unwrap();
        assert_eq!(
            (events.id, events.size, events.source.as_str()),
            (0, Some((240, 180)), "TestCam")
        );
        assert_eq!(events.name, "out&0");
        assert_eq!(header.stream(4).unwrap().kind, StreamKind::Other);

        let (all, stats) = read_all(&bytes).unwrap();
        assert!(all.errors.is_empty(), "{compression:?}: {:?}", all.errors);
        assert_eq!(all.packets, 6);
        assert_eq!(
            all.events,
            [
                DvsEvent::new(10, 0, 179, true),
                DvsEvent::new(11, 239, 0, false),
                DvsEvent::new(1 << 40, 7, 171, false)
            ]
        );
        let frame = &all.frames[0];
        assert_eq!((frame.width, frame.height), (3, 2));
        // DV rows [0 1 2] (top), [3 4 5]; jAER row 0 is the bottom one; values << 2.
        assert_eq!(&frame.pixels[..6], &[12, 16, 20, 0, 4, 8]);
        let times = (
            frame.frame_start_t_us,
            frame.exposure_start_t_us,
            frame.exposure_end_t_us,
            frame.frame_end_t_us,
        );
        assert_eq!(times, (100, 110, 190, 200));
        assert_eq!(frame.stamp.origin_t_us, 200);
        assert_eq!(
            all.imu,
            [ImuSample {
                t_us: 50,
                accel_g: [0.5, -1.0, 0.0],
                gyro_dps: [1.0, 2.0, 3.0],
                temperature_c: 30.5
            }]
        );
        assert_eq!(
            all.special,
            [
                SpecialEvent {
                    t_us: 60,
                    address: 1
                },
                SpecialEvent {
                    t_us: 61,
                    address: 9
                }
            ]
        );
        assert_eq!(
            (
                stats.dvs_events,
                stats.frames,
                stats.imu_samples,
                stats.triggers
            ),
            (3, 1, 1, 2)
        );
        assert_eq!(
            stats.skipped,
            Aedat4Skips {
                events_out_of_range: 2,
                packets_other_kind: 1,
                ..Default::default()
            }
        );
        assert_eq!(stats.packets, 6);
        assert_eq!(stats.bytes_read, header_end(&bytes));
    }
}

/// Offset of the data table of a finished [`file`].
fn header_end(bytes: &[u8]) -> u64 {
    (bytes.len() - 20) as u64
}

#[test]
fn unfinished_file_reads_to_its_end_and_packets_report_where_they_are() {
    let bytes = file(Compression::Lz4, &sample_packets(), false);
    let mut reader = Aedat4Reader::new(&bytes[..]).unwrap();
    assert_eq!(reader.header().data_table_position, None);
    let body = reader.header().body_offset;
    let mut packet = Packet::default();
    let mut offsets = Vec::new();
    while reader.next_packet(&mut packet).unwrap() {
        offsets.push(reader.last_packet().unwrap());
    }
    assert_eq!(offsets.len(), 6);
    assert_eq!(
        (offsets[0].index, offsets[0].offset, offsets[0].stream_id),
        (0, body, 0)
    );
    assert_eq!(offsets[5].index, 5);
    assert_eq!(
        offsets[5].offset + 8 + u64::from(offsets[5].size),
        bytes.len() as u64
    );
    assert!(
        !reader.next_packet(&mut packet).unwrap(),
        "stays at the end"
    );
}

#[test]
fn frame_formats_sizes_and_times() {
    let grey16: Vec<u8> = [0u16, 64, 65535, 6400]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let bgr: Vec<u8> = vec![30, 60, 90, 0, 0, 3, 255, 255, 255, 1, 2, 3];
    let bgra: Vec<u8> = vec![30, 60, 90, 200, 0, 0, 3, 7, 255, 255, 255, 9, 1, 2, 3, 0];
    let big = vec![0u8; 400 * 300];
    let packets = vec![
        (1, frame_fb([0, 0, 0, 0], (2, 2), 2, &grey16)),
        (1, frame_fb([0, 0, 5, 9], (2, 2), 16, &bgr)),
        (1, frame_fb([1, 2, 3, 4], (2, 2), 24, &bgra)),
        (1, frame_fb([0, 0, 0, 0], (2, 2), 5, &[0; 16])), // 32-bit float: skipped
        (1, frame_fb([0, 0, 0, 0], (400, 300), 0, &big)), // too large: skipped
    ];
    let (all, stats) = read_all(&file(Compression::None, &packets, true)).unwrap();
    assert!(all.errors.is_empty(), "{:?}", all.errors);
    assert_eq!(all.frames.len(), 3);
    assert_eq!(&all.frames[0].pixels[..4], &[1023, 100, 0, 1]);
    assert_eq!(&all.frames[1].pixels[..4], &[1020, 8, 240, 4]);
    assert_eq!(&all.frames[2].pixels[..4], &[1020, 8, 240, 4]);
    assert!(all.frames[0].pixels[4..].iter().all(|&p| p == 0));
    let times = |f: &ApsFrame| {
        (
            f.frame_start_t_us,
            f.exposure_start_t_us,
            f.exposure_end_t_us,
            f.frame_end_t_us,
        )
    };
    assert_eq!(
        times(&all.frames[1]),
        (5, 5, 9, 9),
        "no frame times: the exposure's"
    );
    assert_eq!(times(&all.frames[2]), (1, 3, 4, 2));
    assert_eq!(stats.skipped.frames_unsupported_format, 1);
    assert_eq!(stats.skipped.frames_too_large, 1);
    const { assert!(400 * 300 > APS_MAX_PIXELS) };
}

#[test]
fn parallel_matches_sequential_in_order() {
    let mut packets = Vec::new();
    for i in 0..200i64 {
        let events: Vec<_> = (0..i)
            .map(|k| (i * 1000 + k, (k % 240) as i16, (k % 180) as i16, k % 3 == 0))
            .collect();
        packets.push((0, events_fb(&events)));
        if i % 50 == 0 {
            packets.push((1, frame_fb([i, i + 1, i, i + 1], (4, 3), 0, &[i as u8; 12])));
        }
    }
    for compression in [Compression::None, Compression::Lz4, Compression::Zstd] {
        let bytes = file(compression, &packets, true);
        let (sequential, stats) = read_all(&bytes).unwrap();
        for workers in [1, 2, 3, 7] {
            let mut reader = Aedat4Reader::new(Cursor::new(&bytes[..])).unwrap();
            let mut all = All::default();
            let mut indices = Vec::new();
            // `usize::MAX` packets ahead is clamped, not allocated.
            let ahead = if workers == 3 { usize::MAX } else { 5 };
            let options = ParallelOptions { workers, ahead };
            reader
                .for_each_parallel(options, |info, packet| {
                    indices.push(info.index);
                    let mut copy = Packet::default();
                    copy.events.extend_from_slice(&packet.events);
                    copy.frames.extend(packet.frames.iter().cloned());
                    all.take(&mut copy);
                    ControlFlow::Continue(())
                })
                .unwrap();
            assert_eq!(indices, (0..packets.len() as u64).collect::<Vec<_>>());
            assert_eq!(all.events, sequential.events);
            assert_eq!(all.frames.len(), 4);
            assert_eq!(reader.stats(), &stats);
            let mut packet = Packet::default();
            assert!(!reader.next_packet(&mut packet).unwrap());
        }
    }
    let bytes = file(Compression::Lz4, &packets, true);
    let mut reader = Aedat4Reader::new(Cursor::new(&bytes[..])).unwrap();
    let mut seen = 0;
    reader
        .for_each_parallel(ParallelOptions::default(), |_, _| {
            seen += 1;
            if seen == 10 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
        .unwrap();
    assert_eq!(seen, 10);
}

/// Bytes that compress somewhat, like events: a counter and some noise.
fn compressible(len: usize) -> Vec<u8> {
    let mut state = 7u32;
    (0..len)
        .map(|i| {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            if i % 16 < 8 {
                (i / 160) as u8
            } else {
                (state >> 24) as u8 & 3
            }
        })
        .collect()
}

#[test]
fn the_lz4_fast_path_decodes_what_the_frame_decoder_does_and_leaves_it_the_rest() {
    use lz4_flex::frame::{BlockMode, BlockSize, FrameEncoder, FrameInfo};
    let content = compressible(300_000);
    let encode = |info: FrameInfo, content: &[u8]| {
        let mut encoder = FrameEncoder::with_frame_info(info, Vec::new());
        encoder.write_all(content).unwrap();
        encoder.finish().unwrap()
    };
    let linked = || FrameInfo::new().block_mode(BlockMode::Linked);
    let mut buf = Vec::new();
    // DV's layout (linked 64 KiB blocks), independent blocks, bigger blocks, a content size,
    // two frames, and nothing at all.
    let mut two = encode(linked(), &content[..1000]);
    two.extend(encode(linked(), &content[1000..]));
    for frame in [
        encode(linked(), &content),
        encode(FrameInfo::new(), &content),
        encode(linked().block_size(BlockSize::Max256KB), &content),
        encode(linked().content_size(Some(content.len() as u64)), &content),
        two,
    ] {
        let len = decode::lz4_fast(&frame, DEFAULT_MAX_PACKET_BYTES, &mut buf);
        assert_eq!(len, Some(content.len()));
        assert!(buf[..content.len()] == content[..]);
    }
    assert_eq!(decode::lz4_fast(&[], 100, &mut buf), Some(0));
    // Checksums, a wrong content size, the limit, a cut frame, a bad header checksum: the
    // general decoder's turn.
    let frame = encode(linked(), &content);
    let mut bad_hc = frame.clone();
    bad_hc[6] ^= 1;
    // The descriptor of a 4-byte content, the blocks of a 5-byte one.
    let mut wrong_size = encode(linked().content_size(Some(4)), &content[..4]);
    wrong_size.truncate(15);
    wrong_size.extend(&encode(linked().content_size(Some(5)), &content[..5])[15..]);
    for refused in [
        encode(linked().block_checksums(true), &content),
        encode(linked().content_checksum(true), &content),
        wrong_size,
        frame[..frame.len() - 1].to_vec(),
        bad_hc,
    ] {
        assert_eq!(
            decode::lz4_fast(&refused, DEFAULT_MAX_PACKET_BYTES, &mut buf),
            None
        );
    }
    assert_eq!(decode::lz4_fast(&frame, content.len() - 1, &mut buf), None);
}

#[test]
fn the_zstd_fast_path_takes_one_frame_with_its_size_and_leaves_it_the_rest() {
    let content = compressible(300_000);
    let frame = zstd::bulk::compress(&content, 3).unwrap();
    let (mut buf, mut context) = (Vec::new(), None);
    for _ in 0..2 {
        let len = decode::zstd_fast(&frame, DEFAULT_MAX_PACKET_BYTES, &mut buf, &mut context);
        assert_eq!(len, Some(content.len()));
        assert!(buf == content);
    }
    let mut two = frame.clone();
    two.extend(zstd::bulk::compress(b"more", 3).unwrap());
    let mut streamed = Vec::new();
    let mut encoder = zstd::stream::write::Encoder::new(&mut streamed, 3).unwrap();
    encoder.write_all(&content).unwrap();
    encoder.finish().unwrap();
    for refused in [two, streamed, frame[..frame.len() - 1].to_vec()] {
        let len = decode::zstd_fast(&refused, DEFAULT_MAX_PACKET_BYTES, &mut buf, &mut context);
        assert_eq!(len, None);
    }
    let len = decode::zstd_fast(&frame, content.len() - 1, &mut buf, &mut context);
    assert_eq!(len, None);
}
