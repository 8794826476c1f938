//! The camera's parameters, their defaults and their validation.

use predator_runtime::{Bounds, ParamError, Relation};
use serde::{Deserialize, Serialize};

/// Sensor width in pixels (DAVIS240).
pub const WIDTH: usize = 240;
/// Sensor height in pixels (DAVIS240).
pub const HEIGHT: usize = 180;
/// Pixels in one frame.
pub const PIXELS: usize = WIDTH * HEIGHT;
/// Largest APS value: the 10-bit ADC.
pub const ADC_MAX: u16 = 1023;
/// Smallest contrast threshold a pixel gets after mismatch, in log units (a threshold near zero
/// would fire without end).
pub const MIN_THRESHOLD: f64 = 0.01;

/// Parameters of the simulated DAVIS240. Intensities are linear, in units where a white
/// surface lit by the lamps at `illumination = 1` has intensity 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraParams {
    /// Horizontal field of view in degrees; `10..=170`. Default 81.0 (PRED18): focal length
    /// `120 / tan(40.5 deg) = 140.5` pixels, square pixels, principal point at the centre.
    pub horizontal_fov_deg: f64,
    /// Height of the optical centre above the floor in metres, for [`CameraParams::mount`];
    /// `0.05..=2.9`. Default 0.45.
    pub mount_height_m: f64,
    /// Forward offset of the camera from the predator's footprint centre in metres, for
    /// [`CameraParams::mount`]; `-2..=2`. Default 0.3.
    pub mount_forward_m: f64,
    /// Rays per pixel column, their intensities averaged: horizontal anti-aliasing, so a
    /// vertical edge moving across a pixel changes it in steps of `1 / subcolumns` instead of
    /// at once when it crosses the centre (rows get their coverage at every surface's ends in
    /// any case); `1..=8`. Default 1 (each column samples its centre; the render's cost grows
    /// about linearly with it).
    pub subcolumns: u32,
    /// Renders per simulated second the caller is expected to step at (the model itself
    /// takes the times given to `step`); `1..=100_000`. Default 1000.
    pub render_hz: f64,
    /// Nominal ON contrast threshold in log units; `0.01..=5`. Default 0.25.
    pub on_threshold: f64,
    /// Nominal OFF contrast threshold in log units; `0.01..=5`. Default 0.25.
    pub off_threshold: f64,
    /// Standard deviation of the per-pixel Gaussian threshold mismatch, in log units (each
    /// pixel's ON and OFF thresholds drawn once from the seed, clamped to at least 0.01);
    /// `0..=1`. Default 0.03 (v2e's default).
    pub threshold_sigma: f64,
    /// Refractory period after each event of a pixel, in ms: a crossing inside it is delayed to
    /// its end (and fires then if the level is still past the threshold); `0..=1000`.
    /// Default 0.5.
    pub refractory_ms: f64,
    /// Photoreceptor low-pass on. Default true: a first-order low-pass on the log intensity
    /// (v2e's), whose cut-off is `lowpass_cutoff_hz * (I + 0.1) / 1.1`, so it is
    /// `lowpass_cutoff_hz` at intensity 1, rises in bright light and falls to a tenth of it in
    /// the dark, where moving edges smear and lag.
    pub lowpass: bool,
    /// Low-pass cut-off at intensity 1, in Hz; `0.1..=100_000`. Default 300.0 (v2e's).
    pub lowpass_cutoff_hz: f64,
    /// Shot-noise (background activity) rate per pixel at intensity 1, in Hz, half ON and half
    /// OFF; `0..=1000`. Default 0.2. In the dark it rises as
    /// `(1 + shot_noise_dark_knee) / (min(I, 1) + shot_noise_dark_knee)`.
    pub shot_noise_hz: f64,
    /// Knee of the shot-noise rise in the dark (dimensionless); `0.001..=100`. Default 0.25
    /// (five times the rate in total darkness).
    pub shot_noise_dark_knee: f64,
    /// Leak rate per pixel in Hz: the reference level drifts down by `leak_hz` ON thresholds
    /// per second, so a still pixel emits ON events at about this rate; `0..=1000`.
    /// Default 0.1.
    pub leak_hz: f64,
    /// Number of hot pixels (seed-chosen, each firing ON events as a Poisson process);
    /// `0..=1000`. Default 4.
    pub hot_pixels: u32,
    /// Event rate of each hot pixel in Hz; `0..=100_000`. Default 30.0.
    pub hot_pixel_hz: f64,
    /// Global illumination level, multiplying every surface (1 = the lab's lamps, windows
    /// included); `0.001..=1000`. Default 1.0.
    pub illumination: f64,
    /// Relative amplitude of the mains flicker of the lamp-lit surfaces (windows carry
    /// daylight and do not flicker): lamp factor `1 + a * cos(2 pi f t)`; `0..=1`.
    /// Default 0.0 (off).
    pub flicker_amplitude: f64,
    /// Mains flicker frequency in Hz (twice the mains frequency); `1..=10_000`. Default 100.0.
    pub flicker_hz: f64,
    /// Epsilon of the log: `L = ln(I + log_eps)`; `1e-9..=1`. Default 0.001.
    pub log_eps: f64,
    /// APS frame rate in Hz; `0..=1000`, 0 = no APS frames. Default 15.0.
    pub aps_hz: f64,
    /// APS exposure time in ms (global shutter); `0..=1000` and at most one frame period.
    /// Default 10.0.
    pub aps_exposure_ms: f64,
    /// APS readout time after the exposure, in ms; `0..=1000`. Default 2.0.
    pub aps_readout_ms: f64,
    /// APS gain in ADC counts per unit intensity per ms of exposure; `0..=1e6`. Default 50.0:
    /// a white lamp-lit surface gives 500 counts at the default exposure, windows saturate.
    pub aps_counts_per_intensity_ms: f64,
    /// APS read noise, standard deviation in ADC counts; `0..=1023`. Default 2.0.
    pub aps_read_noise_counts: f64,
    /// Fraction of the prey's projected columns that must show it for the ground truth to call
    /// it visible; `0..=1`. Default 0.25.
    pub truth_min_visible_fraction: f64,
    /// Seed of the mismatch, every noise source and the procedural textures. Default 0.
    pub seed: u64,
    /// Master switch of the sensor's imperfections. Default true. False turns off the threshold
    /// mismatch, shot noise, leak, hot pixels, the low-pass and the APS read noise, and sets
    /// the refractory period to 0 (the textures, illumination and flicker are the scene's, and
    /// stay).
    pub noise: bool,
}

impl Default for CameraParams {
    fn default() -> Self {
        Self {
            horizontal_fov_deg: 81.0,
            mount_height_m: 0.45,
            mount_forward_m: 0.3,
            subcolumns: 1,
            render_hz: 1000.0,
            on_threshold: 0.25,
            off_threshold: 0.25,
            threshold_sigma: 0.03,
            refractory_ms: 0.5,
            lowpass: true,
            lowpass_cutoff_hz: 300.0,
            shot_noise_hz: 0.2,
            shot_noise_dark_knee: 0.25,
            leak_hz: 0.1,
            hot_pixels: 4,
            hot_pixel_hz: 30.0,
            illumination: 1.0,
            flicker_amplitude: 0.0,
            flicker_hz: 100.0,
            log_eps: 0.001,
            aps_hz: 15.0,
            aps_exposure_ms: 10.0,
            aps_readout_ms: 2.0,
            aps_counts_per_intensity_ms: 50.0,
            aps_read_noise_counts: 2.0,
            truth_min_visible_fraction: 0.25,
            seed: 0,
            noise: true,
        }
    }
}

fn check(param: &str, value: f64, min: f64, max: f64) -> Result<(), ParamError> {
    ParamError::check(param, value, Bounds::closed(min, max))
}

impl CameraParams {
    /// The defaults with `noise = false`: an ideal ESIM pixel array.
    pub fn noiseless() -> Self {
        Self {
            noise: false,
            ..Self::default()
        }
    }

    /// Checks every parameter; the first one at fault is reported.
    pub fn validate(&self) -> Result<(), ParamError> {
        check("horizontal_fov_deg", self.horizontal_fov_deg, 10.0, 170.0)?;
        check("mount_height_m", self.mount_height_m, 0.05, 2.9)?;
        check("mount_forward_m", self.mount_forward_m, -2.0, 2.0)?;
        check("subcolumns", f64::from(self.subcolumns), 1.0, 8.0)?;
        check("render_hz", self.render_hz, 1.0, 100_000.0)?;
        check("on_threshold", self.on_threshold, MIN_THRESHOLD, 5.0)?;
        check("off_threshold", self.off_threshold, MIN_THRESHOLD, 5.0)?;
        check("threshold_sigma", self.threshold_sigma, 0.0, 1.0)?;
        check("refractory_ms", self.refractory_ms, 0.0, 1000.0)?;
        check("lowpass_cutoff_hz", self.lowpass_cutoff_hz, 0.1, 100_000.0)?;
        check("shot_noise_hz", self.shot_noise_hz, 0.0, 1000.0)?;
        check(
            "shot_noise_dark_knee",
            self.shot_noise_dark_knee,
            0.001,
            100.0,
        )?;
        check("leak_hz", self.leak_hz, 0.0, 1000.0)?;
        check("hot_pixels", f64::from(self.hot_pixels), 0.0, 1000.0)?;
        check("hot_pixel_hz", self.hot_pixel_hz, 0.0, 100_000.0)?;
        check("illumination", self.illumination, 0.001, 1000.0)?;
        check("flicker_amplitude", self.flicker_amplitude, 0.0, 1.0)?;
        check("flicker_hz", self.flicker_hz, 1.0, 10_000.0)?;
        check("log_eps", self.log_eps, 1e-9, 1.0)?;
        check("aps_hz", self.aps_hz, 0.0, 1000.0)?;
        check("aps_exposure_ms", self.aps_exposure_ms, 0.0, 1000.0)?;
        check("aps_readout_ms", self.aps_readout_ms, 0.0, 1000.0)?;
        check(
            "aps_counts_per_intensity_ms",
            self.aps_counts_per_intensity_ms,
            0.0,
            1e6,
        )?;
        check(
            "aps_read_noise_counts",
            self.aps_read_noise_counts,
            0.0,
            f64::from(ADC_MAX),
        )?;
        check(
            "truth_min_visible_fraction",
            self.truth_min_visible_fraction,
            0.0,
            1.0,
        )?;
        if self.aps_hz > 0.0 {
            // The exposure fits in one APS frame period.
            ParamError::check_order(
                "aps_exposure_ms",
                self.aps_exposure_ms,
                Relation::AtMost,
                "the APS frame period 1000 / aps_hz",
                1000.0 / self.aps_hz,
            )?;
        }
        Ok(())
    }

    /// Focal length in pixels: `(WIDTH / 2) / tan(fov / 2)` (140.5 at 81 degrees).
    pub fn focal_px(&self) -> f64 {
        (WIDTH as f64 / 2.0) / (self.horizontal_fov_deg.to_radians() / 2.0).tan()
    }

    /// The camera pose on a predator at `(x, y)` metres with heading `yaw` radians: moved
    /// `mount_forward_m` along the heading, at `mount_height_m`.
    pub fn mount(&self, x: f64, y: f64, yaw: f64) -> crate::CameraPose {
        crate::CameraPose {
            x: x + self.mount_forward_m * yaw.cos(),
            y: y + self.mount_forward_m * yaw.sin(),
            yaw,
            height: self.mount_height_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid_and_give_the_pred18_focal_length() {
        let p = CameraParams::default();
        assert_eq!(p.validate(), Ok(()));
        assert!((p.focal_px() - 140.5).abs() < 0.05, "{}", p.focal_px());
    }

    #[test]
    fn a_parameter_out_of_range_is_named_with_its_value_and_range() {
        let p = CameraParams {
            on_threshold: 0.0,
            ..CameraParams::default()
        };
        let err = p.validate().unwrap_err();
        assert_eq!(err.parameter(), "on_threshold");
        assert_eq!(
            err,
            ParamError::OutOfRange {
                parameter: "on_threshold".into(),
                value: 0.0,
                bounds: Bounds::closed(MIN_THRESHOLD, 5.0),
            }
        );
        assert!(err.to_string().contains("on_threshold"));
        let nan = CameraParams {
            log_eps: f64::NAN,
            ..CameraParams::default()
        };
        assert_eq!(nan.validate().unwrap_err().parameter(), "log_eps");
    }

    #[test]
    fn an_exposure_longer_than_the_frame_period_is_refused() {
        let p = CameraParams {
            aps_hz: 200.0,
            aps_exposure_ms: 10.0,
            ..CameraParams::default()
        };
        assert_eq!(p.validate().unwrap_err().parameter(), "aps_exposure_ms");
    }

    #[test]
    fn unknown_keys_are_refused_and_missing_keys_take_defaults() {
        let p: CameraParams = serde_json::from_str(r#"{"seed": 5}"#).unwrap();
        assert_eq!(p.seed, 5);
        assert_eq!(p.on_threshold, 0.25);
        assert!(serde_json::from_str::<CameraParams>(r#"{"sed": 5}"#).is_err());
    }

    #[test]
    fn the_mount_moves_the_camera_forward_along_the_heading() {
        let p = CameraParams::default();
        let c = p.mount(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        assert!((c.x - 1.0).abs() < 1e-12 && (c.y - 2.3).abs() < 1e-12);
        assert_eq!(c.height, 0.45);
    }
}
