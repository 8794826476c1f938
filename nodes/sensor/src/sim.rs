//! The simulated DAVIS240 as a source (`source = "sim"`): the world stage's state in, the camera
//! on the predator renders it, and out come DVS events, APS frames and ground truth, the same
//! messages a camera and a labelled recording give. No IPC here: [`SimCamera::push_world`] takes
//! one world state at a time.

use predator_camera::{BodyDims, BodyPose, BoxObstacle, CameraParams, Cylinder, DavisSim, Scene};
use predator_messages::{
    ApsFrame, DvsEvent, GroundTruth, WorldState, APS_MAX_PIXELS, BODY_PERSON, BODY_PREDATOR,
    BODY_PREY, OBSTACLE_CYLINDER,
};
use predator_runtime::ParamError;
use serde::{Deserialize, Serialize};

use crate::check_range;

/// Parameters of the simulated camera source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// The camera: optics, mount, render rate, the DVS pixel model and its noise, APS frames
    /// (the `[params.camera]` table; every key and its default in `predator-camera`'s
    /// `CameraParams`).
    pub camera: CameraParams,
    /// Largest event batch published, in events; `1..=8192`. Default 8192.
    pub max_events_per_batch: usize,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            camera: CameraParams::default(),
            max_events_per_batch: predator_messages::MAX_EVENTS_PER_BATCH,
        }
    }
}

impl SimParams {
    /// Checks every parameter (the camera's as `camera.*`).
    pub fn validate(&self) -> Result<(), ParamError> {
        self.camera.validate().map_err(|e| e.nested("camera"))?;
        check_range(
            "max_events_per_batch",
            self.max_events_per_batch as f64,
            1.0,
            predator_messages::MAX_EVENTS_PER_BATCH as f64,
        )
    }
}

/// A world state the camera cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WorldStateError {
    /// `body_count` or `obstacle_count` beyond the message's arrays.
    #[error("world state {seq}: {bodies} bodies, {obstacles} obstacles: more than it holds")]
    Counts {
        /// The state's sequence number.
        seq: u64,
        /// Its body count.
        bodies: u32,
        /// Its obstacle count.
        obstacles: u32,
    },
    /// No predator among the bodies: nowhere to put the camera.
    #[error("world state {seq} has no predator")]
    NoPredator {
        /// The state's sequence number.
        seq: u64,
    },
    /// A pose or size that is not a finite number.
    #[error("world state {seq}: a body or obstacle is not finite")]
    NotFinite {
        /// The state's sequence number.
        seq: u64,
    },
}

/// The camera's view of `w`: the arena, the obstacles, the people, the prey, and the camera
/// mounted on the predator as `camera` says.
pub fn scene_of(w: &WorldState, camera: &CameraParams) -> Result<Scene, WorldStateError> {
    let seq = w.stamp.seq;
    let (Some(bodies), Some(obstacles)) = (w.bodies(), w.obstacles()) else {
        return Err(WorldStateError::Counts {
            seq,
            bodies: w.body_count,
            obstacles: w.obstacle_count,
        });
    };
    let finite = bodies
        .iter()
        .all(|b| b.x_m.is_finite() && b.y_m.is_finite() && b.yaw_rad.is_finite())
        && obstacles
            .iter()
            .all(|o| o.x_m.is_finite() && o.y_m.is_finite() && o.yaw_rad.is_finite())
        && [w.arena_width_m, w.arena_depth_m, w.wall_height_m]
            .iter()
            .all(|v| v.is_finite());
    if !finite {
        return Err(WorldStateError::NotFinite { seq });
    }
    let predator = bodies
        .iter()
        .find(|b| b.kind == BODY_PREDATOR)
        .ok_or(WorldStateError::NoPredator { seq })?;
    let mut scene = Scene::default();
    scene.arena.width = f64::from(w.arena_width_m);
    scene.arena.depth = f64::from(w.arena_depth_m);
    scene.arena.wall_height = f64::from(w.wall_height_m);
    for o in obstacles {
        if o.kind == OBSTACLE_CYLINDER {
            scene.cylinders.push(Cylinder {
                x: o.x_m,
                y: o.y_m,
                radius: f64::from(o.half_x_m),
                height: f64::from(o.height_m),
            });
        } else {
            scene.boxes.push(BoxObstacle {
                x: o.x_m,
                y: o.y_m,
                half_x: f64::from(o.half_x_m),
                half_y: f64::from(o.half_y_m),
                yaw: o.yaw_rad,
                height: f64::from(o.height_m),
            });
        }
    }
    scene.people = bodies
        .iter()
        .filter(|b| b.kind == BODY_PERSON)
        .map(|b| Cylinder {
            radius: f64::from(b.width_m) / 2.0,
            height: f64::from(b.height_m),
            ..Cylinder::person(b.x_m, b.y_m)
        })
        .collect();
    if let Some(prey) = bodies.iter().find(|b| b.kind == BODY_PREY) {
        scene.prey = Some(BodyPose {
            x: prey.x_m,
            y: prey.y_m,
            yaw: prey.yaw_rad,
        });
        scene.prey_dims = BodyDims {
            length: f64::from(prey.length_m),
            width: f64::from(prey.width_m),
            height: f64::from(prey.height_m),
        };
    }
    scene.camera = camera.mount(predator.x_m, predator.y_m, predator.yaw_rad);
    Ok(scene)
}

/// What one render gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Render {
    /// The ground truth of the render, as the message (stamp left to the publisher).
    pub truth: GroundTruth,
    /// Renders skipped before this one because world states came further apart than the
    /// render period (the world or this stage fell behind).
    pub skipped_renders: u64,
}

/// The simulated camera source: renders at `render_hz` of simulation time from the world states
/// it is given.
pub struct SimCamera {
    params: SimParams,
    sim: DavisSim,
    next_render_us: Option<i64>,
    renders: u64,
    events: Vec<predator_camera::Event>,
}

impl std::fmt::Debug for SimCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimCamera")
            .field("renders", &self.renders)
            .field("next_render_us", &self.next_render_us)
            .finish()
    }
}

/// Why a world state could not be rendered.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The state itself is unusable.
    #[error(transparent)]
    World(#[from] WorldStateError),
    /// The camera refused the render (time going backwards).
    #[error(transparent)]
    Camera(#[from] predator_camera::StepError),
}

impl SimCamera {
    /// A camera with checked `params`.
    pub fn new(params: &SimParams) -> Result<Self, ParamError> {
        params.validate()?;
        Ok(Self {
            sim: DavisSim::new(&params.camera)?,
            params: params.clone(),
            next_render_us: None,
            renders: 0,
            events: Vec::new(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &SimParams {
        &self.params
    }

    /// The camera model itself (for tools that write what it rendered).
    pub fn camera(&mut self) -> &mut DavisSim {
        &mut self.sim
    }

    /// The sensor size (240 x 180).
    pub fn size(&self) -> (u16, u16) {
        (
            predator_camera::WIDTH as u16,
            predator_camera::HEIGHT as u16,
        )
    }

    /// A world state in. When a render is due at its time, renders, appends the DVS events since
    /// the previous render to `events` (time-ordered) and returns the render; `Ok(None)` when the
    /// state comes before the next render time. A world that restarted (its time went
    /// backwards) restarts the camera.
    pub fn push_world(
        &mut self,
        w: &WorldState,
        events: &mut Vec<DvsEvent>,
    ) -> Result<Option<Render>, SimError> {
        let t = w.sim_time_us;
        let period = self.sim.render_period_us();
        if let Some(next) = self.next_render_us {
            if t < next - period {
                tracing::info!(
                    t_us = t,
                    "world time went backwards: the camera starts again"
                );
                self.sim = DavisSim::new(&self.params.camera)
                    .expect("the parameters were valid when the camera was made");
                self.next_render_us = None;
            } else if t < next {
                return Ok(None);
            }
        }
        let scene = scene_of(w, &self.params.camera)?;
        self.events.clear();
        let truth = self.sim.step(&scene, t, &mut self.events)?;
        let skipped = self
            .next_render_us
            .map_or(0, |next| ((t - next) / period).max(0) as u64);
        self.next_render_us = Some(t + period);
        self.renders += 1;
        events.extend(
            self.events
                .iter()
                .map(|e| DvsEvent::new(e.t_us, e.x, e.y, e.on)),
        );
        Ok(Some(Render {
            truth: truth_message(&truth, self.renders, period),
            skipped_renders: skipped,
        }))
    }

    /// The APS frame whose readout ended by the last render, if one did.
    pub fn take_aps_frame(&mut self, out: &mut ApsFrame) -> bool {
        if !self.sim.aps_due() {
            return false;
        }
        let Some(f) = self.sim.take_aps_frame() else {
            return false;
        };
        let n = f.pixels.len().min(APS_MAX_PIXELS);
        out.frame_start_t_us = f.readout_start_us;
        out.frame_end_t_us = f.readout_end_us;
        out.exposure_start_t_us = f.exposure_start_us;
        out.exposure_end_t_us = f.exposure_end_us;
        out.width = f.width;
        out.height = f.height;
        out.reserved = 0;
        out.pixels[..n].copy_from_slice(&f.pixels[..n]);
        true
    }
}

/// The camera's ground truth as the message: a target when the prey is visible.
fn truth_message(t: &predator_camera::GroundTruth, frame: u64, period_us: i64) -> GroundTruth {
    let target = t.bbox.filter(|_| t.visible);
    let (x, y) = target.map_or((-1.0, -1.0), |b| b.centre());
    GroundTruth {
        stamp: Default::default(),
        label_frame: frame as i64,
        has_target: u8::from(target.is_some()),
        reserved: [0; 3],
        type_id: 0,
        x_px: x,
        y_px: y,
        width_px: target.map_or(0.0, |b| b.width()),
        height_px: target.map_or(0.0, |b| b.height()),
        valid_for_us: period_us,
        bearing_deg: if t.visible {
            t.bearing_deg as f32
        } else {
            f32::NAN
        },
        distance_m: if t.has_prey {
            t.distance_m as f32
        } else {
            f32::NAN
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use predator_messages::{BodyState, Stamp};

    /// The predator at (2, 3.35) looking along +x, the prey `ahead_m` in front of it.
    fn world(t_us: i64, ahead_m: f64, prey_y: f64) -> WorldState {
        let mut w = WorldState {
            stamp: Stamp::default(),
            sim_time_us: t_us,
            arena_width_m: 9.5,
            arena_depth_m: 6.7,
            wall_height_m: 3.0,
            body_count: 2,
            obstacle_count: 0,
            ..WorldState::default()
        };
        w.bodies[0] = BodyState {
            kind: BODY_PREDATOR,
            x_m: 2.0,
            y_m: 3.35,
            length_m: 0.73,
            width_m: 0.61,
            height_m: 0.39,
            ..BodyState::default()
        };
        w.bodies[1] = BodyState {
            kind: BODY_PREY,
            x_m: 2.0 + ahead_m,
            y_m: prey_y,
            ..w.bodies[0]
        };
        w
    }

    #[test]
    fn the_scene_holds_what_the_world_state_holds_with_the_camera_on_the_predator() {
        let mut w = world(0, 3.0, 3.35);
        w.obstacle_count = 2;
        w.obstacles[0].kind = OBSTACLE_CYLINDER;
        w.obstacles[0].half_x_m = 0.4;
        w.obstacles[1].half_x_m = 0.5;
        w.obstacles[1].half_y_m = 0.2;
        w.body_count = 3;
        w.bodies[2] = BodyState {
            kind: BODY_PERSON,
            width_m: 0.5,
            height_m: 1.75,
            ..BodyState::default()
        };
        let camera = CameraParams::default();
        let scene = scene_of(&w, &camera).unwrap();
        assert_eq!((scene.cylinders.len(), scene.boxes.len()), (1, 1));
        assert_eq!(scene.cylinders[0].radius, 0.4f32 as f64);
        assert_eq!(scene.people.len(), 1);
        assert_eq!(scene.prey.map(|p| p.x), Some(5.0));
        assert_eq!(scene.camera, camera.mount(2.0, 3.35, 0.0));
        let mut bad = w;
        bad.bodies[0].kind = BODY_PREY;
        bad.bodies[1].kind = BODY_PREY;
        assert!(matches!(
            scene_of(&bad, &camera),
            Err(WorldStateError::NoPredator { .. })
        ));
        bad.body_count = 99;
        assert!(matches!(
            scene_of(&bad, &camera),
            Err(WorldStateError::Counts { .. })
        ));
        let mut nan = w;
        nan.bodies[1].x_m = f64::NAN;
        assert!(matches!(
            scene_of(&nan, &camera),
            Err(WorldStateError::NotFinite { .. })
        ));
    }

    #[test]
    fn a_prey_crossing_the_view_gives_events_and_a_truth_to_the_right_then_left() {
        let mut cam = SimCamera::new(&SimParams::default()).unwrap();
        let period = 1000;
        let mut events = Vec::new();
        let mut truths = Vec::new();
        // World states every 0.5 ms: a render every other one. The prey crosses from the right
        // (y below the camera's) to the left at 1 m/s, 3 m ahead of the predator's centre.
        for k in 0..800i64 {
            let t = k * period / 2;
            let y = 3.35 - 0.2 + (t as f64 / 1e6);
            if let Some(r) = cam.push_world(&world(t, 3.0, y), &mut events).unwrap() {
                assert_eq!(r.skipped_renders, 0);
                truths.push(r.truth);
            }
        }
        assert_eq!(truths.len(), 400);
        assert!(events.windows(2).all(|w| w[0].t_us <= w[1].t_us));
        assert!(events.len() > 1000, "{} events", events.len());
        let first = truths[1];
        let last = truths[truths.len() - 1];
        assert_eq!((first.has_target, last.has_target), (1, 1));
        assert!(
            first.bearing_deg > 0.0 && last.bearing_deg < 0.0,
            "{first:?} {last:?}"
        );
        assert!(first.x_px > 120.0 && last.x_px < 120.0);
        // The camera sits 0.3 m ahead of the centre.
        assert!((first.distance_m - 2.7).abs() < 0.05, "{first:?}");
    }

    #[test]
    fn states_further_apart_than_a_render_count_the_skipped_renders_and_a_restart_starts_again() {
        let mut cam = SimCamera::new(&SimParams::default()).unwrap();
        let mut events = Vec::new();
        let r = cam.push_world(&world(0, 3.0, 3.35), &mut events).unwrap();
        assert_eq!(r.map(|r| r.skipped_renders), Some(0));
        let r = cam
            .push_world(&world(5000, 3.0, 3.35), &mut events)
            .unwrap();
        assert_eq!(r.map(|r| r.skipped_renders), Some(4));
        // The world restarted at 0: the camera too, no error.
        let r = cam.push_world(&world(0, 3.0, 3.35), &mut events).unwrap();
        assert!(r.is_some());
    }

    #[test]
    fn an_aps_frame_comes_at_its_rate_in_the_message_convention() {
        let mut cam = SimCamera::new(&SimParams::default()).unwrap();
        let mut events = Vec::new();
        let mut frame = Box::<ApsFrame>::default();
        let mut frames = 0;
        for k in 0..=200 {
            cam.push_world(&world(k * 1000, 3.0, 3.35), &mut events)
                .unwrap();
            if cam.take_aps_frame(&mut frame) {
                frames += 1;
                assert_eq!((frame.width, frame.height), (240, 180));
                assert!(frame.exposure_end_t_us <= frame.frame_end_t_us);
            }
        }
        // 15 Hz over 0.2 s.
        assert!((2..=4).contains(&frames), "{frames} frames");
        assert!(frame.pixels[..240 * 180].iter().any(|&p| p > 0));
    }

    #[test]
    fn camera_parameters_are_named_as_nested_keys() {
        let mut p = SimParams::default();
        p.camera.render_hz = 0.0;
        assert_eq!(p.validate().unwrap_err().parameter(), "camera.render_hz");
        p = SimParams {
            max_events_per_batch: 0,
            ..SimParams::default()
        };
        assert_eq!(
            p.validate().unwrap_err().parameter(),
            "max_events_per_batch"
        );
    }
}
