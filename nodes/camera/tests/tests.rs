//! The camera's integration tests: one binary, one module per concern.

mod geometry;
mod model;
mod sensor;

use predator_camera::dvs::{Dvs, DvsConfig};
use predator_camera::{CameraParams, Event, PIXELS};

/// Parameters with every noise source at zero but `noise` still on (so the refractory period,
/// mismatch sigma and low-pass can be set one by one).
pub fn quiet_params() -> CameraParams {
    CameraParams {
        threshold_sigma: 0.0,
        refractory_ms: 0.0,
        lowpass: false,
        shot_noise_hz: 0.0,
        leak_hz: 0.0,
        hot_pixels: 0,
        aps_read_noise_counts: 0.0,
        ..CameraParams::default()
    }
}

/// A pixel array of `params`.
pub fn dvs(params: &CameraParams) -> Dvs {
    params.validate().expect("valid params");
    Dvs::new(DvsConfig::from_params(params), params.seed)
}

/// Steps `dvs` through `frames` (column-major images) at `period_us` from t = 0; all events.
pub fn run(
    dvs: &mut Dvs,
    frames: impl IntoIterator<Item = Vec<f32>>,
    period_us: i64,
) -> Vec<Event> {
    let mut out = Vec::new();
    for (i, f) in frames.into_iter().enumerate() {
        assert_eq!(f.len(), PIXELS);
        dvs.step(&f, i as i64 * period_us, &mut out);
    }
    out
}
