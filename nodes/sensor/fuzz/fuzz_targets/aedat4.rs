//! Arbitrary bytes into the AEDAT 4.0 reader: it must refuse or decode, never panic, never
//! allocate without bound.
#![no_main]

use libfuzzer_sys::fuzz_target;
use predator_sensor::aedat2::Packet;
use predator_sensor::aedat4::{Aedat4Options, Aedat4Reader};

fuzz_target!(|data: &[u8]| {
    let options = Aedat4Options {
        max_packet_bytes: 1 << 20,
        ..Aedat4Options::default()
    };
    let Ok(mut reader) = Aedat4Reader::with_options(data, options) else {
        return;
    };
    let mut packet = Packet::default();
    // A packet error ends the file or skips the packet; either way the reader moves on.
    for _ in 0..10_000 {
        match reader.next_packet(&mut packet) {
            Ok(true) => {}
            Ok(false) | Err(_) => break,
        }
    }
});
