//! The data payloads of the pipeline, in the order the data flows.

// The derive expands to an unqualified `ZeroCopySend`.
use iceoryx2::prelude::ZeroCopySend;

/// Width of the DAVIS240 pixel array (jAER coordinates: x in `0..240`).
pub const DAVIS240_WIDTH: u16 = 240;
/// Height of the DAVIS240 pixel array (jAER coordinates: y in `0..180`, origin lower-left).
pub const DAVIS240_HEIGHT: u16 = 180;
/// Largest APS frame a message holds: the DAVIS346 (346x260).
pub const APS_MAX_PIXELS: usize = 346 * 260;
/// Largest CNN input side a message holds (the accumulator makes 36, 54 or 72).
pub const CNN_MAX_SIDE: usize = 72;
/// The side of the PRED18 network input.
pub const CNN_SIDE_PRED18: u16 = 36;
/// Number of CNN outputs, in the paper's order (see [`CnnOutput::probabilities`]).
pub const CNN_OUTPUTS: usize = 10;

/// Sequence number and origin of a message; the first field of every payload.
///
/// A stage copies `origin_t_us` and `origin_host_ns` from the input it computed the output from,
/// and sets its own `seq` and `published_host_ns`. So `now - origin_host_ns` is the latency from
/// the sensor, and `now - published_host_ns` the latency of the last hop.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("predator::v1::Stamp")]
#[repr(C)]
pub struct Stamp {
    /// Per publisher, starting at 0, +1 per message; a restart of the publisher starts again at 0.
    pub seq: u64,
    /// Sensor timestamp of the (newest) data this message was computed from, in µs of the sensor
    /// clock (the recording's or the camera's time base, not the host's).
    pub origin_t_us: i64,
    /// Host `CLOCK_MONOTONIC` in ns when the sensor stage published that data.
    pub origin_host_ns: u64,
    /// Host `CLOCK_MONOTONIC` in ns when this message was published.
    pub published_host_ns: u64,
}

/// Event polarity: brightness went down.
pub const POLARITY_OFF: u8 = 0;
/// Event polarity: brightness went up.
pub const POLARITY_ON: u8 = 1;

/// One DVS event, 16 bytes, in jAER coordinates (origin lower-left).
///
/// The layout is also the raw event file format of the peer scripts: little-endian i64 t_us,
/// u16 x, u16 y, u8 polarity, 3 bytes padding.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("predator::v1::DvsEvent")]
#[repr(C)]
pub struct DvsEvent {
    /// Sensor time in µs, unwrapped to 64 bits.
    pub t_us: i64,
    /// Column, `0..width`.
    pub x: u16,
    /// Row, `0..height`, 0 at the bottom.
    pub y: u16,
    /// [`POLARITY_ON`] or [`POLARITY_OFF`].
    pub polarity: u8,
    /// Zero; keeps the size at 16 bytes.
    pub reserved: [u8; 3],
}

impl DvsEvent {
    /// An event at `(x, y)` at time `t_us`, `on` for [`POLARITY_ON`].
    pub fn new(t_us: i64, x: u16, y: u16, on: bool) -> Self {
        Self {
            t_us,
            x,
            y,
            polarity: if on { POLARITY_ON } else { POLARITY_OFF },
            reserved: [0; 3],
        }
    }

    /// True for an ON event.
    pub fn is_on(&self) -> bool {
        self.polarity != POLARITY_OFF
    }
}

/// How far one reader of the DVS event batches has got: a stage that reads `dvs/events` publishes
/// it after each drain, so a replay paced by the pipeline sends the next batch only when every
/// such reader is within a few batches of the newest. Probes do not publish it, so they never
/// slow a replay.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("predator::v1::EventCredit")]
#[repr(C)]
pub struct EventCredit {
    /// Sequence and origin (of the newest batch consumed).
    pub stamp: Stamp,
    /// `seq` of the newest event batch this reader has consumed.
    pub consumed_seq: u64,
    /// Process id of the reader: one credit line per reader process.
    pub reader_pid: u32,
    /// Zero.
    pub reserved: u32,
}

/// Where the prey really is, from a recording's TargetLabeler file or the simulator: published
/// by the sensor beside the events, time-aligned with them, for evaluation and training tools.
///
/// Version 2 adds the true bearing and distance, which the simulator knows and labels do not.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("predator::v2::GroundTruth")]
#[repr(C)]
pub struct GroundTruth {
    /// Sequence and origin; `origin_t_us` is the label's time.
    pub stamp: Stamp,
    /// The label's `frameNumber` (or a running count for the simulator).
    pub label_frame: i64,
    /// 1 when a target is labelled, 0 for "no target".
    pub has_target: u8,
    /// Zero.
    pub reserved: [u8; 3],
    /// The label's `targetTypeID`.
    pub type_id: i32,
    /// Target centre column in jAER pixels (origin lower-left).
    pub x_px: f32,
    /// Target centre row in jAER pixels (0 at the bottom).
    pub y_px: f32,
    /// Target box width in pixels.
    pub width_px: f32,
    /// Target box height in pixels.
    pub height_px: f32,
    /// How long the label stays valid after its time, in µs.
    pub valid_for_us: i64,
    /// True bearing of the prey's centre from the camera's axis in degrees, positive to the
    /// right; NaN when unknown (a label file) or not visible.
    pub bearing_deg: f32,
    /// True distance from the camera to the prey's centre in metres; NaN when unknown.
    pub distance_m: f32,
}

/// Flag in [`EventBatchHeader::flags`]: the source has no more data (end of a recording).
pub const BATCH_END_OF_STREAM: u32 = 1;

/// User header of a DVS event batch; the payload is a slice of [`DvsEvent`] in time order.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("predator::v1::EventBatchHeader")]
#[repr(C)]
pub struct EventBatchHeader {
    /// Sequence and origin; `origin_t_us` is the time of the last event.
    pub stamp: Stamp,
    /// Time of the first event in µs (equal to `last_t_us` for an empty batch).
    pub first_t_us: i64,
    /// Time of the last event in µs.
    pub last_t_us: i64,
    /// Sensor width in pixels (events have `x < width`).
    pub width: u16,
    /// Sensor height in pixels (events have `y < height`).
    pub height: u16,
    /// Bit set of `BATCH_*` flags.
    pub flags: u32,
    /// Invalid event words the source skipped since the previous batch.
    pub skipped_events: u32,
    /// Zero.
    pub reserved: u32,
}

/// One APS (intensity) frame, up to DAVIS346 size.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("predator::v1::ApsFrame")]
#[repr(C)]
pub struct ApsFrame {
    /// Sequence and origin; `origin_t_us` is the end of the frame readout.
    pub stamp: Stamp,
    /// Start of frame readout in µs.
    pub frame_start_t_us: i64,
    /// End of frame readout in µs.
    pub frame_end_t_us: i64,
    /// Start of exposure in µs.
    pub exposure_start_t_us: i64,
    /// End of exposure in µs.
    pub exposure_end_t_us: i64,
    /// Width in pixels (240 for a DAVIS240).
    pub width: u16,
    /// Height in pixels (180 for a DAVIS240).
    pub height: u16,
    /// Zero.
    pub reserved: u32,
    /// Pixel values (reset minus signal read, ADC counts), row-major, row 0 at the bottom as jAER;
    /// only the first `width * height` are used.
    pub pixels: [u16; APS_MAX_PIXELS],
}

impl Default for ApsFrame {
    /// All zero (arrays this long have no derived `Default`).
    fn default() -> Self {
        Self {
            stamp: Stamp::default(),
            frame_start_t_us: 0,
            frame_end_t_us: 0,
            exposure_start_t_us: 0,
            exposure_end_t_us: 0,
            width: 0,
            height: 0,
            reserved: 0,
            pixels: [0; APS_MAX_PIXELS],
        }
    }
}

/// [`CnnInput::origin`]: a DVS event histogram.
pub const INPUT_ORIGIN_DVS: u8 = 0;
/// [`CnnInput::origin`]: a subsampled APS frame.
pub const INPUT_ORIGIN_APS: u8 = 1;

/// One CNN input image, normalised to `0..=1`, upright (row 0 is the top of the scene).
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("predator::v1::CnnInput")]
#[repr(C)]
pub struct CnnInput {
    /// Sequence and origin; `origin_t_us` is the time of the last event (or frame end).
    pub stamp: Stamp,
    /// Time of the first event (or exposure start) in µs.
    pub first_t_us: i64,
    /// Time of the last event (or exposure end) in µs.
    pub last_t_us: i64,
    /// Events accumulated into this input (0 for an APS frame).
    pub event_count: u32,
    /// Events the background-activity filter removed while this input was accumulated.
    pub filtered_events: u32,
    /// Side of the square image in pixels (at most [`CNN_MAX_SIDE`]).
    pub side: u16,
    /// [`INPUT_ORIGIN_DVS`] or [`INPUT_ORIGIN_APS`].
    pub origin: u8,
    /// Zero.
    pub reserved: [u8; 5],
    /// `side * side` values, row-major, rows top to bottom; the rest is unused.
    pub values: [f32; CNN_MAX_SIDE * CNN_MAX_SIDE],
}

impl Default for CnnInput {
    /// All zero (arrays this long have no derived `Default`).
    fn default() -> Self {
        Self {
            stamp: Stamp::default(),
            first_t_us: 0,
            last_t_us: 0,
            event_count: 0,
            filtered_events: 0,
            side: 0,
            origin: 0,
            reserved: [0; 5],
            values: [0.0; CNN_MAX_SIDE * CNN_MAX_SIDE],
        }
    }
}

impl CnnInput {
    /// The `side * side` values in use, or `None` when `side` is out of range (a malformed
    /// message).
    pub fn image(&self) -> Option<&[f32]> {
        let side = self.side as usize;
        (side > 0 && side <= CNN_MAX_SIDE).then(|| &self.values[..side * side])
    }
}

/// Index of the "no prey" output in [`CnnOutput::probabilities`].
pub const CNN_OUTPUT_NONE: usize = 9;
/// Names of the CNN outputs in the paper's order.
pub const CNN_OUTPUT_NAMES: [&str; CNN_OUTPUTS] = [
    "L:S", "L:M", "L:XL", "C:S", "C:M", "C:XL", "R:S", "R:M", "R:XL", "N",
];

/// The ten CNN outputs for one input.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("predator::v1::CnnOutput")]
#[repr(C)]
pub struct CnnOutput {
    /// Sequence and origin (copied from the input).
    pub stamp: Stamp,
    /// `seq` of the [`CnnInput`] this was computed from.
    pub input_seq: u64,
    /// Wall time the forward pass took, in µs.
    pub inference_us: u32,
    /// Origin of the input ([`INPUT_ORIGIN_DVS`] or [`INPUT_ORIGIN_APS`]).
    pub input_origin: u8,
    /// Zero.
    pub reserved: [u8; 3],
    /// Softmax outputs: L:S, L:M, L:XL, C:S, C:M, C:XL, R:S, R:M, R:XL, N.
    pub probabilities: [f32; CNN_OUTPUTS],
}

/// Prey side: left of the field of view.
pub const SIDE_LEFT: u8 = 0;
/// Prey side: centre.
pub const SIDE_CENTER: u8 = 1;
/// Prey side: right.
pub const SIDE_RIGHT: u8 = 2;
/// Prey side: not visible.
pub const SIDE_NONE: u8 = 3;
/// Prey size class: small (far).
pub const SIZE_SMALL: u8 = 0;
/// Prey size class: medium.
pub const SIZE_MEDIUM: u8 = 1;
/// Prey size class: extra large (close).
pub const SIZE_XL: u8 = 2;
/// Prey size class: unknown (no prey).
pub const SIZE_NONE: u8 = 255;

/// Flag in [`PreyPosition::flags`]: the distance fields are valid (N was not the largest output).
pub const POSITION_HAS_DISTANCE: u32 = 1;
/// Largest [`PreyPosition::bearing_deg`] either way, in degrees: half the horizontal field of
/// view of the DAVIS240 with its usual lens (81 degrees).
pub const BEARING_MAX_DEG: f64 = 40.5;

/// Where the prey is, as the position extractor computed it from one CNN output.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("predator::v1::PreyPosition")]
#[repr(C)]
pub struct PreyPosition {
    /// Sequence and origin (copied from the CNN output).
    pub stamp: Stamp,
    /// `seq` of the [`CnnOutput`] this was computed from.
    pub cnn_seq: u64,
    /// Raw analog angle in degrees, `0..=180` as the paper defines it (90 = straight ahead).
    pub angle_raw_deg: f32,
    /// Low-pass filtered angle in degrees.
    pub angle_deg: f32,
    /// Filtered bearing in degrees within the field of view,
    /// `-`[`BEARING_MAX_DEG`]`..=`[`BEARING_MAX_DEG`], positive to the right.
    pub bearing_deg: f32,
    /// Raw analog distance in metres.
    pub distance_raw_m: f32,
    /// Low-pass filtered distance in metres.
    pub distance_m: f32,
    /// Bit set of `POSITION_*` flags.
    pub flags: u32,
    /// Raw digital side (argmax): one of the `SIDE_*` constants.
    pub side_raw: u8,
    /// Side after the leaky filter and the logical constraints.
    pub side: u8,
    /// Raw digital size class: one of the `SIZE_*` constants.
    pub size_raw: u8,
    /// Size class after the leaky filter and the logical constraints.
    pub size: u8,
    /// Zero.
    pub reserved: u32,
}

/// Controller FSM state: avoiding an obstacle (always has priority).
pub const FSM_AVOID: u8 = 0;
/// Controller FSM state: wandering and searching for the prey.
pub const FSM_WANDER: u8 = 1;
/// Controller FSM state: approaching the prey.
pub const FSM_APPROACH: u8 = 2;
/// Controller FSM state: the prey is caught (centred and close).
pub const FSM_GOAL_ACHIEVED: u8 = 3;
/// Controller FSM state: stopped because perception or the laser scan is dead.
pub const FSM_SAFE_STOP: u8 = 4;

/// What the robot controller decided and sent.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("predator::v1::ControllerState")]
#[repr(C)]
pub struct ControllerState {
    /// Sequence and origin (of the newest position used).
    pub stamp: Stamp,
    /// Commanded forward velocity in m/s.
    pub linear_mps: f32,
    /// Commanded angular velocity in rad/s, positive counter-clockwise.
    pub angular_radps: f32,
    /// Nearest laser return in metres (infinity when none).
    pub nearest_obstacle_m: f32,
    /// Age of the newest prey position when this was decided, in ms of host time since the
    /// sensor published the data it came from (infinity when there is none).
    pub prey_age_ms: f32,
    /// Age of the newest laser scan, in ms of host time since it arrived (infinity when none).
    pub scan_age_ms: f32,
    /// One of the `FSM_*` constants.
    pub fsm_state: u8,
    /// Why the robot is stopped in [`FSM_SAFE_STOP`]: one of the `STOP_*` constants.
    pub stop_reason: u8,
    /// Zero.
    pub reserved: [u8; 2],
}

/// [`ControllerState::stop_reason`]: not stopped for safety.
pub const STOP_NONE: u8 = 0;
/// [`ControllerState::stop_reason`]: no fresh prey position (perception is dead).
pub const STOP_PERCEPTION_DEAD: u8 = 1;
/// [`ControllerState::stop_reason`]: no fresh laser scan (never drive blind).
pub const STOP_SCAN_DEAD: u8 = 2;
/// Names of the `FSM_*` states, by value.
pub const FSM_NAMES: [&str; 5] = ["avoid", "wander", "approach", "goal_achieved", "safe_stop"];
/// Names of the `STOP_*` reasons, by value.
pub const STOP_NAMES: [&str; 3] = ["none", "perception_dead", "scan_dead"];

/// Most bodies a [`WorldState`] holds: the two robots and up to eight people.
pub const WORLD_MAX_BODIES: usize = 10;
/// Most static obstacles a [`WorldState`] holds.
pub const WORLD_MAX_OBSTACLES: usize = 32;

/// [`BodyState::kind`]: the predator robot (the one with the camera and the laser).
pub const BODY_PREDATOR: u8 = 0;
/// [`BodyState::kind`]: the prey robot.
pub const BODY_PREY: u8 = 1;
/// [`BodyState::kind`]: a walking person (a vertical cylinder).
pub const BODY_PERSON: u8 = 2;

/// [`Obstacle::kind`]: a box.
pub const OBSTACLE_BOX: u8 = 0;
/// [`Obstacle::kind`]: a vertical cylinder.
pub const OBSTACLE_CYLINDER: u8 = 1;

/// One moving body of the simulated world. World frame: metres, the arena's inner walls span
/// `0..arena_width_m` in x and `0..arena_depth_m` in y, yaw counter-clockwise from +x.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("predator::v1::BodyState")]
#[repr(C)]
pub struct BodyState {
    /// One of the `BODY_*` constants.
    pub kind: u8,
    /// Zero.
    pub reserved: [u8; 7],
    /// Centre of the footprint, x in m.
    pub x_m: f64,
    /// Centre of the footprint, y in m.
    pub y_m: f64,
    /// Heading in rad, counter-clockwise from +x, in (-pi, pi].
    pub yaw_rad: f64,
    /// Forward velocity in the body frame, m/s.
    pub vx_mps: f32,
    /// Leftward velocity in the body frame, m/s.
    pub vy_mps: f32,
    /// Angular velocity, rad/s counter-clockwise.
    pub wz_radps: f32,
    /// Footprint length along the heading in m (a person: the diameter).
    pub length_m: f32,
    /// Footprint width in m (a person: the diameter).
    pub width_m: f32,
    /// Height in m.
    pub height_m: f32,
}

/// One static obstacle of the simulated world.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("predator::v1::Obstacle")]
#[repr(C)]
pub struct Obstacle {
    /// [`OBSTACLE_BOX`] or [`OBSTACLE_CYLINDER`].
    pub kind: u8,
    /// Zero.
    pub reserved: [u8; 7],
    /// Centre, x in m.
    pub x_m: f64,
    /// Centre, y in m.
    pub y_m: f64,
    /// A box's yaw in rad (0 for a cylinder).
    pub yaw_rad: f64,
    /// A box's half size along its own x in m; a cylinder's radius.
    pub half_x_m: f32,
    /// A box's half size along its own y in m; a cylinder's radius.
    pub half_y_m: f32,
    /// Height in m.
    pub height_m: f32,
    /// Zero.
    pub reserved2: u32,
}

/// The state of the simulated world at one step: published by the world stage on `sim/world`
/// at least 500 times per simulated second; the simulated camera renders from it.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("predator::v1::WorldState")]
#[repr(C)]
pub struct WorldState {
    /// Sequence and origin; `origin_t_us` is the simulation time.
    pub stamp: Stamp,
    /// Simulation time in µs since the world started.
    pub sim_time_us: i64,
    /// Inner width of the arena (x) in m.
    pub arena_width_m: f32,
    /// Inner depth of the arena (y) in m.
    pub arena_depth_m: f32,
    /// Wall height in m.
    pub wall_height_m: f32,
    /// Bodies in use in `bodies` (the predator first, then the prey, then people).
    pub body_count: u32,
    /// Obstacles in use in `obstacles`.
    pub obstacle_count: u32,
    /// Zero.
    pub reserved: u32,
    /// The moving bodies; the first `body_count` are used.
    pub bodies: [BodyState; WORLD_MAX_BODIES],
    /// The static obstacles; the first `obstacle_count` are used.
    pub obstacles: [Obstacle; WORLD_MAX_OBSTACLES],
}

impl WorldState {
    /// The bodies in use, or `None` when `body_count` is out of range (a malformed message).
    pub fn bodies(&self) -> Option<&[BodyState]> {
        let n = self.body_count as usize;
        (n <= WORLD_MAX_BODIES).then(|| &self.bodies[..n])
    }

    /// The obstacles in use, or `None` when `obstacle_count` is out of range.
    pub fn obstacles(&self) -> Option<&[Obstacle]> {
        let n = self.obstacle_count as usize;
        (n <= WORLD_MAX_OBSTACLES).then(|| &self.obstacles[..n])
    }
}

/// Most capture times a [`ChaseSummary`] lists.
pub const CHASE_MAX_CAPTURES: usize = 256;

/// The score of the chase so far, from the world stage on `sim/chase`: published once a
/// simulated second and at every capture, so the newest one is the whole story.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("predator::v1::ChaseSummary")]
#[repr(C)]
pub struct ChaseSummary {
    /// Sequence and origin; `origin_t_us` is the simulation time.
    pub stamp: Stamp,
    /// Simulation time in µs.
    pub sim_time_us: i64,
    /// Captures so far.
    pub captures: u32,
    /// Collisions so far, every body (one per contact episode).
    pub collisions: u32,
    /// Collisions of the predator.
    pub predator_collisions: u32,
    /// Capture times listed in `time_to_capture_s` (at most [`CHASE_MAX_CAPTURES`]).
    pub listed_captures: u32,
    /// Distance the predator drove, in m.
    pub predator_distance_m: f64,
    /// The prey's behaviour: 0 waypoints, 1 wander, 2 evasive.
    pub prey_behaviour: u8,
    /// Zero.
    pub reserved: [u8; 3],
    /// The prey's speed parameter in m/s.
    pub prey_speed_mps: f32,
    /// Time from each chase's start (or the prey's respawn) to its capture, in s.
    pub time_to_capture_s: [f32; CHASE_MAX_CAPTURES],
}

impl Default for ChaseSummary {
    /// All zero (arrays this long have no derived `Default`).
    fn default() -> Self {
        Self {
            stamp: Stamp::default(),
            sim_time_us: 0,
            captures: 0,
            collisions: 0,
            predator_collisions: 0,
            listed_captures: 0,
            predator_distance_m: 0.0,
            prey_behaviour: 0,
            reserved: [0; 3],
            prey_speed_mps: 0.0,
            time_to_capture_s: [0.0; CHASE_MAX_CAPTURES],
        }
    }
}

/// Names of [`ChaseSummary::prey_behaviour`], by value.
pub const PREY_BEHAVIOUR_NAMES: [&str; 3] = ["waypoints", "wander", "evasive"];
