//! The whole sensor: static scenes, determinism, APS frames, errors and model parameters.

use predator_camera::{
    BodyPose, CameraParams, DavisSim, Event, Scene, StepError, ADC_MAX, PIXELS, WIDTH,
};

fn scene() -> Scene {
    Scene {
        prey: Some(BodyPose {
            x: 4.0,
            y: 3.0,
            yaw: 0.4,
        }),
        people: vec![predator_camera::Cylinder::person(6.0, 4.2)],
        ..Scene::default()
    }
}

/// Steps `sim` through `n` renders 1 ms apart, the prey moving at 1 m/s to the right and the
/// camera turning at 0.2 rad/s when `moving`.
fn drive(sim: &mut DavisSim, n: i64, moving: bool) -> Vec<Event> {
    let mut s = scene();
    let mut events = Vec::new();
    for i in 0..n {
        if moving {
            if let Some(p) = s.prey.as_mut() {
                p.y = 3.0 - 0.001 * i as f64;
            }
            s.camera.yaw = 0.0002 * i as f64;
        }
        sim.step(&s, i * 1000, &mut events)
            .expect("increasing time");
    }
    events
}

#[test]
fn a_static_scene_with_noise_off_gives_no_events() {
    let mut sim = DavisSim::new(&CameraParams::noiseless()).expect("valid");
    assert_eq!(drive(&mut sim, 100, false), Vec::new());
}

#[test]
fn a_static_scene_with_noise_on_gives_background_activity_only() {
    let mut sim = DavisSim::new(&CameraParams::default()).expect("valid");
    let events = drive(&mut sim, 200, false);
    // 0.2 s: shot noise about 0.2 Hz (more in the dark) and leak 0.1 Hz per pixel, hot pixels
    // 4 x 30 Hz: some thousands of events, nothing like a moving scene.
    let rate = events.len() as f64 / 0.2;
    assert!(rate > 2_000.0 && rate < 100_000.0, "{rate} events/s");
}

#[test]
fn a_moving_prey_and_a_turning_camera_give_events_sorted_in_time() {
    let mut sim = DavisSim::new(&CameraParams::default()).expect("valid");
    let events = drive(&mut sim, 50, true);
    assert!(events.len() > 10_000, "{}", events.len());
    assert!(events.windows(2).all(|w| w[0].t_us <= w[1].t_us));
    assert!(events.iter().all(|e| (e.x as usize) < WIDTH && e.y < 180));
    let on = events.iter().filter(|e| e.on).count();
    assert!(on > events.len() / 5 && on < events.len() * 4 / 5);
}

#[test]
fn the_same_seed_gives_the_same_events_and_another_seed_others() {
    let run = |seed| {
        let mut sim = DavisSim::new(&CameraParams {
            seed,
            ..CameraParams::default()
        })
        .expect("valid");
        drive(&mut sim, 30, true)
    };
    let a = run(11);
    assert_eq!(a, run(11));
    assert_ne!(a, run(12));
}

#[test]
fn flicker_makes_a_static_scene_fire() {
    let params = CameraParams {
        flicker_amplitude: 0.3,
        ..CameraParams::noiseless()
    };
    let mut sim = DavisSim::new(&params).expect("valid");
    let events = drive(&mut sim, 20, false);
    // +-30 % is +-0.26 in log: about two thresholds peak to peak per 10 ms cycle on lamp-lit
    // pixels (the windows do not flicker).
    assert!(events.len() > PIXELS / 2, "{}", events.len());
    assert!(events.iter().any(|e| e.on) && events.iter().any(|e| !e.on));
}

#[test]
fn aps_frames_are_brighter_larger_row_0_at_the_bottom_at_15_hz() {
    let params = CameraParams {
        noise: false,
        ..CameraParams::default()
    };
    let mut sim = DavisSim::new(&params).expect("valid");
    let s = scene();
    let mut frames = Vec::new();
    let mut intensity = Vec::new();
    for i in 0..1000 {
        sim.step(&s, i * 1000, &mut Vec::new()).expect("increasing");
        if i == 5 {
            intensity = sim.last_intensity().to_vec();
        }
        if sim.aps_due() {
            frames.push(sim.take_aps_frame().expect("due"));
        }
        assert!(!sim.aps_due());
    }
    assert_eq!(
        frames.len(),
        15,
        "15 frames in 1 s (the 16th reads out at 1012 ms)"
    );
    let f = &frames[0];
    assert_eq!(
        (f.exposure_start_us, f.exposure_end_us, f.readout_end_us),
        (0, 10_000, 12_000)
    );
    assert_eq!(
        (frames[1].exposure_start_us, frames[1].exposure_end_us),
        (66_667, 76_667)
    );
    assert_eq!((f.width, f.height, f.pixels.len()), (240, 180, PIXELS));
    // A static scene: counts = intensity x 50 counts per unit per ms x 10 ms, clipped.
    for (p, (&c, &i)) in f.pixels.iter().zip(&intensity).enumerate() {
        let expected = (i * 500.0).round().min(f32::from(ADC_MAX)) as u16;
        assert!(c.abs_diff(expected) <= 1, "pixel {p}: {c} vs {expected}");
    }
    // Row 0 (the bottom) sees the floor close by, the top row the ceiling or walls: both
    // lamp-lit but different; the window pixels (brightest in intensity) saturate.
    let brightest = intensity.iter().cloned().fold(0.0f32, f32::max);
    assert!(brightest >= 3.0);
    let at = intensity
        .iter()
        .position(|&i| i == brightest)
        .expect("some");
    assert_eq!(f.pixels[at], ADC_MAX);
}

#[test]
fn render_times_must_increase() {
    let mut sim = DavisSim::new(&CameraParams::default()).expect("valid");
    sim.step(&scene(), 1000, &mut Vec::new()).expect("first");
    assert_eq!(
        sim.step(&scene(), 1000, &mut Vec::new()),
        Err(StepError::TimeNotIncreasing {
            t_us: 1000,
            previous_us: 1000
        })
    );
}

#[test]
fn invalid_params_are_refused_by_name() {
    let err = DavisSim::new(&CameraParams {
        refractory_ms: -1.0,
        ..CameraParams::default()
    })
    .expect_err("refused");
    assert_eq!(err.parameter(), "refractory_ms");
    assert!(matches!(err, predator_runtime::ParamError::OutOfRange { value, .. } if value == -1.0));
}

#[test]
fn noise_off_is_reported_in_the_model_params() {
    let sim = DavisSim::new(&CameraParams::noiseless()).expect("valid");
    let m = sim.model_params();
    assert_eq!(
        (
            m.threshold_sigma,
            m.refractory_us,
            m.shot_noise_hz,
            m.leak_hz
        ),
        (0.0, 0.0, 0.0, 0.0)
    );
    assert_eq!(m.lowpass_cutoff_hz, None);
    assert!(m.hot_pixels.is_empty());
    let json = sim.model_params_json().expect("serialisable");
    assert!(json.contains("\"log_eps\": 0.001") && json.contains("\"on_threshold\": 0.25"));
    let noisy = DavisSim::new(&CameraParams::default())
        .expect("valid")
        .model_params();
    assert_eq!(noisy.hot_pixels.len(), 4);
    assert_eq!(noisy.refractory_us, 500.0);
}

#[test]
fn the_render_writer_writes_intensity_times_and_params() {
    let dir = std::env::temp_dir().join(format!("predator-camera-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut sim = DavisSim::new(&CameraParams::noiseless()).expect("valid");
    let mut writer = predator_camera::RenderWriter::create(&dir, &sim).expect("created");
    for i in 0..3 {
        sim.step(&scene(), 1000 * i, &mut Vec::new())
            .expect("increasing");
        writer.push(&mut sim).expect("pushed");
    }
    let last = sim.last_intensity().to_vec();
    writer.finish().expect("finished");
    let intensity = std::fs::read(dir.join("intensity.npy")).expect("written");
    let header_len = 10 + u16::from_le_bytes([intensity[8], intensity[9]]) as usize;
    let header = String::from_utf8_lossy(&intensity[..header_len]).to_string();
    assert!(header.contains("'shape': (3, 180, 240)"), "{header}");
    assert_eq!(intensity.len(), header_len + 3 * PIXELS * 4);
    let tail = &intensity[header_len + 2 * PIXELS * 4..];
    let values: Vec<f32> = tail
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    assert_eq!(values, last);
    let t = std::fs::read(dir.join("t_us.npy")).expect("written");
    assert!(String::from_utf8_lossy(&t).contains("'shape': (3,)"));
    assert_eq!(
        i64::from_le_bytes(t[t.len() - 8..].try_into().expect("8 bytes")),
        2000
    );
    let params = std::fs::read_to_string(dir.join("params.json")).expect("written");
    assert!(params.contains("\"noise\": false"));
    std::fs::remove_dir_all(&dir).expect("cleaned");
}
