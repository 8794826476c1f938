//! Random bytes and mutated files that must never panic the AEDAT 3.1 reader.

use super::tests::{header, sample_file, DAVIS240};
use super::*;
use crate::packet::Packet;
use crate::test_support::{mutate, Rng};

/// Reads `bytes` as far as it goes; it must not panic.
fn survive(bytes: &[u8]) {
    let options = Aedat3Options {
        size: None,
        max_packet_bytes: 1 << 20,
    };
    if let Ok(mut reader) = Aedat3Reader::with_options(bytes, options) {
        let mut packet = Packet::default();
        for _ in 0..10_000 {
            if let Ok(false) = reader.next_packet(&mut packet) {
                break;
            }
        }
    }
}

#[test]
fn random_and_mutated_bytes_never_panic() {
    let mut rng = Rng(0xDEAD_BEEF_1234_5678);
    let start = header(DAVIS240);
    for i in 0..3000 {
        let len = rng.below(800);
        let mut bytes: Vec<u8> = if i % 2 == 0 {
            start.clone()
        } else {
            Vec::new()
        };
        bytes.extend((0..len).map(|_| rng.next() as u8));
        survive(&bytes);
    }
    let original = sample_file();
    for _ in 0..3000 {
        let mut bytes = original.clone();
        mutate(&mut rng, &mut bytes);
        survive(&bytes);
    }
}
