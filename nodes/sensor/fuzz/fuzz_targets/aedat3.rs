//! Arbitrary bytes into the AEDAT 3.1 reader: it must refuse or decode, never panic, never
//! allocate without bound.
#![no_main]

use libfuzzer_sys::fuzz_target;
use predator_sensor::Packet;
use predator_sensor::aedat3::{Aedat3Options, Aedat3Reader};

fuzz_target!(|data: &[u8]| {
    let options = Aedat3Options {
        size: Some((240, 180)),
        max_packet_bytes: 1 << 20,
    };
    let Ok(mut reader) = Aedat3Reader::with_options(data, options) else {
        return;
    };
    let mut packet = Packet::default();
    for _ in 0..10_000 {
        match reader.next_packet(&mut packet) {
            Ok(true) => assert!(packet.events.iter().all(|e| e.x < 240 && e.y < 180)),
            Ok(false) | Err(_) => break,
        }
    }
});
