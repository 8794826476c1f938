//! Every error, hand-built, and random bytes and mutated files that must never panic.

use super::tests::{
    events_fb, file, frame_fb, io_header, read_all, sample_packets, stream_xml, STREAMS,
};
use super::*;
use crate::packet::Packet;
use crate::test_support::{mutate, Rng};

/// The error `Aedat4Reader::new` gives for `bytes`.
fn open_error(bytes: &[u8]) -> Aedat4Error {
    Aedat4Reader::new(bytes).unwrap_err()
}

/// A file start with the size-prefixed IOHeader `header`.
fn with_header(header: &[u8]) -> Vec<u8> {
    [&b"#!AER-DAT4.0\r\n"[..], header].concat()
}

/// A file start with unprefixed IOHeader bytes `bytes` (prefixed with their length).
fn with_raw_header(bytes: &[u8]) -> Vec<u8> {
    with_header(&[&(bytes.len() as u32).to_le_bytes()[..], bytes].concat())
}

#[test]
fn magic_and_header_errors() {
    let e = open_error(b"hello, world, this is not it");
    assert!(
        matches!(&e, Aedat4Error::NotAedat4 { offset: 0, first_bytes } if first_bytes == b"hello, world, "),
        "{e}"
    );
    let e = open_error(b"#!AER-DAT2.0\r\n# jAER");
    assert!(
        matches!(&e, Aedat4Error::UnsupportedVersion { version, .. } if version == "2.0"),
        "{e}"
    );
    assert!(e.to_string().contains("2.0"));
    let e = open_error(b"");
    assert!(
        matches!(
            e,
            Aedat4Error::Truncated {
                offset: 0,
                what: "magic line",
                ..
            }
        ),
        "{e}"
    );
    let e = open_error(b"#!AER-DAT4.0\r\n\x10\x00");
    assert!(
        matches!(
            e,
            Aedat4Error::Truncated {
                offset: 14,
                available: 2,
                ..
            }
        ),
        "{e}"
    );
    let e = open_error(b"#!AER-DAT4.0\r\n\x10\x00\x00\x00abc");
    assert!(
        matches!(
            e,
            Aedat4Error::Truncated {
                offset: 18,
                needed: 16,
                available: 3,
                packet: None,
                ..
            }
        ),
        "{e}"
    );
    let e = open_error(b"#!AER-DAT4.0\r\n\xff\xff\xff\xff");
    assert!(
        matches!(
            e,
            Aedat4Error::HeaderTooLarge {
                offset: 18,
                size: 0xFFFF_FFFF,
                ..
            }
        ),
        "{e}"
    );

    let e = open_error(&with_raw_header(&[0xAB; 40]));
    assert!(
        matches!(&e, Aedat4Error::InvalidHeader { offset: 18, .. }),
        "{e}"
    );
    let mut wrong_id = io_header(0, -1, "");
    wrong_id[8..12].copy_from_slice(b"XXXX");
    let e = open_error(&with_header(&wrong_id));
    assert!(e.to_string().contains("XXXX"), "{e}");
    let e = open_error(&with_header(&io_header(7, -1, "")));
    assert!(
        matches!(
            e,
            Aedat4Error::UnknownCompression {
                offset: 18,
                value: 7
            }
        ),
        "{e}"
    );
    let xml = stream_xml(&[(3, "EVTS", None)]);
    let e = open_error(&with_header(&io_header(0, -1, &xml)));
    assert!(
        matches!(e, Aedat4Error::MissingStreamSize { stream_id: 3, .. }),
        "{e}"
    );
    let e = open_error(&with_header(&io_header(
        0,
        -1,
        "<dv><node name=\"outInfo\"",
    )));
    assert!(
        matches!(&e, Aedat4Error::InvalidHeader { reason, .. } if reason.contains("unterminated")),
        "{e}"
    );
    let e = open_error(&with_header(&io_header(0, -1, "<dv></node></dv>")));
    assert!(matches!(e, Aedat4Error::InvalidHeader { .. }), "{e}");

    let empty = with_header(&io_header(0, -1, ""));
    let ok = Aedat4Reader::new(&empty[..]).unwrap();
    assert!(ok.header().streams.is_empty());
}

/// A file of NONE-compressed `packets` given as (stream id, size field, content).
fn raw_file(packets: &[(i32, i32, &[u8])]) -> Vec<u8> {
    raw_file_as(Compression::None, packets)
}

/// A file of `packets` given as (stream id, size field, stored content) that claims
/// `compression`.
fn raw_file_as(compression: Compression, packets: &[(i32, i32, &[u8])]) -> Vec<u8> {
    let mut out = with_header(&io_header(compression as i32, -1, &stream_xml(STREAMS)));
    for (stream, size, content) in packets {
        out.extend_from_slice(&stream.to_le_bytes());
        out.extend_from_slice(&size.to_le_bytes());
        out.extend_from_slice(content);
    }
    out
}

/// Reads `bytes` to the end, returning the events and every error.
///
/// Reads them in parallel too (workers reading at offsets), which must stop at the first error
/// with the same error, after the same events.
fn errors_of(bytes: &[u8], options: Aedat4Options) -> (usize, Vec<Aedat4Error>) {
    let mut reader = Aedat4Reader::with_options(bytes, options).unwrap();
    let mut packet = Packet::default();
    let (mut events, mut errors) = (0, Vec::new());
    let mut before_first_error = None;
    loop {
        match reader.next_packet(&mut packet) {
            Ok(true) => events += packet.events.len(),
            Ok(false) => break,
            Err(e) => {
                assert!(packet.is_empty());
                before_first_error.get_or_insert(events);
                errors.push(e);
            }
        }
    }
    for workers in [1, 2, 3] {
        let mut reader = Aedat4Reader::with_options(std::io::Cursor::new(bytes), options).unwrap();
        let mut parallel = 0;
        let result =
            reader.for_each_parallel(ParallelOptions { workers, ahead: 4 }, |_, packet| {
                parallel += packet.events.len();
                std::ops::ControlFlow::Continue(())
            });
        let error = result.err().map(|e| e.to_string());
        assert_eq!(
            error,
            errors.first().map(|e| e.to_string()),
            "{workers} workers"
        );
        assert_eq!(
            parallel,
            before_first_error.unwrap_or(events),
            "{workers} workers"
        );
    }
    (events, errors)
}

#[test]
fn packet_framing_errors_end_the_reading() {
    let good = events_fb(&[(1, 2, 3, true)]);
    let base = raw_file(&[]).len() as u64;
    let next = base + 8 + good.len() as u64;
    let n = good.len() as i32;

    let (events, errors) = errors_of(
        &raw_file(&[(0, n, &good), (0, -5, b"")]),
        Aedat4Options::default(),
    );
    assert_eq!(events, 1);
    assert!(
        matches!(errors[..], [Aedat4Error::NegativePacketSize { packet: 1, offset, size: -5, stream_id: 0 }] if offset == next),
        "{errors:?}"
    );

    let options = Aedat4Options {
        max_packet_bytes: 1000,
        ..Default::default()
    };
    let (_, errors) = errors_of(&raw_file(&[(0, n, &good), (2, 1001, b"")]), options);
    let e = &errors[0];
    assert!(
        matches!(
            e,
            Aedat4Error::PacketTooLarge {
                packet: 1,
                decompressed: false,
                limit: 1000,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!((e.offset(), e.packet()), (next, Some(1)));
    assert!(
        e.to_string().contains("packet 1") && e.to_string().contains(&format!("byte {next}")),
        "{e}"
    );

    let (_, errors) = errors_of(
        &raw_file(&[(0, n, &good), (0, n, &good[..5])]),
        Aedat4Options::default(),
    );
    assert!(
        matches!(
            errors[..],
            [Aedat4Error::Truncated {
                packet: Some(1),
                what: "packet",
                available: 13,
                ..
            }]
        ),
        "{errors:?}"
    );
    let mut cut = raw_file(&[(0, n, &good)]);
    cut.extend_from_slice(&[1, 2, 3]);
    let (_, errors) = errors_of(&cut, Aedat4Options::default());
    assert!(
        matches!(
            errors[..],
            [Aedat4Error::Truncated {
                what: "packet header",
                available: 3,
                ..
            }]
        ),
        "{errors:?}"
    );

    let mut finished = file(Compression::None, &sample_packets(), true);
    finished.truncate(finished.len() - 30);
    let (all, _) = read_all(&finished).unwrap();
    assert!(
        matches!(all.errors[..], [Aedat4Error::Truncated { .. }]),
        "{:?}",
        all.errors
    );
    // Cut right after a packet, before the last one and the data table.
    let mut no_table = file(Compression::None, &sample_packets(), true);
    let last = 8 + events_fb(&[(1 << 40, 7, 8, false)]).len();
    no_table.truncate(no_table.len() - 20 - last);
    let (all, _) = read_all(&no_table).unwrap();
    assert!(
        matches!(&all.errors[..], [Aedat4Error::Truncated { what, available: 0, .. }] if what.contains("data table")),
        "{:?}",
        all.errors
    );
    assert_eq!(all.events.len(), 2, "every packet before it");
    // A file that ends where the data table starts is complete as far as packets go.
    let mut at_table = file(Compression::None, &sample_packets(), true);
    at_table.truncate(at_table.len() - 20);
    let (all, _) = read_all(&at_table).unwrap();
    assert!(all.errors.is_empty() && all.events.len() == 3);
}

#[test]
fn packet_content_errors_skip_that_packet() {
    let good = events_fb(&[(1, 2, 3, true)]);
    let n = good.len() as i32;
    let mut wrong_ident = good.clone();
    wrong_ident[8..12].copy_from_slice(b"FRME");
    let mut bad_offset = good.clone();
    bad_offset[4..8].copy_from_slice(&1000u32.to_le_bytes());
    let frame = frame_fb([0, 0, 0, 0], (4, 4), 0, &[0; 15]);
    let file = raw_file(&[
        (9, n, &good),
        (0, 40, &[0xEE; 40]),
        (0, n, &wrong_ident),
        (0, n, &bad_offset),
        (0, 3, b"abc"),
        (1, frame.len() as i32, &frame),
        (0, n, &good),
    ]);
    let (events, errors) = errors_of(&file, Aedat4Options::default());
    assert_eq!(events, 1, "the last packet is read");
    assert_eq!(errors.len(), 6, "{errors:?}");
    assert!(matches!(
        errors[0],
        Aedat4Error::UnknownStream {
            packet: 0,
            stream_id: 9,
            ..
        }
    ));
    for (i, e) in errors.iter().enumerate().skip(1) {
        assert!(matches!(e, Aedat4Error::InvalidPacket { .. }), "{e}");
        assert_eq!(e.packet(), Some(i as u64));
    }
    assert!(
        errors[2].to_string().contains("identifier \"FRME\""),
        "{}",
        errors[2]
    );
    assert!(
        errors[5]
            .to_string()
            .contains("15 pixel bytes for a 4x4 frame"),
        "{}",
        errors[5]
    );
}

#[test]
fn decompression_errors_and_limits() {
    for compression in [Compression::Lz4, Compression::Zstd] {
        let header_len = raw_file_as(compression, &[]).len();
        let mut bytes = file(compression, &[(0, events_fb(&[(1, 2, 3, true)]))], false);
        // The frame descriptor after the magic: an LZ4 version of 3, a zstd reserved bit.
        bytes[header_len + 8 + 4..header_len + 8 + 6].fill(0xFF);
        let (all, _) = read_all(&bytes).unwrap();
        assert!(
            matches!(
                &all.errors[..],
                [Aedat4Error::Decompression { packet: 0, .. }]
            ),
            "{compression:?}: {:?}",
            all.errors
        );

        let with_packet = raw_file_as(compression, &[(0, 12, b"not a frame!")]);
        let (_, errors) = errors_of(&with_packet, Aedat4Options::default());
        assert!(
            matches!(&errors[..], [Aedat4Error::Decompression { offset, compression: c, .. }] if *offset == header_len as u64 && *c == compression),
            "{errors:?}"
        );

        let events = vec![(5, 1, 1, true); 1000];
        let bytes = file(compression, &[(0, events_fb(&events))], false);
        let options = Aedat4Options {
            max_packet_bytes: 4000,
            ..Default::default()
        };
        let (_, errors) = errors_of(&bytes, options);
        assert!(
            matches!(
                errors[..],
                [Aedat4Error::PacketTooLarge {
                    decompressed: true,
                    limit: 4000,
                    ..
                }]
            ),
            "{errors:?}"
        );
    }
}

/// Reads `bytes` as far as it goes, sequentially and in parallel; it must not panic.
fn survive(bytes: &[u8]) {
    let options = Aedat4Options {
        max_packet_bytes: 1 << 20,
        max_header_bytes: 1 << 20,
    };
    if let Ok(mut reader) = Aedat4Reader::with_options(bytes, options) {
        let mut packet = Packet::default();
        for _ in 0..10_000 {
            if let Ok(false) = reader.next_packet(&mut packet) {
                break;
            }
        }
    }
    if let Ok(mut reader) = Aedat4Reader::with_options(std::io::Cursor::new(bytes), options) {
        let _ = reader.for_each_parallel(
            ParallelOptions {
                workers: 2,
                ahead: 3,
            },
            |_, _| std::ops::ControlFlow::Continue(()),
        );
    }
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = Rng(0x1234_5678_9ABC_DEF1);
    for i in 0..3000 {
        let len = rng.below(600);
        let mut bytes: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
        if i % 2 == 0 {
            // A valid start, so that the header and packet parsers see the garbage too.
            let mut start = with_header(&io_header(i / 2 % 6, -1, &stream_xml(STREAMS)));
            start.append(&mut bytes);
            bytes = start;
        }
        survive(&bytes);
    }
}

#[test]
fn mutated_files_never_panic() {
    let mut rng = Rng(42);
    let originals: Vec<Vec<u8>> = [Compression::None, Compression::Lz4, Compression::Zstd]
        .into_iter()
        .map(|c| file(c, &sample_packets(), true))
        .collect();
    for i in 0..3000 {
        let mut bytes = originals[i % originals.len()].clone();
        mutate(&mut rng, &mut bytes);
        survive(&bytes);
    }
}
