//! Whole recordings against what a hostile or broken file does to them: cut short inside a
//! record in every format, time spans far beyond the file's size, and the pacing of their
//! replay.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use predator_messages::DvsEvent;

use crate::aedat3::tests::{header, packet, polarity, DAVIS240};
use crate::aedat4::tests::{events_fb, file};
use crate::aedat4::Compression;
use crate::pacing::Pacer;
use crate::recording::{Recording, Truncation};
use crate::test_support::Rng;
use crate::timeline::{summarize, DEFAULT_MAX_BINS};
use crate::Packet;

/// A folder of its own for one test.
struct Dir(PathBuf);

impl Dir {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("predator-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let path = self.0.join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The events of `path` read packet by packet, and where it was cut.
fn read_sequential(path: &std::path::Path) -> (Vec<i64>, Option<Truncation>, u64) {
    let mut r = Recording::open(path).unwrap();
    let (mut times, mut packet) = (Vec::new(), Packet::default());
    while r.next_packet(&mut packet).unwrap() {
        times.extend(packet.events.iter().map(|e| e.t_us));
    }
    assert!(
        !r.next_packet(&mut packet).unwrap(),
        "the end stays the end"
    );
    (times, r.truncated(), r.counts().skipped)
}

/// The same through `for_each_packet` (AEDAT 4.0: decoded on several threads).
fn read_each(path: &std::path::Path) -> (Vec<i64>, Option<Truncation>, u64) {
    let mut r = Recording::open(path).unwrap();
    let mut times = Vec::new();
    r.for_each_packet(|p, _| {
        times.extend(p.events.iter().map(|e| e.t_us));
        std::ops::ControlFlow::Continue(())
    })
    .unwrap();
    (times, r.truncated(), r.counts().skipped)
}

/// An AEDAT 3.1 file of two packets of two events each; the offset of the second packet.
fn aedat3_two_packets(overflow: i32) -> (Vec<u8>, u64) {
    let mut bytes = header(DAVIS240);
    bytes.extend(packet(
        1,
        8,
        0,
        &[
            polarity(10, 1, 1, true, true),
            polarity(20, 2, 2, true, true),
        ],
    ));
    let second = bytes.len() as u64;
    bytes.extend(packet(
        1,
        8,
        overflow,
        &[
            polarity(30, 3, 3, true, true),
            polarity(40, 4, 4, true, true),
        ],
    ));
    (bytes, second)
}

#[test]
fn a_recording_cut_inside_a_record_reads_up_to_the_cut_in_every_format() {
    let dir = Dir::new("cut");

    // AEDAT 2.0: three 8-byte event records, the last one missing 3 bytes.
    let mut w = crate::aedat2::Aedat2Writer::new(Vec::new()).unwrap();
    let events: Vec<DvsEvent> = (0..3).map(|i| DvsEvent::new(i * 10, 1, 2, true)).collect();
    w.write_events(&events).unwrap();
    let whole = w.finish().unwrap();
    let v2 = dir.write("v2.aedat", &whole[..whole.len() - 3]);
    let cut = Some(Truncation {
        offset: whole.len() as u64 - 8,
        missing_bytes: 3,
    });
    assert_eq!(read_sequential(&v2), (vec![0, 10], cut, 1));
    assert_eq!(read_each(&v2), (vec![0, 10], cut, 1));

    // AEDAT 3.1: the second packet lacks 5 bytes of its last event.
    let (whole, second) = aedat3_two_packets(0);
    let v3 = dir.write("v3.aedat", &whole[..whole.len() - 5]);
    let cut = Some(Truncation {
        offset: second,
        missing_bytes: 5,
    });
    assert_eq!(read_sequential(&v3), (vec![10, 20], cut, 1));
    assert_eq!(read_each(&v3), (vec![10, 20], cut, 1));
    // Cut inside the second packet's header: the same place, 20 bytes of it missing.
    let v3h = dir.write("v3h.aedat", &whole[..second as usize + 8]);
    let (times, truncated, _) = read_sequential(&v3h);
    assert_eq!(
        (times, truncated.map(|t| t.missing_bytes)),
        (vec![10, 20], Some(20))
    );

    // AEDAT 4.0, finished (with the data table a cut file lacks): the second packet lacks 5
    // bytes, sequentially and decoded on several threads.
    let packets = vec![
        (0, events_fb(&[(10, 1, 1, true), (20, 2, 2, true)])),
        (0, events_fb(&[(30, 3, 3, true)])),
    ];
    let whole = file(Compression::None, &packets, true);
    let table_bytes = 4 + 16;
    let body_end = whole.len() - table_bytes;
    let second = (body_end - 8 - packets[1].1.len()) as u64;
    let v4 = dir.write("v4.aedat4", &whole[..body_end - 5]);
    let cut = Some(Truncation {
        offset: second,
        missing_bytes: 5,
    });
    assert_eq!(read_sequential(&v4), (vec![10, 20], cut, 1));
    assert_eq!(read_each(&v4), (vec![10, 20], cut, 1));
    // Cut between the two packets: the header still says where the data table is.
    let v4b = dir.write("v4b.aedat4", &whole[..second as usize]);
    let (times, truncated, skipped) = read_each(&v4b);
    assert_eq!(
        (times, truncated.map(|t| t.offset), skipped),
        (vec![10, 20], Some(second), 1)
    );
    // Only the data table lost: every packet is there, nothing is missing from them.
    let v4t = dir.write("v4t.aedat4", &whole[..body_end]);
    assert_eq!(read_each(&v4t), (vec![10, 20, 30], None, 0));

    // A file cut inside its header is no recording: still refused.
    let v3_header = dir.write("v3-header.aedat", &header(DAVIS240)[..20]);
    assert!(Recording::open(&v3_header).is_err());
}

#[test]
fn a_huge_timestamp_jump_gives_a_bounded_rate_profile_and_is_reported_at_its_packet() {
    let dir = Dir::new("jump");
    // The second packet's overflow moves time 2^62 µs ahead: a 144-byte file.
    let (bytes, second) = aedat3_two_packets(i32::MAX);
    let path = dir.write("jump.aedat", &bytes);
    let mut r = Recording::open(&path).unwrap();
    let s = summarize(&mut r, |_| {}).unwrap();
    assert!(s.rate.counts().len() <= DEFAULT_MAX_BINS);
    assert_eq!(s.rate.counts().iter().sum::<u64>(), 4);
    assert!(s.rate.bin_us() >= (1 << 62) / DEFAULT_MAX_BINS as i64);
    assert_eq!((s.jumps.forward, s.jumps.backward), (1, 0));
    let jump = s.jumps.first[0];
    assert_eq!((jump.offset, jump.from_t_us), (second, 20));
    assert_eq!(jump.to_t_us, (i64::from(i32::MAX) << 31) | 30);
    assert_eq!(s.truncated, None);
}

/// A valid AEDAT 2.0 header and `len` random bytes behind it.
fn random_aedat2(len: usize) -> Vec<u8> {
    let mut bytes =
        b"#!AER-DAT2.0\r\n# AEChip: eu.seebetter.ini.chips.davis.DAVIS240C\r\n".to_vec();
    let mut rng = Rng(0x5EED_0F2A_D7E5_1234);
    bytes.extend((0..len).map(|_| rng.next() as u8));
    bytes
}

#[test]
fn random_words_behind_a_valid_header_give_a_bounded_rate_profile() {
    let dir = Dir::new("random");
    // 300 kB: every other record wraps the clock (2^32 µs), a span of about 10^13 µs that took
    // 10^8 bins of 100 ms (3 GB) before the bins were capped.
    let path = dir.write("random.aedat", &random_aedat2(300_000));
    let mut r = Recording::open(&path).unwrap();
    let s = summarize(&mut r, |_| {}).unwrap();
    let events = r.counts().events;
    assert!(events > 100, "{events}");
    assert!(s.rate.counts().len() <= DEFAULT_MAX_BINS);
    assert_eq!(s.rate.counts().iter().sum::<u64>(), events);
    assert!(s.jumps.forward + s.jumps.backward > 100);
    assert_eq!(
        s.jumps.first.len(),
        crate::timeline::DEFAULT_MAX_LISTED_JUMPS
    );
    let span = s.last_t_us.unwrap() - s.first_t_us.unwrap();
    assert!(span > 1_000_000_000_000, "{span} µs");
}

#[test]
fn the_replay_of_a_recording_with_jumps_never_waits_longer_than_the_gap_limit() {
    let dir = Dir::new("pace");
    let (jump, _) = aedat3_two_packets(i32::MAX);
    let files = [
        dir.write("jump.aedat", &jump),
        dir.write("random.aedat", &random_aedat2(100_000)),
    ];
    for path in files {
        for speed in [0.5, 1.0, 8.0] {
            let (times, _, _) = read_sequential(&path);
            let max_gap_us = 2_000_000;
            let mut pacer = Pacer::with_max_gap(speed, max_gap_us);
            // A fake clock: each item is published exactly when due.
            let mut now = Instant::now();
            let limit =
                Duration::from_secs_f64(max_gap_us as f64 / 1e6 / speed) + Duration::from_micros(1);
            let mut skips = 0;
            for t in times {
                let due = pacer.due(t, now);
                assert!(due.at >= now, "{}", path.display());
                assert!(due.at - now <= limit, "{}: {t} µs", path.display());
                skips += usize::from(due.skipped.is_some());
                now = due.at;
            }
            assert!(skips >= 1, "{}", path.display());
        }
    }
}

/// What the fuzz targets check of every decoded recording (`fuzz/fuzz_targets/timeline.rs`),
/// here for the normal test suite: the rate summary and jump list stay within their bounds, and
/// a replay's pacer never schedules a batch more than the gap limit after the one before it.
struct TimelineCheck {
    rate: crate::timeline::RateProfile,
    jumps: crate::timeline::JumpDetector,
    pacer: Pacer,
    now: Instant,
    limit: Duration,
    events: u64,
}

impl TimelineCheck {
    const SPEED: f64 = 0.5;
    const LIMITS: crate::pacing::BatchLimits = crate::pacing::BatchLimits {
        max_events: 8192,
        max_span_us: 1_000,
    };

    fn new() -> Self {
        let gap = crate::pacing::DEFAULT_MAX_GAP_US + Self::LIMITS.max_span_us;
        Self {
            rate: crate::timeline::RateProfile::default(),
            jumps: crate::timeline::JumpDetector::default(),
            pacer: Pacer::with_max_gap(Self::SPEED, crate::pacing::DEFAULT_MAX_GAP_US),
            now: Instant::now(),
            limit: Duration::from_secs_f64(gap as f64 / Self::SPEED / 1e6)
                + Duration::from_micros(1),
            events: 0,
        }
    }

    fn push(&mut self, packet: &Packet, offset: u64) {
        for e in &packet.events {
            self.rate.push(e.t_us);
            self.jumps.push(e.t_us, offset);
        }
        self.events += packet.events.len() as u64;
        assert!(self.rate.counts().len() <= DEFAULT_MAX_BINS);
        assert_eq!(self.rate.counts().iter().sum::<u64>(), self.events);
        for batch in crate::pacing::batches(&packet.events, Self::LIMITS) {
            let due = self.pacer.due(batch[0].t_us, self.now);
            assert!(due.at >= self.now && due.at - self.now <= self.limit);
            self.now = due.at;
        }
    }
}

/// Reads `bytes` as every format, checking what is decoded.
fn check_timeline(bytes: &[u8]) {
    let split = crate::aedat2::Aedat2Options {
        split_at_jump_us: Some(1_000_000),
        ..crate::aedat2::Aedat2Options::default()
    };
    if let Ok(mut r) = crate::aedat2::Aedat2Reader::with_options(bytes, split) {
        let (mut check, mut packet) = (TimelineCheck::new(), Packet::default());
        let mut offset = r.stats().bytes_read;
        let mut events = Vec::new();
        while let Ok(true) = r.next_packet(251, &mut packet) {
            check.push(&packet, offset);
            events.extend_from_slice(&packet.events);
            offset = r.stats().bytes_read;
        }
        // Split where the time jumps or not, the same events come out.
        let mut whole = crate::aedat2::Aedat2Reader::new(bytes).unwrap();
        let mut unsplit = Vec::new();
        while let Ok(true) = whole.next_packet(251, &mut packet) {
            unsplit.extend_from_slice(&packet.events);
        }
        assert_eq!(events, unsplit);
    }
    if let Ok(mut r) = crate::aedat3::Aedat3Reader::new(bytes) {
        let (mut check, mut packet) = (TimelineCheck::new(), Packet::default());
        let mut offset = r.stats().bytes_read;
        for _ in 0..10_000 {
            match r.next_packet(&mut packet) {
                Ok(true) => check.push(&packet, offset),
                Ok(false) | Err(_) => break,
            }
            offset = r.stats().bytes_read;
        }
    }
    if let Ok(mut r) = crate::aedat4::Aedat4Reader::new(bytes) {
        let (mut check, mut packet) = (TimelineCheck::new(), Packet::default());
        for _ in 0..10_000 {
            match r.next_packet(&mut packet) {
                Ok(true) => check.push(&packet, r.last_packet().map_or(0, |p| p.offset)),
                Ok(false) => break,
                Err(_) => {}
            }
        }
    }
}

#[test]
fn mutated_recordings_keep_their_rate_summary_and_replay_pacing_in_bounds() {
    let mut rng = Rng(0x0DD_BA11_CAFE_F00D);
    let mut w = crate::aedat2::Aedat2Writer::new(Vec::new()).unwrap();
    let events: Vec<DvsEvent> = (0..64)
        .map(|i| DvsEvent::new(i * 997, 1, 2, true))
        .collect();
    w.write_events(&events).unwrap();
    let originals = [
        w.finish().unwrap(),
        random_aedat2(4_000),
        aedat3_two_packets(i32::MAX).0,
        crate::aedat3::tests::sample_file(),
        file(
            Compression::None,
            &crate::aedat4::tests::sample_packets(),
            true,
        ),
    ];
    for original in &originals {
        check_timeline(original);
        for _ in 0..300 {
            let mut bytes = original.clone();
            crate::test_support::mutate(&mut rng, &mut bytes);
            check_timeline(&bytes);
        }
    }
}

#[test]
fn an_aedat2_time_jump_is_reported_at_the_byte_of_its_record() {
    let dir = Dir::new("jump2");
    let mut w = crate::aedat2::Aedat2Writer::new(Vec::new()).unwrap();
    let times = [0, 10, 5_000_000, 5_000_010, 3, 4];
    let events: Vec<DvsEvent> = times
        .iter()
        .map(|&t| DvsEvent::new(t, 1, 2, true))
        .collect();
    w.write_events(&events).unwrap();
    let bytes = w.finish().unwrap();
    let body = (bytes.len() - 8 * times.len()) as u64;
    let path = dir.write("jump.aedat", &bytes);
    let mut r = Recording::open(&path).unwrap();
    let s = summarize(&mut r, |_| {}).unwrap();
    let at: Vec<(u64, i64)> = s
        .jumps
        .first
        .iter()
        .map(|j| (j.offset, j.delta_us))
        .collect();
    assert_eq!(at, vec![(body + 16, 4_999_990), (body + 32, -5_000_007)]);
    assert_eq!(r.counts().events, 6, "splitting packets loses nothing");
}
