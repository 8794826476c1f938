//! The simulated world of the chase: PRED18's 9.5 x 6.7 m arena with its walls and optional
//! obstacles, two Summit XL bodies (the predator, driven from outside by `cmd_vel`; the prey,
//! driven by its own behaviour), optional walking people, the predator's laser and odometry,
//! and the capture rule that scores the chase.
//!
//! - [`WorldParams`] (serde, documented defaults, validated as a
//!   [`predator_runtime::StageParams`]: every refusal a [`predator_runtime::ParamError`] that
//!   names the parameter as a config spells it) describe it.
//! - [`World::new`] places everything from the seed; [`World::step`] advances it at a fixed
//!   step of sim time (the stage calls it every 1 ms) and returns what fell due: a [`Scan`] at
//!   40 Hz, [`Odometry`] at 50 Hz, a [`CaptureEvent`].
//! - [`World::set_predator_cmd`] is the predator's `cmd_vel`; mecanum kinematics with
//!   acceleration limits, caps and a command timeout ([`kinematics`]).
//! - A body that would touch a wall, an obstacle, a person or the other robot stops; each
//!   contact episode counts once ([`ChaseStats::collisions`]).
//! - [`World::snapshot`] is the state to publish; [`World::scene`] the static scene.
//! - [`PredatorAutopilot`] drives the predator without a controller (for recordings).
//! - [`node::run`] is the `world` stage: it paces sim time by wall time (`realtime_factor`,
//!   in steps of `step_ms`), takes the predator's `cmd_vel` and publishes `scan` and `odom` as
//!   the robot side of ROS 2 (the controller's topics, types and QoS), and publishes the world
//!   state on `sim/world` every step and the chase score on `sim/chase`. The message mapping
//!   and the pacing are pure functions in [`stage`].
//!
//! Everything random comes from `seed`: the same seed and the same commands give a
//! bit-identical run. Frames and units as `conventions.md`: metres, radians (yaw
//! counter-clockwise from +x), body frame x forward, y left; sim time in µs.
//!
//! ```
//! use predator_world::{Pose, Twist, World, WorldParams};
//!
//! let params = WorldParams {
//!     seed: 7,
//!     predator_start: Some(Pose::new(2.0, 3.35, 0.0)),
//!     ..WorldParams::default()
//! };
//! let mut world = World::new(&params)?;
//! let mut scans = 0;
//! for _ in 0..1000 {
//!     // 1 s of sim time at 1 ms steps, the predator driving forward at 0.5 m/s.
//!     world.set_predator_cmd(Twist::new(0.5, 0.0, 0.0), world.time_us());
//!     let out = world.step(0.001)?;
//!     scans += usize::from(out.scan.is_some());
//! }
//! assert_eq!(scans, 41); // due at 0 (the first step), 25 ms, ..., 1 s
//! let predator = world.predator().pose;
//! assert!(predator.x_m > 2.3 && predator.x_m < 2.5); // accelerating at 2 m/s^2, then 0.5 m/s
//! assert_eq!(world.snapshot().bodies.len(), 2); // no people by default
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod autopilot;
pub mod geom;
pub mod kinematics;
pub mod laser;
pub mod node;
pub mod params;
mod people;
mod prey;
pub mod rng;
pub mod scene;
pub mod snapshot;
pub mod stage;
pub mod stats;
mod steering;
pub mod world;

pub use autopilot::{AutopilotParams, PredatorAutopilot};
pub use geom::{Pose, Vec2};
pub use kinematics::Twist;
pub use laser::Scan;
pub use params::{
    unusable_reason, BodyParams, LaserParams, PeopleParams, PreyBehaviour, PreyParams,
    UnusableReason, WorldParams,
};
pub use scene::{Arena, Contact, Obstacle, Scene};
pub use snapshot::{BodyKind, BodyState, Odometry, Snapshot};
pub use stats::{CaptureEvent, ChaseStats, CollisionEvent, Collisions, TrajectorySample};
pub use world::{StepError, StepOutput, World, WorldError};
