use super::*;
use crate::histogram::ZERO_COUNT_VALUE;
use crate::params::Normalization;
use predator_messages::{APS_MAX_PIXELS, DAVIS240_HEIGHT, DAVIS240_WIDTH};
use proptest::prelude::*;

/// What a callback saw of one frame.
#[derive(Debug, Clone, PartialEq)]
struct Seen {
    values: Vec<f32>,
    first: i64,
    last: i64,
    count: u32,
    filtered: u32,
    side: u16,
}

fn collect(acc: &mut Accumulator, events: &[DvsEvent]) -> Vec<Seen> {
    let mut seen = Vec::new();
    acc.push_events(events, |f| {
        seen.push(Seen {
            values: f.values().to_vec(),
            first: f.first_t_us(),
            last: f.last_t_us(),
            count: f.event_count(),
            filtered: f.filtered_events(),
            side: f.side(),
        })
    });
    seen
}

fn unfiltered(n: u32) -> AccumulatorParams {
    AccumulatorParams {
        events_per_frame: n,
        filter_enabled: false,
        ..Default::default()
    }
}

fn davis(params: &AccumulatorParams) -> Accumulator {
    Accumulator::new(params, DAVIS240_WIDTH, DAVIS240_HEIGHT).expect("valid")
}

/// `n` ON events at `(100, 100)`, 1 µs apart, from `t0`.
fn burst(t0: i64, n: usize) -> Vec<DvsEvent> {
    (0..n)
        .map(|i| DvsEvent::new(t0 + i as i64, 100, 100, true))
        .collect()
}

#[test]
fn new_validates_params_and_sensor_size() {
    let bad = AccumulatorParams {
        side: 40,
        ..Default::default()
    };
    let Err(e) = Accumulator::new(&bad, 240, 180) else {
        panic!("side 40 accepted")
    };
    assert!(
        matches!(&e, SetupError::Params(p) if p.parameter() == "side"),
        "{e}"
    );
    assert!(matches!(
        Accumulator::new(&AccumulatorParams::default(), 0, 180).err(),
        Some(SetupError::SensorSize {
            width: 0,
            height: 180
        })
    ));
    let acc = davis(&AccumulatorParams::default());
    assert_eq!((acc.width(), acc.height(), acc.side()), (240, 180, 36));
    assert_eq!(acc.filter().dt_us(), 10_000);
}

#[test]
fn the_event_that_exceeds_n_completes_the_frame() {
    let mut acc = davis(&unfiltered(3));
    assert!(
        collect(&mut acc, &burst(0, 3)).is_empty(),
        "3 = N is not enough"
    );
    assert_eq!(acc.pending_events(), 3);
    let frames = collect(&mut acc, &burst(3, 1));
    assert_eq!(frames.len(), 1, "the 4th event (N + 1) completes it");
    assert_eq!(
        (frames[0].first, frames[0].last, frames[0].count),
        (0, 3, 4)
    );
    assert_eq!(acc.pending_events(), 0);
}

#[test]
fn one_call_can_complete_several_frames() {
    let mut acc = davis(&unfiltered(3));
    let frames = collect(&mut acc, &burst(0, 10));
    let spans: Vec<_> = frames.iter().map(|f| (f.first, f.last, f.count)).collect();
    assert_eq!(spans, [(0, 3, 4), (4, 7, 4)]);
    assert_eq!(acc.pending_events(), 2);
    assert_eq!(acc.frames_emitted(), 2);
    // 4 ON events in one bin, sigma at its floor: that bin is 1, the rest grey.
    let k = acc.histogram().bin_index(100, 100).unwrap();
    for f in &frames {
        assert_eq!(f.side, 36);
        assert_eq!(f.values.len(), 36 * 36);
        assert_eq!(f.values[k], 1.0);
        assert_eq!(
            f.values.iter().filter(|v| **v == ZERO_COUNT_VALUE).count(),
            1295
        );
    }
}

#[test]
fn frames_of_5001_events_by_default() {
    let mut acc = davis(&AccumulatorParams {
        filter_enabled: false,
        ..Default::default()
    });
    assert!(collect(&mut acc, &burst(0, 5000)).is_empty());
    let frames = collect(&mut acc, &burst(5000, 5001));
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].count, 5001);
    assert_eq!(acc.pending_events(), 5000);
}

#[test]
fn flush_emits_a_short_frame_and_nothing_when_empty() {
    let mut acc = davis(&unfiltered(3));
    collect(&mut acc, &burst(0, 2));
    let mut counts = Vec::new();
    acc.flush(|f| counts.push(f.event_count()));
    acc.flush(|f| counts.push(f.event_count()));
    assert_eq!(counts, [2]);
}

#[test]
fn time_mode_cuts_at_period_boundaries_by_event_time() {
    let mut acc = davis(&AccumulatorParams {
        mode: FrameMode::Time,
        frame_period_ms: 10.0,
        filter_enabled: false,
        ..Default::default()
    });
    let ev = |t| DvsEvent::new(t, 10, 10, false);
    let events = [
        ev(1_000),
        ev(5_000),
        ev(10_999), // window [1000, 11000)
        ev(11_000), // window [11000, 21000)
        ev(35_000), // [21000, 31000) is empty: [31000, 41000)
        ev(40_999),
        ev(41_000),
    ];
    let frames = collect(&mut acc, &events);
    let spans: Vec<_> = frames.iter().map(|f| (f.first, f.last, f.count)).collect();
    assert_eq!(
        spans,
        [(1_000, 10_999, 3), (11_000, 11_000, 1), (35_000, 40_999, 2)]
    );
    assert_eq!(acc.pending_events(), 1);
    // Time going backwards starts a new grid at that event.
    let frames = collect(&mut acc, &[ev(500), ev(10_499), ev(10_500)]);
    let spans: Vec<_> = frames.iter().map(|f| (f.first, f.last, f.count)).collect();
    assert_eq!(spans, [(41_000, 41_000, 1), (500, 10_499, 2)]);
    assert_eq!(acc.time_jumps(), 1);
}

#[test]
fn time_mode_ignores_events_per_frame() {
    let mut acc = davis(&AccumulatorParams {
        mode: FrameMode::Time,
        events_per_frame: 2,
        filter_enabled: false,
        ..Default::default()
    });
    let mut events = burst(0, 10);
    events.push(DvsEvent::new(33_000, 1, 1, true));
    let frames = collect(&mut acc, &events);
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].count, 10);
}

#[test]
fn the_rate_limit_drops_and_counts_frames() {
    let mut acc = davis(&AccumulatorParams {
        min_frame_interval_ms: 10.0,
        ..unfiltered(1)
    });
    // Frames of 2 events, 1 ms apart: last events at 1, 3, 5, ... ms.
    let events: Vec<DvsEvent> = (0..30)
        .map(|i| DvsEvent::new(i * 1000, 5, 5, true))
        .collect();
    let frames = collect(&mut acc, &events);
    let lasts: Vec<_> = frames.iter().map(|f| f.last).collect();
    assert_eq!(lasts, [1_000, 11_000, 21_000]);
    assert_eq!(acc.frames_emitted(), 3);
    assert_eq!(acc.frames_dropped_by_rate_limit(), 12);
}

#[test]
fn the_filter_runs_before_accumulation_and_its_rejects_are_counted() {
    let params = AccumulatorParams {
        filter_let_first_event_through: false,
        ..unfiltered(2)
    };
    let mut acc = davis(&AccumulatorParams {
        filter_enabled: true,
        ..params
    });
    let events = [
        DvsEvent::new(0, 50, 50, true), // no support: filtered, stamps around (50, 50)
        DvsEvent::new(10, 200, 20, true), // isolated: filtered
        DvsEvent::new(20, 51, 50, true), // supported: passes
        DvsEvent::new(30, 240, 0, true), // outside the sensor: rejected
        DvsEvent::new(40, 50, 51, false), // passes
        DvsEvent::new(20_000, 49, 50, true), // support expired: filtered
        DvsEvent::new(20_001, 50, 50, true), // supported by (49, 50) at 20000: passes
    ];
    let frames = collect(&mut acc, &events);
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].count, 3);
    assert_eq!(frames[0].filtered, 4);
    assert_eq!((frames[0].first, frames[0].last), (20, 20_001));
    assert_eq!(acc.events_passed(), 3);
    assert_eq!(acc.events_filtered(), 4);
    // Without the filter only the event outside the sensor is rejected.
    let mut acc = davis(&params);
    let frames = collect(&mut acc, &events);
    let counts: Vec<_> = frames.iter().map(|f| (f.count, f.filtered)).collect();
    assert_eq!(counts, [(3, 0), (3, 1)]);
}

#[test]
fn a_batch_that_starts_earlier_resets_the_filter() {
    let mut acc = davis(&AccumulatorParams {
        filter_let_first_event_through: false,
        ..Default::default()
    });
    collect(&mut acc, &[DvsEvent::new(1_000_000, 50, 50, true)]);
    assert_eq!(acc.filter().stamp_at(51, 50), Some(1_000_000));
    // Without the reset, (51, 50) would pass (t - stamp < 0 < dt).
    collect(&mut acc, &[DvsEvent::new(0, 51, 50, true)]);
    assert_eq!(acc.time_jumps(), 1);
    assert_eq!(acc.events_passed(), 0);
    assert_eq!(acc.filter().stamp_at(50, 50), Some(0));
}

#[test]
fn write_to_fills_everything_but_the_stamp() {
    let mut acc = davis(&unfiltered(1));
    let mut input = Box::new(CnnInput {
        stamp: predator_messages::Stamp {
            seq: 7,
            ..Default::default()
        },
        first_t_us: -1,
        last_t_us: -1,
        event_count: 99,
        filtered_events: 99,
        side: 1,
        origin: 9,
        reserved: [1; 5],
        values: [9.0; CNN_MAX_SIDE * CNN_MAX_SIDE],
    });
    let mut expected = Vec::new();
    acc.push_events(
        &[
            DvsEvent::new(5, 0, 0, true),
            DvsEvent::new(6, 240, 0, true),
            DvsEvent::new(8, 239, 179, false),
        ],
        |f| {
            f.write_to(&mut input);
            expected = f.values().to_vec();
        },
    );
    assert_eq!(input.stamp.seq, 7);
    assert_eq!((input.first_t_us, input.last_t_us), (5, 8));
    assert_eq!((input.event_count, input.filtered_events), (2, 1));
    assert_eq!((input.side, input.origin), (36, INPUT_ORIGIN_DVS));
    assert_eq!(input.reserved, [0; 5]);
    assert_eq!(input.image(), Some(&expected[..]));
    // Counts +1 (bottom-left) and -1 (top-right): mean 0, sigma 1, (c + 3) / 6.
    assert!(
        (expected[35 * 36] - 4.0 / 6.0).abs() < 1e-6,
        "ON at the bottom-left"
    );
    assert!(
        (expected[35] - 2.0 / 6.0).abs() < 1e-6,
        "OFF at the top-right"
    );
    assert!(input.values[36 * 36..].iter().all(|v| *v == 0.0));
}

#[test]
fn push_aps_fills_an_aps_input() {
    let mut acc = davis(&AccumulatorParams {
        side: 54,
        ..Default::default()
    });
    let mut frame = Box::new(ApsFrame {
        stamp: Default::default(),
        frame_start_t_us: 10,
        frame_end_t_us: 40,
        exposure_start_t_us: 20,
        exposure_end_t_us: 30,
        width: 240,
        height: 180,
        reserved: 0,
        pixels: [0; APS_MAX_PIXELS],
    });
    frame.pixels[0] = 1000; // (0, 0): bottom-left
    let mut input = Box::new(CnnInput {
        stamp: Default::default(),
        first_t_us: 0,
        last_t_us: 0,
        event_count: 5,
        filtered_events: 5,
        side: 0,
        origin: INPUT_ORIGIN_DVS,
        reserved: [3; 5],
        values: [7.0; CNN_MAX_SIDE * CNN_MAX_SIDE],
    });
    acc.push_aps(&frame, &mut input).unwrap();
    assert_eq!((input.first_t_us, input.last_t_us), (20, 30));
    assert_eq!((input.event_count, input.filtered_events), (0, 0));
    assert_eq!((input.side, input.origin), (54, INPUT_ORIGIN_APS));
    assert_eq!(input.reserved, [0; 5]);
    let image = input.image().unwrap();
    assert_eq!(image[53 * 54], 1.0);
    assert_eq!(image.iter().filter(|v| **v == 0.0).count(), 54 * 54 - 1);
    assert!(input.values[54 * 54..].iter().all(|v| *v == 0.0));
    (frame.width, frame.height) = (400, 260); // 104000 > 346 * 260 pixels
    let before = input.values;
    assert!(matches!(
        acc.push_aps(&frame, &mut input),
        Err(ApsError::TooLarge { width: 400, .. })
    ));
    assert_eq!(input.values, before, "left as it was");
}

#[test]
fn linear_all_bins_is_selectable() {
    let mut acc = davis(&AccumulatorParams {
        normalization: Normalization::LinearAllBins,
        ..unfiltered(3)
    });
    let frames = collect(&mut acc, &burst(0, 4));
    // p = 0.5 + 4/400 in one bin, 0.5 elsewhere; zero bins are no longer 127/255.
    assert!(frames[0].values.iter().all(|v| *v != ZERO_COUNT_VALUE));
}

#[test]
fn reset_drops_the_frame_in_progress() {
    let mut acc = davis(&unfiltered(3));
    collect(&mut acc, &burst(0, 3));
    acc.reset();
    assert_eq!(acc.pending_events(), 0);
    assert!(collect(&mut acc, &burst(3, 3)).is_empty());
    assert_eq!(collect(&mut acc, &burst(6, 1)).len(), 1);
}

fn events_strategy() -> impl Strategy<Value = Vec<DvsEvent>> {
    proptest::collection::vec((0i64..3000, 0u16..250, 0u16..190, any::<bool>()), 0..3000).prop_map(
        |v| {
            let mut t = 0;
            v.into_iter()
                .map(|(dt, x, y, p)| {
                    t += dt;
                    DvsEvent::new(t, x, y, p)
                })
                .collect()
        },
    )
}

proptest! {
    #[test]
    fn frames_hold_n_plus_one_and_events_are_conserved(
        events in events_strategy(),
        n in 1u32..40,
        filter_enabled in any::<bool>(),
        let_first in any::<bool>(),
        time_mode in any::<bool>(),
        split in 0usize..3000,
    ) {
        let params = AccumulatorParams {
            events_per_frame: n,
            filter_enabled,
            filter_let_first_event_through: let_first,
            filter_dt_ms: 2.0,
            mode: if time_mode { FrameMode::Time } else { FrameMode::Events },
            frame_period_ms: 20.0,
            ..Default::default()
        };
        let mut acc = davis(&params);
        let split = split.min(events.len());
        let mut frames = collect(&mut acc, &events[..split]);
        frames.extend(collect(&mut acc, &events[split..]));
        prop_assert_eq!(acc.events_passed() + acc.events_filtered(), events.len() as u64);
        let emitted: u64 = frames.iter().map(|f| u64::from(f.count)).sum();
        prop_assert_eq!(emitted + u64::from(acc.pending_events()), acc.events_passed());
        prop_assert_eq!(acc.frames_emitted(), frames.len() as u64);
        for f in &frames {
            if !time_mode {
                prop_assert_eq!(f.count, n + 1);
            } else {
                prop_assert!(f.count >= 1);
                prop_assert!(f.last - f.first < 20_000);
            }
            prop_assert!(f.first <= f.last);
            prop_assert!(f.values.iter().all(|v| (0.0..=1.0).contains(v)));
        }
        if !filter_enabled {
            let outside = events.iter().filter(|e| e.x >= 240 || e.y >= 180).count();
            prop_assert_eq!(acc.events_filtered(), outside as u64);
        }
    }
}

#[test]
fn the_aps_gate_follows_the_dvs_event_rate_over_its_window() {
    let params = AccumulatorParams {
        aps_min_event_rate_hz: 10_000.0,
        aps_rate_window_ms: 100.0,
        ..AccumulatorParams::default()
    };
    let mut acc = Accumulator::new(&params, 240, 180).unwrap();
    assert!(!acc.aps_wanted(), "no events yet: nothing moves");
    // 2000 events within 100 ms: 20 kHz.
    let busy: Vec<DvsEvent> = (0..2000)
        .map(|i| DvsEvent::new(i * 50, 10, 10, true))
        .collect();
    acc.push_events(&busy, |_| {});
    assert!(
        (acc.dvs_event_rate_hz() - 20_000.0).abs() < 1.0,
        "{}",
        acc.dvs_event_rate_hz()
    );
    assert!(acc.aps_wanted());
    // Then one event 1 s later: the busy batch left the window.
    acc.push_events(&[DvsEvent::new(1_100_000, 10, 10, true)], |_| {});
    assert!((acc.dvs_event_rate_hz() - 10.0).abs() < 1e-6);
    assert!(!acc.aps_wanted());
    assert_eq!(acc.aps_dropped(), 2);

    let off = AccumulatorParams {
        aps_enabled: false,
        ..AccumulatorParams::default()
    };
    let mut acc = Accumulator::new(&off, 240, 180).unwrap();
    assert!(!acc.aps_wanted());
    let on = AccumulatorParams::default();
    let mut acc = Accumulator::new(&on, 240, 180).unwrap();
    assert!(acc.aps_wanted(), "threshold 0: every APS frame is wanted");
}

#[test]
fn without_dvs_the_events_make_no_input_but_still_count_for_the_aps_gate() {
    let params = AccumulatorParams {
        dvs_enabled: false,
        events_per_frame: 3,
        aps_min_event_rate_hz: 1.0,
        ..AccumulatorParams::default()
    };
    let mut acc = davis(&params);
    let events: Vec<DvsEvent> = (0..100)
        .map(|i| DvsEvent::new(i * 100, 120, 90, true))
        .collect();
    let mut frames = 0;
    acc.push_events(&events, |_| frames += 1);
    assert_eq!(frames, 0);
    assert!(acc.dvs_event_rate_hz() > 1.0);
    assert!(acc.aps_wanted());
}
