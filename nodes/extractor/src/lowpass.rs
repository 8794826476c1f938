//! A first-order low-pass filter on sensor time: `y += (1 - exp(-dt / tau)) * (x - y)`.

/// First-order low-pass filter with a time constant in µs of sensor time.
///
/// The first sample initialises the output. A sample whose time is before the previous one
/// (the recording looped, the camera restarted) or more than the reset gap after it also
/// initialises: the old state says nothing about the new stream. A time constant of 0 passes
/// every sample through.
#[derive(Debug, Clone)]
pub struct LowPass {
    tau_us: f64,
    reset_gap_us: i64,
    state: Option<State>,
}

#[derive(Debug, Clone, Copy)]
struct State {
    value: f64,
    t_us: i64,
}

impl LowPass {
    /// A filter with time constant `tau_us` (at least 0; 0 = off) that re-initialises after a
    /// gap longer than `reset_gap_us`.
    pub fn new(tau_us: f64, reset_gap_us: i64) -> Self {
        Self {
            tau_us,
            reset_gap_us,
            state: None,
        }
    }

    /// Forgets the state: the next sample initialises.
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// The current output, `None` before the first sample.
    pub fn value(&self) -> Option<f64> {
        self.state.map(|s| s.value)
    }

    /// Sample `x` at sensor time `t_us` in; the new output out.
    pub fn update(&mut self, x: f64, t_us: i64) -> f64 {
        let value = match self.state {
            Some(s) if self.tau_us > 0.0 => match t_us.checked_sub(s.t_us) {
                Some(dt) if (0..=self.reset_gap_us).contains(&dt) => {
                    // 1 - exp(-dt/tau), written with exp_m1 so that a dt much smaller than tau
                    // keeps its precision.
                    let gain = -(-(dt as f64) / self.tau_us).exp_m1();
                    s.value + gain * (x - s.value)
                }
                // Backwards, beyond the gap, or so far apart the difference overflows.
                _ => x,
            },
            _ => x,
        };
        self.state = Some(State { value, t_us });
        value
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_sample_initialises() {
        let mut f = LowPass::new(100_000.0, 1_000_000);
        assert_eq!(f.value(), None);
        assert_eq!(f.update(42.0, 5), 42.0);
        assert_eq!(f.value(), Some(42.0));
    }

    #[test]
    fn one_step_with_dt_equal_to_tau_moves_63_percent() {
        // y = 0 at t = 0; x = 10 at t = tau = 100 ms: gain 1 - e^-1 = 0.632121, y = 6.32121.
        let mut f = LowPass::new(100_000.0, 1_000_000);
        f.update(0.0, 0);
        let y = f.update(10.0, 100_000);
        assert!((y - 6.321_205_588).abs() < 1e-9, "{y}");
        // Then x = 0 after 50 ms: gain 1 - e^-0.5 = 0.393469, y = 6.32121 * (1 - 0.393469)
        // = 3.83400.
        let y = f.update(0.0, 150_000);
        assert!((y - 6.321_205_588 * (-0.5f64).exp()).abs() < 1e-9, "{y}");
        assert!((y - 3.834_004).abs() < 1e-6, "{y}");
    }

    #[test]
    fn the_same_time_again_holds_the_output() {
        // dt = 0: gain 1 - e^0 = 0.
        let mut f = LowPass::new(100_000.0, 1_000_000);
        f.update(1.0, 1000);
        assert_eq!(f.update(5.0, 1000), 1.0);
    }

    #[test]
    fn tau_zero_passes_samples_through() {
        let mut f = LowPass::new(0.0, 1_000_000);
        f.update(1.0, 0);
        assert_eq!(f.update(7.5, 10), 7.5);
    }

    #[test]
    fn time_going_backwards_re_initialises() {
        let mut f = LowPass::new(100_000.0, 1_000_000);
        f.update(0.0, 500_000);
        assert_eq!(f.update(10.0, 499_999), 10.0);
        // And the new time is the reference: 100 ms later moves 63 % again.
        let y = f.update(0.0, 599_999);
        assert!((y - 10.0 * (-1f64).exp()).abs() < 1e-9, "{y}");
    }

    #[test]
    fn a_gap_beyond_the_limit_re_initialises_and_the_limit_itself_does_not() {
        let mut f = LowPass::new(100_000.0, 1_000_000);
        f.update(0.0, 0);
        // Exactly the gap: filtered, gain 1 - e^-10.
        let y = f.update(1.0, 1_000_000);
        assert!(y < 1.0 && (y - (1.0 - (-10f64).exp())).abs() < 1e-12, "{y}");
        // One µs more than the gap: initialised.
        f.update(0.0, 1_000_000);
        assert_eq!(f.update(1.0, 2_000_001), 1.0);
        // A difference that overflows i64: initialised, no panic.
        let mut f = LowPass::new(100_000.0, 1_000_000);
        f.update(0.0, i64::MIN);
        assert_eq!(f.update(3.0, i64::MAX), 3.0);
    }

    #[test]
    fn reset_forgets() {
        let mut f = LowPass::new(100_000.0, 1_000_000);
        f.update(0.0, 0);
        f.reset();
        assert_eq!(f.value(), None);
        assert_eq!(f.update(2.0, 10), 2.0);
    }
}
