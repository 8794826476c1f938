//! Arbitrary bytes into the AEDAT 4.0 reader, sequential and parallel: it must refuse or
//! decode, never panic, never allocate without bound, and both modes must agree; the rate
//! summary, jump detection and replay pacing of what it decodes stay bounded ([`timeline`]).
//!
//! Run with a memory limit, so that a blow-up counts as a crash:
//! `ASAN_OPTIONS=detect_leaks=0 RUSTC_BOOTSTRAP=1 cargo fuzz run aedat4 -- -rss_limit_mb=512`.
#![no_main]

#[path = "timeline.rs"]
mod timeline;

use libfuzzer_sys::fuzz_target;
use predator_sensor::aedat4::{Aedat4Options, Aedat4Reader, ParallelOptions};
use predator_sensor::Packet;

fuzz_target!(|data: &[u8]| {
    let options = Aedat4Options {
        max_packet_bytes: 1 << 20,
        ..Aedat4Options::default()
    };
    let Ok(mut reader) = Aedat4Reader::with_options(data, options) else {
        return;
    };
    let mut packet = Packet::default();
    let mut sequential = 0;
    let mut timeline = timeline::Timeline::new();
    // A packet error ends the file or skips the packet; either way the reader moves on.
    let first_error = loop {
        match reader.next_packet(&mut packet) {
            Ok(true) => {
                sequential += packet.events.len();
                let offset = reader.last_packet().map_or(0, |p| p.offset);
                timeline.push(&packet, offset);
            }
            Ok(false) => break None,
            Err(error) => break Some(error.to_string()),
        }
    };
    // The parallel reader (workers reading at offsets) stops at the same first error, after
    // the same events.
    let mut reader = Aedat4Reader::with_options(std::io::Cursor::new(data), options)
        .expect("opened once already");
    let mut parallel = 0;
    let options = ParallelOptions {
        workers: 2,
        ahead: 3,
    };
    let result = reader.for_each_parallel(options, |_, packet| {
        parallel += packet.events.len();
        std::ops::ControlFlow::Continue(())
    });
    assert_eq!(result.err().map(|e| e.to_string()), first_error);
    assert_eq!(parallel, sequential);
});
