//! Arbitrary bytes into the AEDAT 3.1 reader: it must refuse or decode, never panic, never
//! allocate without bound; the rate summary, jump detection and replay pacing of what it
//! decodes stay bounded ([`timeline`]: a packet's overflow field alone moves time 2^62 µs).
//!
//! Run with a memory limit, so that a blow-up counts as a crash:
//! `RUSTC_BOOTSTRAP=1 cargo fuzz run aedat3 -- -rss_limit_mb=512 -max_total_time=600`.
#![no_main]

#[path = "timeline.rs"]
mod timeline;

use libfuzzer_sys::fuzz_target;
use predator_sensor::aedat3::{Aedat3Options, Aedat3Reader};
use predator_sensor::Packet;

fuzz_target!(|data: &[u8]| {
    let options = Aedat3Options {
        size: Some((240, 180)),
        max_packet_bytes: 1 << 20,
    };
    let Ok(mut reader) = Aedat3Reader::with_options(data, options) else {
        return;
    };
    let mut packet = Packet::default();
    let mut timeline = timeline::Timeline::new();
    let mut offset = reader.stats().bytes_read;
    for _ in 0..10_000 {
        match reader.next_packet(&mut packet) {
            Ok(true) => {
                assert!(packet.events.iter().all(|e| e.x < 240 && e.y < 180));
                timeline.push(&packet, offset);
                offset = reader.stats().bytes_read;
            }
            Ok(false) | Err(_) => break,
        }
    }
});
