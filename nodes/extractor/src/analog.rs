//! The paper's analog reading of the CNN outputs: a vector whose angle is the prey's direction
//! and whose length its distance.
//!
//! With `o` the ten outputs in the paper's order (L:S L:M L:XL C:S C:M C:XL R:S R:M R:XL N):
//! - `dX = mean(o[R:*]) - mean(o[L:*])`, positive when the prey is to the right;
//! - `dY = mean(o[C:*]) - o[N] / r`, positive when the centre beats "no prey";
//! - `alpha = atan2(max(dY, 0), dX)` in degrees, `0..=180`: 90 straight ahead, 0 far right,
//!   180 far left;
//! - `|p| = (s(S) + s(M)/2 + s(XL)/3) / kappa`, with `s(size)` the mean of that size's outputs
//!   over L, C and R.

use predator_messages::CNN_OUTPUTS;

/// Half the horizontal field of view, in degrees: the bearing at `alpha` = 0 or 180, as the
/// position message defines it.
pub const HALF_FOV_DEG: f64 = predator_messages::BEARING_MAX_DEG;

/// The angle of straight ahead, in degrees.
pub const STRAIGHT_AHEAD_DEG: f64 = 90.0;

/// The analog vector of one CNN output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Analog {
    /// `mean(R:*) - mean(L:*)`, in `-1..=1`.
    pub dx: f64,
    /// `mean(C:*) - o(N) / r`.
    pub dy: f64,
    /// `atan2(max(dY, 0), dX)` in degrees, `0..=180`; exactly 90 when `dX = 0` and `dY <= 0`.
    pub angle_deg: f64,
    /// `(s(S) + s(M)/2 + s(XL)/3) / kappa` in metres, at least 0. Meaningful only when N is not
    /// the largest output; the caller decides.
    pub distance_m: f64,
    /// `|p|` given a prey: `(s(S) + s(M)/2 + s(XL)/3) / (3 kappa (s(S) + s(M) + s(XL)))` in
    /// metres, the distance of the size outputs alone, whatever weight N has; 0 when every size
    /// output is 0.
    pub distance_given_prey_m: f64,
}

fn mean3(a: f32, b: f32, c: f32) -> f64 {
    (f64::from(a) + f64::from(b) + f64::from(c)) / 3.0
}

impl Analog {
    /// The vector of outputs `o` (probabilities, so finite and at least 0) with the paper's `r`
    /// and `kappa`.
    pub fn of(o: &[f32; CNN_OUTPUTS], r: f64, kappa: f64) -> Self {
        let left = mean3(o[0], o[1], o[2]);
        let center = mean3(o[3], o[4], o[5]);
        let right = mean3(o[6], o[7], o[8]);
        let dx = right - left;
        let dy = center - f64::from(o[9]) / r;
        // `max(dY, 0)` written out so that it is +0.0, never -0.0: `atan2(-0.0, dX < 0)` is -180.
        let y = if dy > 0.0 { dy } else { 0.0 };
        let angle_deg = if y == 0.0 && dx == 0.0 {
            // No direction at all (e.g. every output equal, or all weight on N): the paper is
            // silent; straight ahead is the neutral choice, and `atan2(0, 0) = 0` ("far right")
            // would be an arbitrary hard turn.
            STRAIGHT_AHEAD_DEG
        } else {
            // `y >= 0` puts atan2 in `0..=pi`; the clamp only absorbs rounding.
            y.atan2(dx).to_degrees().clamp(0.0, 180.0)
        };
        let small = mean3(o[0], o[3], o[6]);
        let medium = mean3(o[1], o[4], o[7]);
        let xl = mean3(o[2], o[5], o[8]);
        let weighted = small + medium / 2.0 + xl / 3.0;
        let distance_m = weighted / kappa;
        let sizes = small + medium + xl;
        let distance_given_prey_m = if sizes > 0.0 {
            weighted / (3.0 * sizes * kappa)
        } else {
            0.0
        };
        Self {
            dx,
            dy,
            angle_deg,
            distance_m,
            distance_given_prey_m,
        }
    }
}

/// The signed bearing of an angle `alpha` (degrees, `0..=180`) within the field of view, in
/// degrees, positive to the right: `(90 - alpha) / 90 * 40.5`, so `-40.5..=40.5`.
pub fn bearing_deg(angle_deg: f64) -> f64 {
    (STRAIGHT_AHEAD_DEG - angle_deg) / STRAIGHT_AHEAD_DEG * HALF_FOV_DEG
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-6
    }

    fn one_hot(i: usize) -> [f32; CNN_OUTPUTS] {
        let mut o = [0.0; CNN_OUTPUTS];
        o[i] = 1.0;
        o
    }

    #[test]
    fn a_certain_center_small_prey_is_straight_ahead_at_3_33_m() {
        // o[C:S] = 1: dX = 0 - 0 = 0, dY = 1/3 - 0 = 1/3, atan2(1/3, 0) = 90 deg.
        // |p| = (s(S) = 1/3) / 0.1 = 3.333 m.
        let a = Analog::of(&one_hot(3), 3.0, 0.1);
        assert!(close(a.dx, 0.0));
        assert!(close(a.dy, 1.0 / 3.0));
        assert!(close(a.angle_deg, 90.0), "{a:?}");
        assert!(close(a.distance_m, 10.0 / 3.0), "{a:?}");
        assert!(close(bearing_deg(a.angle_deg), 0.0));
    }

    #[test]
    fn medium_and_xl_map_to_half_and_a_third_of_the_small_distance() {
        // o[C:M] = 1: s(M) = 1/3, |p| = (1/3)/2 / 0.1 = 1.667 m.
        assert!(close(
            Analog::of(&one_hot(4), 3.0, 0.1).distance_m,
            5.0 / 3.0
        ));
        // o[R:XL] = 1: s(XL) = 1/3, |p| = (1/3)/3 / 0.1 = 1.111 m.
        assert!(close(
            Analog::of(&one_hot(8), 3.0, 0.1).distance_m,
            10.0 / 9.0
        ));
        // o[N] = 1: no size at all, |p| = 0.
        assert_eq!(Analog::of(&one_hot(9), 3.0, 0.1).distance_m, 0.0);
    }

    #[test]
    fn a_mixed_output_gives_the_hand_computed_vector() {
        // o = L:S 0.1, C:M 0.3, R:S 0.4, N 0.2, the rest 0.
        // mean L = 0.1/3, mean C = 0.3/3 = 0.1, mean R = 0.4/3.
        // dX = 0.4/3 - 0.1/3 = 0.1; dY = 0.1 - 0.2/3 = 0.0333...
        // alpha = atan2(1/30, 1/10) = atan(1/3) = 18.4349 deg; bearing = (90-18.4349)/90*40.5
        // = 32.2043 deg (right).
        // s(S) = (0.1 + 0 + 0.4)/3 = 1/6, s(M) = 0.3/3 = 0.1, s(XL) = 0;
        // |p| = (1/6 + 0.05) / 0.1 = 2.1667 m.
        let mut o = [0.0; CNN_OUTPUTS];
        o[0] = 0.1;
        o[4] = 0.3;
        o[6] = 0.4;
        o[9] = 0.2;
        let a = Analog::of(&o, 3.0, 0.1);
        assert!((a.dx - 0.1).abs() < 1e-7, "{a:?}");
        assert!((a.dy - 1.0 / 30.0).abs() < 1e-7, "{a:?}");
        assert!((a.angle_deg - 18.434_949).abs() < 1e-4, "{a:?}");
        assert!((bearing_deg(a.angle_deg) - 32.204_324).abs() < 1e-4);
        assert!((a.distance_m - 2.166_667).abs() < 1e-5, "{a:?}");
        // Given a prey: (1/6 + 0.05) / (3 * (1/6 + 0.1) * 0.1) = 0.216667 / 0.08 = 2.708333 m.
        assert!((a.distance_given_prey_m - 2.708_333).abs() < 1e-5, "{a:?}");
    }

    #[test]
    fn the_distance_given_a_prey_ignores_the_weight_of_none() {
        // o = C:XL 0.6, N 0.4: |p| = (0.6/3/3)/0.1 = 0.667 m, nearer than a certain XL; given a
        // prey it is the certain XL's 1.111 m.
        let mut o = [0.0; CNN_OUTPUTS];
        o[5] = 0.6;
        o[9] = 0.4;
        let a = Analog::of(&o, 3.0, 0.1);
        assert!(close(a.distance_m, 0.2 / 0.3), "{a:?}");
        assert!(close(a.distance_given_prey_m, 10.0 / 9.0), "{a:?}");
        // Without N and summing to 1 the two agree; all on N gives 0.
        let a = Analog::of(&one_hot(4), 3.0, 0.1);
        assert!(close(a.distance_m, a.distance_given_prey_m), "{a:?}");
        assert_eq!(Analog::of(&one_hot(9), 3.0, 0.1).distance_given_prey_m, 0.0);
    }

    #[test]
    fn r_divides_the_none_output() {
        // o = C:S 0.5, N 0.5: dY = 0.5/3 - 0.5/r; r = 3 gives 0, r = 1 gives -1/3.
        let mut o = [0.0; CNN_OUTPUTS];
        o[3] = 0.5;
        o[9] = 0.5;
        assert!(close(Analog::of(&o, 3.0, 0.1).dy, 0.0));
        assert!(close(Analog::of(&o, 1.0, 0.1).dy, -1.0 / 3.0));
        assert!(close(Analog::of(&o, 6.0, 0.1).dy, 0.5 / 3.0 - 0.5 / 6.0));
    }

    #[test]
    fn far_left_is_180_far_right_is_0_and_no_direction_is_90() {
        // o[L:M] = 1: dX = -1/3, dY = 0 -> atan2(+0, -1/3) = 180; bearing -40.5 (left).
        let left = Analog::of(&one_hot(1), 3.0, 0.1);
        assert_eq!(left.angle_deg, 180.0);
        assert_eq!(bearing_deg(left.angle_deg), -40.5);
        // o[R:S] = 1: dX = 1/3, dY = 0 -> 0; bearing +40.5 (right).
        let right = Analog::of(&one_hot(6), 3.0, 0.1);
        assert_eq!(right.angle_deg, 0.0);
        assert_eq!(bearing_deg(right.angle_deg), 40.5);
        // o[N] = 1: dX = 0, dY = -1/3 -> max(dY, 0) = 0, the undefined direction: 90.
        assert_eq!(Analog::of(&one_hot(9), 3.0, 0.1).angle_deg, 90.0);
        // All zero: dX = dY = 0 -> 90.
        assert_eq!(Analog::of(&[0.0; CNN_OUTPUTS], 3.0, 0.1).angle_deg, 90.0);
        // Left with a negative dY: still exactly 180, not -180 or 0.
        let mut o = one_hot(0);
        o[9] = 1.0;
        assert_eq!(Analog::of(&o, 3.0, 0.1).angle_deg, 180.0);
    }
}
