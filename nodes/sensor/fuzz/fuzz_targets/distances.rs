//! Feeds arbitrary bytes to the distances parser: it must never panic, every distance it keeps
//! is NaN or a finite non-negative number, and what it writes reads back and writes again the
//! same (the writer rounds to millimetres, so the second write is the fixed point).
#![no_main]

use libfuzzer_sys::fuzz_target;
use predator_sensor::distances::{parse_distances, write_distances};

fuzz_target!(|data: &[u8]| {
    let Ok(distances) = parse_distances(data) else {
        return;
    };
    let rows = distances.rows();
    assert!(rows.windows(2).all(|w| w[0].0 <= w[1].0));
    for &(t, d) in rows {
        assert!(d.is_nan() || (d.is_finite() && d >= 0.0), "{d}");
        assert!(distances.at(t).is_some(), "a row is found at its own time");
    }
    let mut first = Vec::new();
    write_distances(&mut first, rows).expect("writing to memory");
    let again = parse_distances(&first[..]).expect("written distances parse");
    assert_eq!(again.len(), rows.len());
    let mut second = Vec::new();
    write_distances(&mut second, again.rows()).expect("writing to memory");
    let third = parse_distances(&second[..]).expect("written distances parse");
    let mut last = Vec::new();
    write_distances(&mut last, third.rows()).expect("writing to memory");
    assert_eq!(second, last);
});
