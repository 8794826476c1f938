//! [`Extractor`]: one CNN output in, the prey's position out.

use predator_messages::{
    CnnOutput, PreyPosition, Stamp, CNN_OUTPUTS, CNN_OUTPUT_NAMES, POSITION_HAS_DISTANCE,
};

use crate::analog::{bearing_deg, Analog, STRAIGHT_AHEAD_DEG};
use crate::constraints::{Constraints, Rules};
use crate::decision::{raw_decision, LeakyFilter};
use crate::lowpass::LowPass;
use crate::params::ExtractorParams;
use predator_runtime::ParamError;

/// A CNN output that is not a set of probabilities.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InputError {
    /// An output is NaN, infinite, below 0 or above 1.
    #[error("CNN output {index} ({name}) = {value} is not a probability in 0..=1")]
    Probability {
        /// Index in the paper's order (0 = L:S ... 9 = N).
        index: usize,
        /// Its name in [`CNN_OUTPUT_NAMES`].
        name: &'static str,
        /// The value found.
        value: f32,
    },
}

impl InputError {
    /// Index of the offending output in the paper's order.
    pub fn index(&self) -> usize {
        match self {
            Self::Probability { index, .. } => *index,
        }
    }

    /// The offending value.
    pub fn value(&self) -> f32 {
        match self {
            Self::Probability { value, .. } => *value,
        }
    }
}

/// Checks that every output is a probability. The sum is not checked: a network with sigmoid
/// outputs (or rounding) need not sum to exactly 1, and nothing below needs it to.
fn check(probabilities: &[f32; CNN_OUTPUTS]) -> Result<(), InputError> {
    match probabilities.iter().position(|p| !(0.0..=1.0).contains(p)) {
        Some(index) => Err(InputError::Probability {
            index,
            name: CNN_OUTPUT_NAMES[index],
            value: probabilities[index],
        }),
        None => Ok(()),
    }
}

/// `angle_deg` on a grid of `step` through 90 (so straight ahead survives any step), clamped to
/// `0..=180` (a grid point past the end, e.g. 190 for a step of 20, becomes the end).
pub fn quantize_angle(angle_deg: f64, step: f64) -> f64 {
    (STRAIGHT_AHEAD_DEG + ((angle_deg - STRAIGHT_AHEAD_DEG) / step).round() * step)
        .clamp(0.0, 180.0)
}

/// `distance_m` on a grid of `step` through 0 (halves round away from 0).
pub fn quantize_distance(distance_m: f64, step: f64) -> f64 {
    (distance_m / step).round() * step
}

/// What the last published position said, and when.
#[derive(Debug, Clone, Copy)]
struct Published {
    side: u8,
    size: u8,
    angle_deg: f32,
    distance_m: f32,
    flags: u32,
    host_ns: u64,
}

impl Published {
    fn of(p: &PreyPosition, host_ns: u64) -> Self {
        Self {
            side: p.side,
            size: p.size,
            angle_deg: p.angle_deg,
            distance_m: p.distance_m,
            flags: p.flags,
            host_ns,
        }
    }

    /// Whether `p` says something else. The flags count as part of the distance: "no distance
    /// any more" is a change even when the quantised distance was 0.
    fn differs(&self, p: &PreyPosition) -> bool {
        self.side != p.side
            || self.size != p.size
            || self.angle_deg != p.angle_deg
            || self.distance_m != p.distance_m
            || self.flags != p.flags
    }
}

/// The position extractor: the analog vector, the leaky digital decision with its logical
/// constraints, the low-pass filters and the publish gate, from one CNN output at a time.
///
/// Sensor time (`output.stamp.origin_t_us`) drives the filters; host time (`now_host_ns`) only
/// the keep-alive of `publish_on_change_only`.
#[derive(Debug, Clone)]
pub struct Extractor {
    params: ExtractorParams,
    keepalive_ns: u64,
    leaky: LeakyFilter,
    constraints: Constraints,
    angle: LowPass,
    distance: LowPass,
    last_published: Option<Published>,
    /// Sensor time of the newest accepted output.
    last_origin_t_us: Option<i64>,
}

impl Extractor {
    /// An extractor in its start state, after checking `params`.
    pub fn new(params: &ExtractorParams) -> Result<Extractor, ParamError> {
        params.validate()?;
        let rules = Rules {
            center_none: params.constrain_center_none,
            left_right: params.constrain_left_right,
            resume_side: params.constrain_resume_side,
            small_xl: params.constrain_small_xl,
        };
        let gap_us = params.filter_reset_gap_us();
        Ok(Extractor {
            params: params.clone(),
            keepalive_ns: params.keepalive_ns(),
            leaky: LeakyFilter::new(params.leaky_step),
            constraints: Constraints::with_timeout(rules, params.constraint_timeout_us()),
            angle: LowPass::new(params.angle_tau_us(), gap_us),
            distance: LowPass::new(params.distance_tau_us(), gap_us),
            last_published: None,
            last_origin_t_us: None,
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &ExtractorParams {
        &self.params
    }

    /// Back to the start state (as when sensor time goes backwards): leaky
    /// states at 0.5, no previous decision, empty filters, nothing published yet.
    pub fn reset(&mut self) {
        self.leaky.reset();
        self.constraints.reset();
        self.angle.reset();
        self.distance.reset();
        self.last_published = None;
        self.last_origin_t_us = None;
    }

    /// One CNN output in. `Ok(Some(position))` to publish; `Ok(None)` when
    /// `publish_on_change_only` suppresses it; `Err` for a malformed output (any probability
    /// non-finite or outside `0..=1`), which leaves the state untouched.
    ///
    /// Sensor time going backwards (`origin_t_us` below the previous accepted output's) is a new
    /// recording (a loop, a restarted source): the extractor [resets](Self::reset) first, so
    /// the decision history of the old one cannot constrain the new one.
    ///
    /// The position's `stamp` is left at [`Stamp::default`] for the publisher to write;
    /// `cnn_seq` is `output.stamp.seq`.
    ///
    /// When N is the largest output (the raw decision is N) there is no distance: the flag
    /// [`POSITION_HAS_DISTANCE`] is clear, `distance_raw_m` and `distance_m` are 0, and both
    /// low-pass filters hold; `angle_deg` is then the held filtered angle (90 before any prey
    /// was seen) and `angle_raw_deg` the raw angle of this output, for what it is worth.
    pub fn push(
        &mut self,
        output: &CnnOutput,
        now_host_ns: u64,
    ) -> Result<Option<PreyPosition>, InputError> {
        let o = &output.probabilities;
        check(o)?;
        let t_us = output.stamp.origin_t_us;
        if self.last_origin_t_us.is_some_and(|last| t_us < last) {
            tracing::info!("sensor time went backwards: extractor state reset");
            self.reset();
        }
        self.last_origin_t_us = Some(t_us);
        let p = &self.params;
        let analog = Analog::of(o, p.r, p.kappa);
        let raw = raw_decision(o);
        let decision = self.constraints.apply_at(self.leaky.update(raw), t_us);

        let has_distance = !raw.is_none();
        let distance_raw_m = if p.distance_given_prey {
            analog.distance_given_prey_m
        } else {
            analog.distance_m
        };
        let (angle, distance) = if has_distance {
            // A convex combination of in-range values stays in range; the clamps only absorb
            // rounding.
            (
                self.angle.update(analog.angle_deg, t_us).clamp(0.0, 180.0),
                self.distance.update(distance_raw_m, t_us).max(0.0),
            )
        } else {
            // The filters hold; their clocks too, so the next update sees the whole gap.
            (self.angle.value().unwrap_or(STRAIGHT_AHEAD_DEG), 0.0)
        };
        let (angle, distance) = if p.quantize {
            (
                quantize_angle(angle, p.angle_step_deg),
                quantize_distance(distance, p.distance_step_m),
            )
        } else {
            (angle, distance)
        };

        let position = PreyPosition {
            stamp: Stamp::default(),
            cnn_seq: output.stamp.seq,
            angle_raw_deg: analog.angle_deg as f32,
            angle_deg: angle as f32,
            // From the published (filtered, maybe quantised) angle, so the two always agree.
            bearing_deg: bearing_deg(angle) as f32,
            distance_raw_m: if has_distance {
                distance_raw_m as f32
            } else {
                0.0
            },
            distance_m: distance as f32,
            flags: if has_distance {
                POSITION_HAS_DISTANCE
            } else {
                0
            },
            side_raw: raw.side_code(),
            side: decision.side_code(),
            size_raw: raw.size_code(),
            size: decision.size_code(),
            reserved: 0,
        };
        Ok(self.gate(position, now_host_ns))
    }

    /// The publish decision: every position, or with `publish_on_change_only` the first, every
    /// change and a keep-alive. The keep-alive is also due when host time went backwards
    /// (it should not: `CLOCK_MONOTONIC`), so a clock oddity can never silence the stage.
    fn gate(&mut self, position: PreyPosition, now_host_ns: u64) -> Option<PreyPosition> {
        let publish = !self.params.publish_on_change_only
            || match &self.last_published {
                None => true,
                Some(last) => {
                    last.differs(&position)
                        || now_host_ns < last.host_ns
                        || now_host_ns - last.host_ns >= self.keepalive_ns
                }
            };
        if publish {
            self.last_published = Some(Published::of(&position, now_host_ns));
            Some(position)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests;
