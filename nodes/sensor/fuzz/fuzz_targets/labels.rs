//! Feeds arbitrary bytes to the TargetLabeler parser: it must never panic, and what it parses
//! must survive a write and a second parse unchanged.
#![no_main]

use libfuzzer_sys::fuzz_target;
use predator_sensor::labels::{parse_labels, write_labels};

fuzz_target!(|data: &[u8]| {
    let Ok(labels) = parse_labels(data) else {
        return;
    };
    assert!(labels.labels().windows(2).all(|w| w[0].t_us <= w[1].t_us));
    for label in labels.labels() {
        let at = labels
            .at(label.t_us)
            .expect("a label is valid at its own time");
        assert_eq!(at.t_us, label.t_us);
        let _ = labels.at(label.t_us.saturating_add(labels.validity_us()));
        let _ = labels.simultaneous_at(label.t_us.saturating_sub(1));
    }
    let mut text = Vec::new();
    write_labels(&mut text, labels.labels()).expect("writing to memory");
    let again = parse_labels(&text[..]).expect("written labels parse");
    assert_eq!(again.labels(), labels.labels());
});
