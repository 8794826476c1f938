//! The DVS pixel model against ESIM/v2e's definitions, on synthetic images.

use predator_camera::{CameraParams, HEIGHT, PIXELS, WIDTH};

use crate::{dvs, quiet_params, run};

/// Column-major image: columns `< edge` at `left`, the others at `right`.
fn edge_image(edge: usize, left: f32, right: f32) -> Vec<f32> {
    (0..PIXELS)
        .map(|p| if p / HEIGHT < edge { left } else { right })
        .collect()
}

#[test]
fn a_moving_edge_gives_events_of_the_right_polarity_at_the_right_pixels_and_times() {
    let params = CameraParams::noiseless();
    let mut sim = dvs(&params);
    // A bright region grows to the right by one column per render (1 ms): column 100 turns
    // bright between 0 and 1000 µs, column 101 between 1000 and 2000 µs.
    let frames = (0..3).map(|i| edge_image(100 + i, 1.0, 0.1));
    let events = run(&mut sim, frames, 1000);
    let dl = (1.001f64 / 0.101).ln();
    let per_pixel = (dl / 0.25).floor() as usize; // 9
    assert_eq!(events.len(), 2 * HEIGHT * per_pixel);
    assert!(events.iter().all(|e| e.on), "brighter: ON only");
    for (col, t0) in [(100u16, 0i64), (101, 1000)] {
        let mine: Vec<_> = events.iter().filter(|e| e.x == col).collect();
        assert_eq!(mine.len(), HEIGHT * per_pixel);
        let row0: Vec<i64> = mine.iter().filter(|e| e.y == 0).map(|e| e.t_us).collect();
        let expected: Vec<i64> = (1..=per_pixel)
            .map(|n| t0 + (1000.0 * n as f64 * 0.25 / dl).round() as i64)
            .collect();
        assert_eq!(row0, expected);
    }
    // And back: the edge retreating gives OFF events.
    let back = run(
        &mut dvs(&params),
        (0..2).map(|i| edge_image(101 - i, 1.0, 0.1)),
        1000,
    );
    assert_eq!(back.len(), HEIGHT * per_pixel);
    assert!(back.iter().all(|e| !e.on && e.x == 100));
}

#[test]
fn events_of_one_interval_come_out_sorted_by_time() {
    let mut sim = dvs(&CameraParams::noiseless());
    let frames = (0..4).map(|i| edge_image(50 + 30 * i, 2.0, 0.05));
    let events = run(&mut sim, frames, 1000);
    assert!(!events.is_empty());
    assert!(events.windows(2).all(|w| w[0].t_us <= w[1].t_us));
}

#[test]
fn the_event_count_of_a_brightness_ramp_equals_the_log_change_over_the_threshold() {
    let params = CameraParams {
        on_threshold: 0.2,
        off_threshold: 0.3,
        ..CameraParams::noiseless()
    };
    let mut sim = dvs(&params);
    // Linear intensity ramp 0.2 -> 1.0 over 10 renders, then back down to 0.2.
    let up: Vec<f32> = (0..=10).map(|i| 0.2 + 0.08 * i as f32).collect();
    let levels: Vec<f32> = up.iter().chain(up.iter().rev().skip(1)).copied().collect();
    let events = run(&mut sim, levels.iter().map(|&l| vec![l; PIXELS]), 1000);
    let dl = (1.001f64 / 0.201).ln();
    let (on, off) = (
        (dl / 0.2).floor() as usize,
        events.iter().filter(|e| !e.on).count(),
    );
    assert_eq!(events.iter().filter(|e| e.on).count(), on * PIXELS);
    // Down: from the last reference (0.2 * on below the top) by 0.3 steps.
    let down = (0.2 * on as f64 / 0.3).floor() as usize;
    assert_eq!(off, down * PIXELS);
    // Every pixel fires at the same interpolated times.
    let first: Vec<i64> = events
        .iter()
        .filter(|e| e.x == 0 && e.y == 0)
        .map(|e| e.t_us)
        .collect();
    let last: Vec<i64> = events
        .iter()
        .filter(|e| e.x == 239 && e.y == 179)
        .map(|e| e.t_us)
        .collect();
    assert_eq!(first, last);
    assert_eq!(first.len(), on + down);
}

#[test]
fn a_static_image_with_noise_off_gives_no_events() {
    let mut sim = dvs(&CameraParams::noiseless());
    let image = edge_image(120, 0.8, 0.05);
    assert!(run(&mut sim, (0..50).map(|_| image.clone()), 1000).is_empty());
}

#[test]
fn threshold_mismatch_has_the_configured_spread() {
    let params = CameraParams {
        threshold_sigma: 0.03,
        ..quiet_params()
    };
    let sim = dvs(&params);
    let (on, off) = sim.thresholds();
    for c in [on, off] {
        let n = c.len() as f64;
        let mean = c.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let var = c
            .iter()
            .map(|&v| (f64::from(v) - mean).powi(2))
            .sum::<f64>()
            / n;
        assert!((mean - 0.25).abs() < 0.001, "mean {mean}");
        assert!((var.sqrt() - 0.03).abs() < 0.001, "sigma {}", var.sqrt());
    }
    assert_ne!(on, off);
}

#[test]
fn the_refractory_period_spaces_a_pixels_events_and_delays_but_keeps_them() {
    let params = CameraParams {
        refractory_ms: 0.5,
        ..quiet_params()
    };
    let mut sim = dvs(&params);
    // One step of 9 thresholds in the first interval, then the image holds for 10 ms.
    let frames = std::iter::once(vec![0.1; PIXELS]).chain((0..10).map(|_| vec![1.0; PIXELS]));
    let events = run(&mut sim, frames, 1000);
    let mine: Vec<i64> = events
        .iter()
        .filter(|e| e.x == 7 && e.y == 9)
        .map(|e| e.t_us)
        .collect();
    assert_eq!(mine.len(), 9, "delayed, not lost: {mine:?}");
    assert!(mine.windows(2).all(|w| w[1] - w[0] >= 500), "{mine:?}");
    // Without it, all nine fire inside the first interval.
    let mut free = dvs(&quiet_params());
    let frames = std::iter::once(vec![0.1; PIXELS]).chain((0..10).map(|_| vec![1.0; PIXELS]));
    let all = run(&mut free, frames, 1000);
    assert!(all.iter().all(|e| e.t_us <= 1000) && all.len() == 9 * PIXELS);
}

#[test]
fn the_low_pass_makes_a_dark_step_lag_behind_a_bright_one() {
    let params = CameraParams {
        lowpass: true,
        ..quiet_params()
    };
    let mean_time = |lo: f32, hi: f32| {
        let mut sim = dvs(&params);
        let frames = std::iter::once(vec![lo; PIXELS]).chain((0..40).map(|_| vec![hi; PIXELS]));
        let events = run(&mut sim, frames, 1000);
        let ts: Vec<f64> = events
            .iter()
            .filter(|e| e.x == 0 && e.y == 0)
            .map(|e| e.t_us as f64)
            .collect();
        assert!(!ts.is_empty());
        ts.iter().sum::<f64>() / ts.len() as f64
    };
    let bright = mean_time(1.0, 4.0);
    let dark = mean_time(0.01, 0.04);
    assert!(dark > 3.0 * bright, "dark {dark} µs, bright {bright} µs");
}

#[test]
fn shot_noise_rate_matches_its_parameter_and_rises_in_the_dark() {
    let params = CameraParams {
        shot_noise_hz: 5.0,
        seed: 3,
        ..quiet_params()
    };
    let count = |level: f32, renders: usize| {
        let mut sim = dvs(&params);
        run(&mut sim, (0..=renders).map(|_| vec![level; PIXELS]), 1000)
    };
    let lit = count(1.0, 500); // 0.5 s
    let expected = 5.0 * PIXELS as f64 * 0.5;
    let n = lit.len() as f64;
    assert!(
        (n - expected).abs() < 4.0 * expected.sqrt(),
        "{n} vs {expected}"
    );
    let on = lit.iter().filter(|e| e.on).count() as f64;
    assert!(
        (on - n / 2.0).abs() < 4.0 * (n / 4.0).sqrt(),
        "{on} ON of {n}"
    );
    // Total darkness: (1 + 0.25) / 0.25 = 5 times the rate.
    let dark = count(0.0, 100).len() as f64; // 0.1 s
    let expected_dark = 25.0 * PIXELS as f64 * 0.1;
    assert!(
        (dark - expected_dark).abs() < 4.0 * expected_dark.sqrt(),
        "{dark} vs {expected_dark}"
    );
}

#[test]
fn leak_events_are_on_events_at_the_leak_rate() {
    let params = CameraParams {
        leak_hz: 2.0,
        seed: 4,
        ..quiet_params()
    };
    let mut sim = dvs(&params);
    let events = run(&mut sim, (0..=1000).map(|_| vec![0.5; PIXELS]), 1000);
    assert!(events.iter().all(|e| e.on));
    let per_pixel = events.len() as f64 / PIXELS as f64;
    assert!(
        (per_pixel - 2.0).abs() < 0.05,
        "{per_pixel} per pixel in 1 s"
    );
}

#[test]
fn hot_pixels_fire_at_their_rate_on_their_pixels_only() {
    let params = CameraParams {
        hot_pixels: 3,
        hot_pixel_hz: 200.0,
        seed: 5,
        ..quiet_params()
    };
    let mut sim = dvs(&params);
    let hot: Vec<usize> = sim.hot_pixel_indices().collect();
    assert_eq!(hot.len(), 3);
    let events = run(&mut sim, (0..=1000).map(|_| vec![0.5; PIXELS]), 1000);
    assert!(events
        .iter()
        .all(|e| hot.contains(&(e.x as usize * HEIGHT + e.y as usize))));
    let n = events.len() as f64;
    assert!((n - 600.0).abs() < 4.0 * 600f64.sqrt(), "{n}");
    assert!(events.iter().all(|e| (e.x as usize) < WIDTH));
}

/// ESIM written the plain way, in f64, one pixel at a time: the independent reimplementation
/// `predator sim render`'s files are meant for.
fn reference_events(
    frames: &[Vec<f32>],
    period_us: i64,
    c_on: f64,
    c_off: f64,
    eps: f64,
) -> Vec<(i64, u16, u16, bool)> {
    let mut out = Vec::new();
    for p in 0..PIXELS {
        let l = |f: usize| (f64::from(frames[f][p]) + eps).ln();
        let mut l_ref = l(0);
        for f in 1..frames.len() {
            let (la, lb) = (l(f - 1), l(f));
            let t0 = (f as i64 - 1) * period_us;
            loop {
                let (target, on) = if lb - l_ref >= c_on {
                    (l_ref + c_on, true)
                } else if l_ref - lb >= c_off {
                    (l_ref - c_off, false)
                } else {
                    break;
                };
                let t = t0 as f64 + period_us as f64 * (target - la) / (lb - la);
                out.push((
                    t.round() as i64,
                    (p / HEIGHT) as u16,
                    (p % HEIGHT) as u16,
                    on,
                ));
                l_ref = target;
            }
        }
    }
    out.sort();
    out
}

#[test]
fn noiseless_events_match_a_plain_f64_esim_reimplementation() {
    use predator_camera::rng::Rng;
    let params = CameraParams {
        on_threshold: 0.22,
        off_threshold: 0.31,
        ..CameraParams::noiseless()
    };
    let mut rng = Rng::new(77);
    // Random intensities, each pixel changing by up to about +-1.5 log units per render.
    let mut level: Vec<f64> = (0..PIXELS).map(|_| 0.05 + rng.uniform()).collect();
    let frames: Vec<Vec<f32>> = (0..5)
        .map(|_| {
            for v in level.iter_mut() {
                *v = (*v * (3.0 * rng.uniform() - 1.5).exp()).clamp(0.001, 20.0);
            }
            level.iter().map(|&v| v as f32).collect()
        })
        .collect();
    let mut sim = dvs(&params);
    let mine = run(&mut sim, frames.clone(), 1000);
    let mut ours: Vec<(i64, u16, u16, bool)> =
        mine.iter().map(|e| (e.t_us, e.x, e.y, e.on)).collect();
    ours.sort();
    let reference = reference_events(&frames, 1000, 0.22, 0.31, 0.001);
    assert!(reference.len() > 100_000, "{}", reference.len());
    // The same events, times within 1 µs (seeded: all 412 232 match today); only a crossing
    // within float rounding of a threshold may differ.
    let differ = reference.len().abs_diff(ours.len());
    assert!(
        differ * 100_000 <= reference.len(),
        "{} vs {}",
        ours.len(),
        reference.len()
    );
    let key = |e: &(i64, u16, u16, bool)| (e.1, e.2, e.3);
    let mut matched = 0usize;
    let (mut i, mut j) = (0, 0);
    let (mut a, mut b) = (ours.clone(), reference.clone());
    a.sort_by_key(|e| (key(e), e.0));
    b.sort_by_key(|e| (key(e), e.0));
    while i < a.len() && j < b.len() {
        if key(&a[i]) == key(&b[j]) && a[i].0.abs_diff(b[j].0) <= 1 {
            matched += 1;
            i += 1;
            j += 1;
        } else if (key(&a[i]), a[i].0) < (key(&b[j]), b[j].0) {
            i += 1;
        } else {
            j += 1;
        }
    }
    assert!(
        (reference.len() - matched) * 10_000 <= reference.len(),
        "{matched} of {} matched",
        reference.len()
    );
}
