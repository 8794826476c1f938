//! Hand-built files for each rule and quirk of the format.

use predator_messages::DvsEvent;

use super::address::{aps_word, dvs_word, imu_word, READOUT_RESET, READOUT_SIGNAL, SPECIAL_BIT};
use super::tests::{drain, read_all};
use super::*;
use crate::packet::{ImuSample, Packet};

/// A file of `header` bytes and `(address, timestamp)` records.
fn file(header: &[u8], records: &[(u32, i32)]) -> Vec<u8> {
    let mut bytes = header.to_vec();
    for &(addr, ts) in records {
        bytes.extend_from_slice(&addr.to_be_bytes());
        bytes.extend_from_slice(&ts.to_be_bytes());
    }
    bytes
}

/// A PRED18-era header: no end line, CRLF line ends.
const OLD_HEADER: &[u8] = b"#!AER-DAT2.0\r\n# This is a raw AE data file - do not edit\r\n\
    # Data format is int32 address, int32 timestamp (8 bytes total), repeated for each event\r\n\
    # Timestamps tick is 1 us\r\n# created Mon Feb 15 12:00:00 CET 2016\r\n\
    # AEChip: eu.seebetter.ini.chips.davis.DAVIS240C\r\n\
    #Start of Preferences for this AEChip (search for \"End of Preferences\" to find end of this block)\r\n\
    #<entry key=\"DAVIS240C.Bias.x\" value=\"\xB5s 3\"/>\r\n\
    #End of Preferences for this AEChip\r\n";

/// The DVS word of an event at jAER `(x, y)` of a DAVIS240.
fn dvs(x: u16, y: u16, on: bool) -> u32 {
    dvs_word(239 - x, y, on)
}

#[test]
fn header_with_end_line() {
    let header = b"#!AER-DAT2.0\r\n# AEChip: DAVIS240C\r\n#End Of ASCII Header\r\n";
    // The first record starts with '#' (y = 141): the end line makes that harmless.
    let bytes = file(header, &[(dvs(10, 141, true), 5), (dvs(0, 0, false), 6)]);
    let (h, all) = read_all(&bytes);
    assert!(h.has_end_line);
    assert_eq!((h.lines, h.body_offset), (3, header.len() as u64));
    assert_eq!(
        all.events,
        [
            DvsEvent::new(5, 10, 141, true),
            DvsEvent::new(6, 0, 0, false)
        ]
    );
    // Written without case, with blanks, as some tools do.
    let header = b"#!AER-DAT2.0\r\n# AEChip: DAVIS240C\r\n# end of ascii header \r\n";
    let (h, all) = read_all(&file(header, &[(dvs(1, 2, true), 7)]));
    assert!(h.has_end_line);
    assert_eq!(all.events, [DvsEvent::new(7, 1, 2, true)]);
}

#[test]
fn header_without_end_line_ends_at_the_first_line_without_hash() {
    let bytes = file(OLD_HEADER, &[(dvs(3, 4, true), 1), (dvs(5, 6, false), 2)]);
    let (h, all) = read_all(&bytes);
    assert!(!h.has_end_line);
    assert_eq!((h.lines, h.body_offset), (9, OLD_HEADER.len() as u64));
    assert_eq!(h.chip_name, "eu.seebetter.ini.chips.davis.DAVIS240C");
    assert_eq!(
        all.events,
        [DvsEvent::new(1, 3, 4, true), DvsEvent::new(2, 5, 6, false)]
    );
    // A header and nothing else.
    let (h, all) = read_all(OLD_HEADER);
    assert_eq!(h.body_offset, OLD_HEADER.len() as u64);
    assert!(all.events.is_empty() && all.error.is_none());
}

#[test]
fn lf_and_lone_cr_line_ends() {
    let header = b"#!AER-DAT2.0\n# AEChip: DAVIS240C\n# more\n";
    let (h, all) = read_all(&file(header, &[(dvs(7, 8, true), 9)]));
    assert_eq!((h.lines, h.body_offset), (3, header.len() as u64));
    assert_eq!(all.events, [DvsEvent::new(9, 7, 8, true)]);
    // jAER's old writeHeaderBlock on Windows: "#line#\r#\n" for each preference line.
    let header = b"#!AER-DAT2.0\r\n# AEChip: DAVIS240C\r\n#<a/>#\r#\n#<b/>#\r#\n";
    let (h, all) = read_all(&file(header, &[(dvs(7, 140, true), 9)]));
    assert_eq!((h.lines, h.body_offset), (6, header.len() as u64));
    assert_eq!(all.events, [DvsEvent::new(9, 7, 140, true)]);
}

#[test]
fn a_first_event_that_starts_with_hash_is_data_not_header() {
    for header in [
        OLD_HEADER,
        b"#!AER-DAT2.0\n# AEChip: DAVIS240C\n".as_slice(),
    ] {
        for y in 140..=143 {
            for x in 0..240 {
                for on in [false, true] {
                    let first = dvs(x, y, on);
                    assert_eq!(first.to_be_bytes()[0], b'#');
                    let bytes = file(header, &[(first, 100), (dvs(1, 1, true), 101)]);
                    let (h, all) = read_all(&bytes);
                    assert_eq!(h.body_offset, header.len() as u64, "x {x} y {y}");
                    assert_eq!(
                        all.events,
                        [DvsEvent::new(100, x, y, on), DvsEvent::new(101, 1, 1, true)]
                    );
                }
            }
        }
    }
}

#[test]
fn a_header_line_with_binary_bytes_is_kept_when_header_lines_follow() {
    // jAER writes a hardware serial number as it is, binary or not.
    let header = b"#!AER-DAT2.0\r\n# HardwareInterface: DAVIS FX2 \x00\x01\x7F\xFE\r\n\
        # AEChip: eu.seebetter.ini.chips.davis.DAVIS240C\r\n";
    let (h, all) = read_all(&file(header, &[(dvs(4, 141, true), 1)]));
    assert_eq!((h.lines, h.body_offset), (3, header.len() as u64));
    assert_eq!(all.events, [DvsEvent::new(1, 4, 141, true)]);
    // First events that start with '#', followed by records holding CRLF and more '#': data.
    for y in 140..=143 {
        let crlf_hash = i32::from_be_bytes([0, 0, b'\r', b'\n']);
        let records = [
            (dvs(9, y, false), crlf_hash),
            (dvs(8, 142, true), crlf_hash),
            (dvs(7, 143, true), 5),
        ];
        let (h, all) = read_all(&file(OLD_HEADER, &records));
        assert_eq!(h.body_offset, OLD_HEADER.len() as u64);
        assert_eq!(all.events.len(), 3);
        assert_eq!(all.events[2], DvsEvent::new(5, 7, 143, true));
    }
}

#[test]
fn chips_are_detected_and_refused_by_name() {
    let davis346 = b"#!AER-DAT2.0\r\n# AEChip: eu.seebetter.ini.chips.davis.Davis346B\r\n";
    let (h, all) = read_all(&file(davis346, &[(dvs_word(0, 259, true), 1)]));
    assert_eq!((h.chip, h.width, h.height), (Chip::Davis346, 346, 260));
    assert_eq!(all.events, [DvsEvent::new(1, 345, 259, true)]);

    let dvs128 = b"#!AER-DAT2.0\r\n# AEChip: ch.unizh.ini.jaer.chip.retina.DVS128\r\n";
    let err = Aedat2Reader::new(&dvs128[..]).unwrap_err();
    let Aedat2Error::UnsupportedChip { offset, name, .. } = &err else {
        panic!("{err}")
    };
    assert_eq!(
        (*offset, name.as_str()),
        (14, "ch.unizh.ini.jaer.chip.retina.DVS128")
    );
    assert!(err.to_string().contains("DVS128"), "{err}");

    let other = b"#!AER-DAT2.0\r\n# AEChip: eu.seebetter.ini.chips.davis.Davis640\r\n";
    let err = Aedat2Reader::new(&other[..]).unwrap_err();
    assert!(err.to_string().contains("Davis640"), "{err}");

    let none = b"#!AER-DAT2.0\r\n# no chip here\r\n";
    let err = Aedat2Reader::new(&none[..]).unwrap_err();
    assert!(
        matches!(err, Aedat2Error::MissingChip { offset: 30 }),
        "{err}"
    );
    let options = Aedat2Options {
        chip: Some(Chip::Davis346),
        ..Aedat2Options::default()
    };
    let reader = Aedat2Reader::with_options(&none[..], options).unwrap();
    assert_eq!(
        (reader.header().width, reader.header().chip_name.as_str()),
        (346, "")
    );
    let reader = Aedat2Reader::with_options(&dvs128[..], options).unwrap();
    assert_eq!(
        reader.header().chip,
        Chip::Davis346,
        "the option overrides the header"
    );
}

#[test]
fn coordinates_are_as_jaer_shows_them() {
    let bytes = file(
        OLD_HEADER,
        &[
            (dvs_word(0, 0, true), 1),
            (dvs_word(239, 179, false), 2),
            (dvs_word(100, 50, true), 3),
        ],
    );
    let (_, all) = read_all(&bytes);
    assert_eq!(
        all.events,
        [
            DvsEvent::new(1, 239, 0, true),
            DvsEvent::new(2, 0, 179, false),
            DvsEvent::new(3, 139, 50, true)
        ]
    );
}

#[test]
fn aps_values_are_reset_minus_signal_clamped_at_zero() {
    let mut records = Vec::new();
    let order: Vec<(u16, u16)> = (0..240)
        .flat_map(|x| (0..180u16).rev().map(move |y| (x, y)))
        .collect();
    for (i, &(x, y)) in order.iter().enumerate() {
        records.push((aps_word(x, y, READOUT_RESET, 500), 10 + i as i32 / 1000));
    }
    for (i, &(x, y)) in order.iter().enumerate() {
        let signal = if x == 3 { 600 } else { 200 + x }; // column 3: signal above reset
        records.push((
            aps_word(x, y, READOUT_SIGNAL, signal),
            1000 + i as i32 / 1000,
        ));
    }
    let (_, all) = read_all(&file(OLD_HEADER, &records));
    let frame = &all.frames[0];
    assert_eq!(frame.pixels[5 * 240 + 3], 0);
    assert_eq!(frame.pixels[7 * 240 + 10], 290);
    assert_eq!(frame.pixels[179 * 240 + 239], 500 - 439);
    assert_eq!(
        (frame.frame_start_t_us, frame.exposure_start_t_us),
        (10, 10 + 43_199 / 1000)
    );
    assert_eq!(
        (frame.exposure_end_t_us, frame.frame_end_t_us),
        (1000, 1000 + 43_199 / 1000)
    );
}

#[test]
fn rolling_shutter_from_header_or_option() {
    let header = b"#!AER-DAT2.0\r\n# AEChip: DAVIS240C\r\n#<entry key=\"DAVIS240C.APS.GlobalShutter\" value=\"false\"/>\r\n";
    let records = [
        (aps_word(0, 179, READOUT_RESET, 9), 10),
        (aps_word(239, 0, READOUT_RESET, 9), 20),
        (aps_word(0, 179, READOUT_SIGNAL, 1), 30),
        (aps_word(239, 0, READOUT_SIGNAL, 1), 40),
    ];
    let (h, all) = read_all(&file(header, &records));
    assert_eq!(h.shutter, Some(ShutterMode::Rolling));
    let f = &all.frames[0];
    assert_eq!(
        (
            f.frame_start_t_us,
            f.exposure_start_t_us,
            f.exposure_end_t_us,
            f.frame_end_t_us
        ),
        (10, 10, 30, 40)
    );
    let options = Aedat2Options {
        shutter: Some(ShutterMode::Global),
        ..Aedat2Options::default()
    };
    let bytes = file(header, &records);
    let all = drain(Aedat2Reader::with_options(&bytes[..], options).unwrap(), 10);
    assert_eq!(all.frames[0].exposure_start_t_us, 20);
}

#[test]
fn a_truncated_body_is_an_error_with_the_offset_after_the_events_before_it() {
    let mut bytes = file(OLD_HEADER, &[(dvs(1, 1, true), 1), (dvs(2, 2, true), 2)]);
    bytes.extend_from_slice(&[0, 0, 0]);
    let (_, all) = read_all(&bytes);
    assert_eq!(all.events.len(), 2);
    let err = all.error.expect("truncated");
    assert!(
        matches!(err, Aedat2Error::TruncatedBody { offset, len: 3 } if offset == OLD_HEADER.len() as u64 + 16)
    );
    assert_eq!(err.offset(), OLD_HEADER.len() as u64 + 16);
    assert!(
        err.to_string()
            .contains(&format!("byte {}", OLD_HEADER.len() + 16)),
        "{err}"
    );
    // With nothing before it, the first call gives the error.
    let mut bytes = OLD_HEADER.to_vec();
    bytes.push(0);
    let mut reader = Aedat2Reader::new(&bytes[..]).unwrap();
    let mut packet = Packet::default();
    assert!(matches!(
        reader.next_packet(10, &mut packet),
        Err(Aedat2Error::TruncatedBody { len: 1, .. })
    ));
    assert!(!reader.next_packet(10, &mut packet).unwrap());
}

#[test]
fn wrong_magic_and_versions_are_refused() {
    let err = Aedat2Reader::new(&b"#!AER-DAT3.1\r\n#Format: RAW\r\n"[..]).unwrap_err();
    assert!(
        matches!(&err, Aedat2Error::UnsupportedVersion { version, .. } if version == "3.1"),
        "{err}"
    );
    let err = Aedat2Reader::new(&b"GIF89a and more bytes than sixteen"[..]).unwrap_err();
    let Aedat2Error::NotAedat2 {
        offset: 0,
        first_bytes,
    } = &err
    else {
        panic!("{err}")
    };
    assert_eq!(first_bytes, b"GIF89a and more ");
    assert!(err.to_string().contains("GIF89a"), "{err}");
    let err = Aedat2Reader::new(&b""[..]).unwrap_err();
    assert!(matches!(&err, Aedat2Error::NotAedat2 { first_bytes, .. } if first_bytes.is_empty()));
    let err = Aedat2Reader::new(&b"#!AER-DAT2.0\x00\r\n"[..]).unwrap_err();
    assert!(matches!(err, Aedat2Error::NotAedat2 { .. }), "{err}");
}

#[test]
fn out_of_range_coordinates_are_counted_and_skipped() {
    let records = [
        (dvs_word(240, 0, true), 1),
        (dvs_word(0, 180, true), 2),
        (aps_word(240, 0, READOUT_RESET, 1), 3),
        (aps_word(0, 511, READOUT_SIGNAL, 1), 4),
        (aps_word(5, 5, 2, 1), 5),
        (aps_word(5, 5, READOUT_SIGNAL, 1), 6),
        (dvs(1, 1, true), 7),
    ];
    let (_, all) = read_all(&file(OLD_HEADER, &records));
    assert_eq!(all.events, [DvsEvent::new(7, 1, 1, true)]);
    let skipped = all.stats.skipped;
    assert_eq!((skipped.dvs_out_of_range, skipped.aps_out_of_range), (2, 2));
    assert_eq!(
        (
            skipped.aps_bad_readout,
            skipped.aps_outside_frame,
            skipped.total()
        ),
        (1, 1, 6)
    );
}

#[test]
fn timestamp_wraps_are_unwrapped_and_backward_steps_counted() {
    let records = [
        (dvs(1, 1, true), i32::MAX - 10),
        (dvs(1, 1, true), i32::MIN + 5), // wrap
        (dvs(1, 1, true), i32::MIN + 3), // backwards by 2
        (dvs(1, 1, true), -1),
        (dvs(1, 1, true), 5),  // forward across zero, no wrap
        (dvs(1, 1, true), -5), // backwards by 10, not a wrap
    ];
    let (_, all) = read_all(&file(OLD_HEADER, &records));
    let times: Vec<i64> = all.events.iter().map(|e| e.t_us).collect();
    let period = 1i64 << 32;
    let expected = [
        i64::from(i32::MAX) - 10,
        period + i64::from(i32::MIN) + 5,
        period + i64::from(i32::MIN) + 3,
        period - 1,
        period + 5,
        period - 5,
    ];
    assert_eq!(times, expected);
    assert_eq!(
        (all.stats.timestamp_wraps, all.stats.backwards_timestamps),
        (1, 2)
    );
}

#[test]
fn special_events_are_not_dvs_events() {
    let records = [
        (SPECIAL_BIT | (5 << 12), 1),
        (dvs(2, 3, false), 2),
        (SPECIAL_BIT | 1 << 22 | 1 << 11, 3),
    ];
    let (_, all) = read_all(&file(OLD_HEADER, &records));
    assert_eq!(all.events, [DvsEvent::new(2, 2, 3, false)]);
    let addresses: Vec<u32> = all.special.iter().map(|s| s.address).collect();
    assert_eq!(
        addresses,
        [SPECIAL_BIT | (5 << 12), SPECIAL_BIT | 1 << 22 | 1 << 11]
    );
}

#[test]
fn broken_imu_samples_are_dropped_and_counted() {
    let sample = |t| (0..7u8).map(move |k| (imu_word(k, i16::from(k) * 100), t));
    let mut records: Vec<(u32, i32)> = sample(1).take(3).collect(); // interrupted by a DVS event
    records.push((dvs(1, 1, true), 2));
    records.extend(sample(3).skip(1)); // starts at kind 1: all 6 words skipped
    records.extend(sample(4).take(4)); // restarted by a new sample
    records.extend(sample(5));
    records.extend(sample(6).take(2)); // cut by the end of the file
    let (_, all) = read_all(&file(OLD_HEADER, &records));
    assert_eq!(
        all.imu,
        [ImuSample::from_raw(5, [0, 100, 200, 300, 400, 500, 600])]
    );
    assert_eq!(all.stats.skipped.imu_words, 3 + 6 + 4 + 2);
    assert_eq!(all.events.len(), 1);
}

#[test]
fn a_frame_cut_by_a_new_frame_or_the_end_is_counted() {
    let records = [
        (aps_word(0, 179, READOUT_RESET, 9), 10),
        (aps_word(0, 179, READOUT_RESET, 9), 20),
        (aps_word(239, 0, READOUT_SIGNAL, 1), 30),
        (aps_word(0, 179, READOUT_RESET, 9), 40),
    ];
    let (_, all) = read_all(&file(OLD_HEADER, &records));
    assert_eq!(all.frames.len(), 1);
    assert_eq!(all.frames[0].frame_start_t_us, 20);
    assert_eq!(all.stats.incomplete_frames, 2);
}

#[test]
fn header_limits() {
    let mut long_line = b"#!AER-DAT2.0\r\n#".to_vec();
    long_line.resize(MAX_HEADER_LINE + 100, b'a');
    let err = Aedat2Reader::new(&long_line[..]).unwrap_err();
    assert!(
        matches!(err, Aedat2Error::HeaderLineTooLong { offset: 14, .. }),
        "{err}"
    );
    let mut long_header = b"#!AER-DAT2.0\r\n".to_vec();
    while long_header.len() as u64 <= MAX_HEADER_BYTES {
        long_header.extend_from_slice(&[b'#'; 1000]);
        long_header.extend_from_slice(b"\r\n");
    }
    let err = Aedat2Reader::new(&long_header[..]).unwrap_err();
    assert!(
        matches!(
            err,
            Aedat2Error::HeaderTooLong {
                limit: MAX_HEADER_BYTES,
                ..
            }
        ),
        "{err}"
    );
}
