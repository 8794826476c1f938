//! Feeds arbitrary bytes to the AEDAT 2.0 reader and drains it: it must never panic, hang or
//! hand out events outside the sensor, and the rate summary, jump detection and replay pacing
//! of what it decodes stay bounded ([`timeline`]).
//!
//! Each input is read three ways: as a whole file, as a body behind a valid old-style header
//! (no end line, so the first-record quirk rule is exercised), and with the chip forced.
//!
//! Run with a memory limit, so that a blow-up counts as a crash:
//! `RUSTC_BOOTSTRAP=1 cargo fuzz run aedat2 -- -rss_limit_mb=512 -max_total_time=600`.
#![no_main]

#[path = "timeline.rs"]
mod timeline;

use libfuzzer_sys::fuzz_target;
use predator_sensor::aedat2::{Aedat2Options, Aedat2Reader, Chip};
use predator_sensor::Packet;

/// A PRED18-era header: no `#End Of ASCII Header` line.
const HEADER: &[u8] = b"#!AER-DAT2.0\r\n# AEChip: eu.seebetter.ini.chips.davis.DAVIS240C\r\n";

fn drain(bytes: &[u8], options: Aedat2Options) {
    let Ok(mut reader) = Aedat2Reader::with_options(bytes, options) else {
        return;
    };
    let (width, height) = (reader.header().width, reader.header().height);
    let mut packet = Packet::default();
    let mut timeline = timeline::Timeline::new();
    let mut offset = reader.stats().bytes_read;
    // Every call that returns true consumes at least one record, so this ends.
    while let Ok(true) = reader.next_packet(251, &mut packet) {
        timeline.push(&packet, offset);
        offset = reader.stats().bytes_read;
        assert!(packet.events.iter().all(|e| e.x < width && e.y < height));
        assert!(packet.frames.len() <= 1);
        assert!(packet
            .frames
            .iter()
            .all(|f| (f.width, f.height) == (width, height)));
    }
    assert!(reader.stats().bytes_read <= bytes.len() as u64);
}

fuzz_target!(|data: &[u8]| {
    drain(data, Aedat2Options::default());
    let mut with_header = HEADER.to_vec();
    with_header.extend_from_slice(data);
    drain(&with_header, Aedat2Options::default());
    // With the chip forced, and packets split where the time jumps (as `Recording` reads).
    let forced = Aedat2Options {
        chip: Some(Chip::Davis346),
        split_at_jump_us: Some(1_000_000),
        ..Aedat2Options::default()
    };
    drain(data, forced);
});
