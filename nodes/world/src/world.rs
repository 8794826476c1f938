//! The world: two Summit XL bodies, people, the laser, capture and respawn, stepped at a fixed
//! step of sim time.

use crate::geom::{Pose, Rect, Shape, Vec2};
use crate::kinematics::{accelerate, integrate, Twist};
use crate::laser::{Laser, Scan};
use predator_runtime::{ParamError, StageParams};

use crate::params::WorldParams;
use crate::people::{People, Person};
use crate::prey::PreyDriver;
use crate::rng::Rng;
use crate::scene::{body_rect, Caster, Contact, Scene, PERSON_RADIUS_M};
use crate::snapshot::{BodyKind, BodyState, Odometry, Snapshot};
use crate::stats::{CaptureEvent, ChaseStats, CollisionEvent, TrajectorySample};
use crate::steering::{body_radius_m, Surroundings};

/// A body in contact stays in the same contact episode until its footprint grown by this
/// margin touches nothing, in m.
pub const CONTACT_RELEASE_M: f64 = 0.05;

/// Random poses tried for a start or a respawn before giving up (a respawn tries again at the
/// next step).
pub const PLACEMENT_TRIES: usize = 10_000;

/// Least gap between a random pose's footprint and walls or obstacles, in m.
const PLACEMENT_MARGIN_M: f64 = 0.1;

/// Random streams of one seed, one per subsystem.
const STREAM_PLACEMENT: u64 = 1;
const STREAM_PREY: u64 = 2;
const STREAM_PEOPLE: u64 = 3;
const STREAM_LASER: u64 = 4;

/// Why a world could not be made.
#[derive(Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WorldError {
    /// A parameter at fault.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// No free random start pose was found.
    #[error("no free start pose for the {body:?} in {tries} tries (crowded arena?)")]
    NoStartPose {
        /// The robot.
        body: BodyKind,
        /// Poses tried.
        tries: usize,
    },
    /// A person could not be placed.
    #[error("no free place for person {index} (crowded arena?)")]
    NoPlaceForPerson {
        /// Index of the person.
        index: usize,
    },
}

/// Why a step was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StepError {
    /// The step is not in `0.000001..=1` s (whole µs after rounding).
    #[error("dt_s = {dt_s} is outside 0.000001..=1")]
    Dt {
        /// The step given, in s.
        dt_s: f64,
    },
}

/// What happened in one step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepOutput {
    /// A laser scan, when one fell due in this step (every `1 / laser.rate_hz` s of sim time,
    /// the first in the first step); cast on the state at the end of the step.
    pub scan: Option<Scan>,
    /// Odometry, when due (every `1 / odom_rate_hz` s, the first in the first step).
    pub odom: Option<Odometry>,
    /// A capture, when one happened in this step.
    pub capture: Option<CaptureEvent>,
    /// Contact episodes that began in this step (0, 1 or 2).
    pub new_collisions: u8,
}

/// A robot body.
#[derive(Debug, Clone, Copy)]
struct Body {
    kind: BodyKind,
    pose: Pose,
    velocity: Twist,
    in_contact: bool,
    blocked: bool,
}

impl Body {
    fn new(kind: BodyKind, pose: Pose) -> Self {
        Self {
            kind,
            pose,
            velocity: Twist::ZERO,
            in_contact: false,
            blocked: false,
        }
    }
    fn state(&self) -> BodyState {
        BodyState {
            kind: self.kind,
            pose: self.pose,
            velocity: self.velocity,
        }
    }
}

/// A periodic schedule on sim time: due at `round(k * period_us)` for k = 0, 1, ...
#[derive(Debug, Clone, Copy)]
struct Schedule {
    period_us: f64,
    k: u64,
}

impl Schedule {
    fn new(rate_hz: f64) -> Self {
        Self {
            period_us: 1e6 / rate_hz,
            k: 0,
        }
    }
    fn due_us(&self) -> i64 {
        (self.k as f64 * self.period_us).round() as i64
    }
    /// Whether it fell due by `t_us`; if so, moves past `t_us` (missed ones are skipped).
    fn take(&mut self, t_us: i64) -> bool {
        if self.due_us() > t_us {
            return false;
        }
        while self.due_us() <= t_us {
            self.k += 1;
        }
        true
    }
}

/// What a moving body may touch: the scene, people and the other robot.
fn contact(scene: &Scene, people: &[Person], other: &Rect, r: &Rect) -> Option<Contact> {
    scene
        .static_contact(r)
        .or_else(|| {
            people
                .iter()
                .position(|p| r.overlaps_circle(p.position, PERSON_RADIUS_M))
                .map(Contact::Person)
        })
        .or_else(|| r.overlaps_rect(other).then_some(Contact::Robot))
}

/// Moves `body` one step towards `target`; returns the distance moved (m) and the contact
/// when a new contact episode began.
fn advance(
    body: &mut Body,
    target: Twist,
    params: &WorldParams,
    dt_s: f64,
    touches: impl Fn(&Rect) -> Option<Contact>,
) -> (f64, Option<Contact>) {
    let velocity = accelerate(body.velocity, target, &params.body, dt_s);
    let next = integrate(body.pose, velocity, dt_s);
    if let Some(c) = touches(&body_rect(next)) {
        body.velocity = Twist::ZERO;
        body.blocked = true;
        let new = !body.in_contact;
        body.in_contact = true;
        return (0.0, new.then_some(c));
    }
    let moved = next.position().distance(body.pose.position());
    body.pose = next;
    body.velocity = velocity;
    body.blocked = false;
    if body.in_contact && touches(&body_rect(next).inflated(CONTACT_RELEASE_M)).is_none() {
        body.in_contact = false;
    }
    (moved, None)
}

/// The simulated world.
#[derive(Debug, Clone)]
pub struct World {
    params: WorldParams,
    scene: Scene,
    caster: Caster,
    t_us: i64,
    predator: Body,
    prey: Body,
    prey_driver: PreyDriver,
    people: People,
    laser: Laser,
    placement: Rng,
    cmd: Twist,
    cmd_t_us: Option<i64>,
    scans: Schedule,
    odoms: Schedule,
    samples: Schedule,
    in_zone_since_us: Option<i64>,
    chase_start_us: i64,
    respawn_pending: bool,
    stats: ChaseStats,
    shapes: Vec<Shape>,
}

impl World {
    /// A world from `params` (validated here), its random choices from `params.seed`.
    pub fn new(params: &WorldParams) -> Result<Self, WorldError> {
        params.validate()?;
        let scene = params.scene();
        let mut placement = Rng::new(params.seed, STREAM_PLACEMENT);
        let predator_pose = match params.predator_start {
            Some(p) => Pose::new(p.x_m, p.y_m, p.yaw_rad),
            None => random_pose(&scene, &mut placement, None, &[], &[]).ok_or(
                WorldError::NoStartPose {
                    body: BodyKind::Predator,
                    tries: PLACEMENT_TRIES,
                },
            )?,
        };
        let prey_pose = match params.prey_start {
            Some(p) => Pose::new(p.x_m, p.y_m, p.yaw_rad),
            None => {
                let away = Some((predator_pose.position(), params.start_separation_m));
                random_pose(
                    &scene,
                    &mut placement,
                    away,
                    &[body_rect(predator_pose)],
                    &[],
                )
                .ok_or(WorldError::NoStartPose {
                    body: BodyKind::Prey,
                    tries: PLACEMENT_TRIES,
                })?
            }
        };
        let robots = [body_rect(predator_pose), body_rect(prey_pose)];
        let people = People::new(
            &params.people,
            &scene,
            &robots,
            Rng::new(params.seed, STREAM_PEOPLE),
        )
        .map_err(|index| WorldError::NoPlaceForPerson { index })?;
        let prey_driver = PreyDriver::new(params, Rng::new(params.seed, STREAM_PREY), prey_pose);
        let mut stats = ChaseStats::new(
            params.prey_behaviour,
            params.prey_speed_mps,
            params.trajectory_period_s,
        );
        stats.trajectory.push(TrajectorySample {
            t_s: 0.0,
            predator: predator_pose,
            prey: prey_pose,
        });
        let mut samples = Schedule::new(1.0 / params.trajectory_period_s);
        samples.k = 1;
        Ok(Self {
            caster: scene.caster(),
            scene,
            t_us: 0,
            predator: Body::new(BodyKind::Predator, predator_pose),
            prey: Body::new(BodyKind::Prey, prey_pose),
            prey_driver,
            people,
            laser: Laser::new(&params.laser, Rng::new(params.seed, STREAM_LASER)),
            placement,
            cmd: Twist::ZERO,
            cmd_t_us: None,
            scans: Schedule::new(params.laser.rate_hz),
            odoms: Schedule::new(params.odom_rate_hz),
            samples,
            in_zone_since_us: None,
            chase_start_us: 0,
            respawn_pending: false,
            stats,
            shapes: Vec::new(),
            params: params.clone(),
        })
    }

    /// The parameters (validated).
    pub fn params(&self) -> &WorldParams {
        &self.params
    }

    /// The static scene: arena and obstacles.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Sim time, in µs since the start.
    pub fn time_us(&self) -> i64 {
        self.t_us
    }

    /// Sim time, in s since the start.
    pub fn time_s(&self) -> f64 {
        self.t_us as f64 * 1e-6
    }

    /// The predator's velocity command (`cmd_vel`), received at sim time `now_us`. The base
    /// follows it within its limits until a newer one comes; when none came for
    /// `cmd_vel_timeout_s`, it brakes to a stop. Non-finite components read as 0.
    pub fn set_predator_cmd(&mut self, cmd: Twist, now_us: i64) {
        self.cmd = cmd;
        self.cmd_t_us = Some(now_us);
    }

    /// The predator's state.
    pub fn predator(&self) -> BodyState {
        self.predator.state()
    }

    /// The prey's state.
    pub fn prey(&self) -> BodyState {
        self.prey.state()
    }

    /// The people's states, in order.
    pub fn people(&self) -> impl Iterator<Item = BodyState> + '_ {
        let speed = self.people.speed_mps();
        self.people.people.iter().map(move |p| BodyState {
            kind: BodyKind::Person,
            pose: Pose::new(p.position.x, p.position.y, p.yaw_rad),
            velocity: Twist::new(if p.walking { speed } else { 0.0 }, 0.0, 0.0),
        })
    }

    /// The state of every moving body now.
    pub fn snapshot(&self) -> Snapshot {
        let mut s = Snapshot::default();
        self.snapshot_into(&mut s);
        s
    }

    /// [`Self::snapshot`] into `out`, reusing its allocation.
    pub fn snapshot_into(&self, out: &mut Snapshot) {
        out.t_us = self.t_us;
        out.bodies.clear();
        out.bodies.push(self.predator.state());
        out.bodies.push(self.prey.state());
        out.bodies.extend(self.people());
    }

    /// The predator's odometry now.
    pub fn odometry(&self) -> Odometry {
        Odometry {
            t_us: self.t_us,
            pose: self.predator.pose,
            velocity: self.predator.velocity,
        }
    }

    /// The laser's pose in the world frame now (the predator's pose moved by
    /// `laser.mount_x_m`, `laser.mount_y_m`).
    pub fn laser_origin(&self) -> Pose {
        self.laser.origin(self.predator.pose)
    }

    /// A laser scan of the present state (outside the 40 Hz schedule, e.g. for a test; it
    /// draws on the laser's own noise stream, never on the world's).
    pub fn scan(&mut self) -> Scan {
        self.shapes.clear();
        self.people.shapes(&mut self.shapes);
        self.shapes.push(Shape::rect(&body_rect(self.prey.pose)));
        self.laser
            .scan(self.t_us, self.predator.pose, &self.caster, &self.shapes)
    }

    /// The chase so far.
    pub fn stats(&self) -> &ChaseStats {
        &self.stats
    }

    /// Arrivals of the prey at a waypoint so far (`waypoints` behaviour; a prey holding at a
    /// single waypoint counts it once).
    pub fn prey_waypoints_reached(&self) -> u64 {
        self.prey_driver.waypoints_reached()
    }

    /// Whether an evasive prey is fleeing now.
    pub fn prey_fleeing(&self) -> bool {
        self.prey_driver.fleeing()
    }

    /// The walls and obstacles prepared for ray casts, and the shapes of every moving body
    /// except `me` into `out` (people, the other robot).
    pub(crate) fn surroundings_of(&self, me: BodyKind, out: &mut Vec<Shape>) -> &Caster {
        out.clear();
        self.people.shapes(out);
        let other = match me {
            BodyKind::Prey => self.predator.pose,
            _ => self.prey.pose,
        };
        out.push(Shape::rect(&body_rect(other)));
        &self.caster
    }

    /// Advances the world by `dt_s` (rounded to whole µs; the stage calls it every 1 ms of
    /// sim time): the prey decides, both robots move, the people walk, then capture, the
    /// trajectory sample and the due scan and odometry are taken on the new state.
    pub fn step(&mut self, dt_s: f64) -> Result<StepOutput, StepError> {
        let dt_us = (dt_s * 1e6).round();
        if !(1.0..=1e6).contains(&dt_us) {
            return Err(StepError::Dt { dt_s });
        }
        let dt_us = dt_us as i64;
        let dt = dt_us as f64 * 1e-6;
        let mut out = StepOutput::default();
        self.drive_prey();
        let timeout_us = (self.params.cmd_vel_timeout_s * 1e6).round() as i64;
        let target = match self.cmd_t_us {
            Some(t) if self.t_us.saturating_sub(t) <= timeout_us => self.cmd,
            _ => Twist::ZERO,
        };
        let t_s = (self.t_us + dt_us) as f64 * 1e-6;
        let (scene, people) = (&self.scene, &self.people.people);
        let prey_rect = body_rect(self.prey.pose);
        let (moved, hit) = advance(&mut self.predator, target, &self.params, dt, |r| {
            contact(scene, people, &prey_rect, r)
        });
        self.stats.distance_m += moved;
        if let Some(with) = hit {
            out.new_collisions += 1;
            self.stats.collision(CollisionEvent {
                t_s,
                body: BodyKind::Predator,
                pose: self.predator.pose,
                with,
            });
        }
        let prey_target = self.prey_driver.twist(self.prey.pose, &self.params.body);
        let predator_rect = body_rect(self.predator.pose);
        let (moved, hit) = advance(&mut self.prey, prey_target, &self.params, dt, |r| {
            contact(scene, people, &predator_rect, r)
        });
        self.stats.prey_distance_m += moved;
        if let Some(with) = hit {
            out.new_collisions += 1;
            self.stats.collision(CollisionEvent {
                t_s,
                body: BodyKind::Prey,
                pose: self.prey.pose,
                with,
            });
        }
        let robots = [body_rect(self.predator.pose), body_rect(self.prey.pose)];
        self.people.step(dt, &self.scene, robots);
        self.t_us += dt_us;
        self.stats.sim_time_s = self.time_s();
        out.capture = self.check_capture();
        if self.samples.take(self.t_us) {
            self.stats.trajectory.push(TrajectorySample {
                t_s: self.time_s(),
                predator: self.predator.pose,
                prey: self.prey.pose,
            });
        }
        if self.scans.take(self.t_us) {
            out.scan = Some(self.scan());
        }
        if self.odoms.take(self.t_us) {
            out.odom = Some(self.odometry());
        }
        Ok(out)
    }

    /// Lets the prey's driver decide when it is due.
    fn drive_prey(&mut self) {
        if !self.prey_driver.due(self.t_us, self.prey.blocked) {
            return;
        }
        let mut shapes = std::mem::take(&mut self.shapes);
        shapes.clear();
        self.people.shapes(&mut shapes);
        shapes.push(Shape::rect(&body_rect(self.predator.pose)));
        let s = Surroundings {
            caster: &self.caster,
            dynamic: &shapes,
        };
        let (t, pose, predator) = (self.t_us, self.prey.pose, self.predator.pose.position());
        let velocity = self.prey.velocity;
        self.prey_driver
            .update(t, pose, velocity, predator, &s, &self.params.body);
        self.shapes = shapes;
    }

    /// Whether the prey is in the capture zone: within `capture_distance_m` of the predator's
    /// centre and within `capture_cone_deg` of its heading.
    pub fn prey_in_capture_zone(&self) -> bool {
        let rel = self.predator.pose.to_body(self.prey.pose.position());
        rel.norm() <= self.params.capture_distance_m
            && rel.y.atan2(rel.x).abs() <= self.params.capture_cone_deg.to_radians()
    }

    /// Counts a capture when the prey stayed in the zone for `capture_hold_s`, and respawns it.
    fn check_capture(&mut self) -> Option<CaptureEvent> {
        if self.respawn_pending {
            if let Some(pose) = self.respawn_pose() {
                self.respawn(pose);
                if let Some(e) = self.stats.capture_events.last_mut() {
                    e.respawn = Some(pose);
                }
            }
            return None;
        }
        if !self.prey_in_capture_zone() {
            self.in_zone_since_us = None;
            return None;
        }
        let since = *self.in_zone_since_us.get_or_insert(self.t_us);
        let hold_us = (self.params.capture_hold_s * 1e6).round() as i64;
        if self.t_us - since < hold_us {
            return None;
        }
        self.in_zone_since_us = None;
        let respawn = self.respawn_pose();
        let event = CaptureEvent {
            t_s: self.time_s(),
            time_to_capture_s: (self.t_us - self.chase_start_us) as f64 * 1e-6,
            predator: self.predator.pose,
            prey: self.prey.pose,
            respawn,
        };
        self.stats.capture(event);
        match respawn {
            Some(pose) => self.respawn(pose),
            None => self.respawn_pending = true,
        }
        Some(event)
    }

    fn respawn_pose(&mut self) -> Option<Pose> {
        let people: Vec<Vec2> = self.people.people.iter().map(|p| p.position).collect();
        let away = Some((
            self.predator.pose.position(),
            self.params.respawn_distance_m,
        ));
        let predator = [body_rect(self.predator.pose)];
        random_pose(&self.scene, &mut self.placement, away, &predator, &people)
    }

    fn respawn(&mut self, pose: Pose) {
        self.prey = Body::new(BodyKind::Prey, pose);
        self.prey_driver.respawned(pose, self.t_us);
        self.respawn_pending = false;
        self.chase_start_us = self.t_us;
    }
}

/// A random pose whose footprint keeps [`PLACEMENT_MARGIN_M`] from walls and obstacles, does
/// not touch `robots` (grown by the same margin) or people, and whose centre is at least
/// `away.1` m from `away.0`.
fn random_pose(
    scene: &Scene,
    rng: &mut Rng,
    away: Option<(Vec2, f64)>,
    robots: &[Rect],
    people: &[Vec2],
) -> Option<Pose> {
    let r = body_radius_m();
    let a = &scene.arena;
    (0..PLACEMENT_TRIES).find_map(|_| {
        let x = rng.uniform(r, a.width_m - r);
        let y = rng.uniform(r, a.height_m - r);
        let yaw = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
        let pose = Pose::new(x, y, yaw);
        let far = away.is_none_or(|(p, d)| pose.position().distance(p) >= d);
        let rect = body_rect(pose).inflated(PLACEMENT_MARGIN_M);
        let free = far
            && scene.static_contact(&rect).is_none()
            && robots.iter().all(|o| !rect.overlaps_rect(o))
            && people
                .iter()
                .all(|p| !rect.overlaps_circle(*p, PERSON_RADIUS_M));
        free.then_some(pose)
    })
}
