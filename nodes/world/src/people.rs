//! Walking people: cylinders that walk in straight lines between random free points at their
//! speed, wait while something is in their way, and pick another goal when kept waiting for
//! `people.patience_s`.

use crate::geom::{Rect, Shape, Vec2};
use crate::params::PeopleParams;
use crate::rng::Rng;
use crate::scene::{Scene, PERSON_RADIUS_M};

/// A person does not step nearer than this to a robot's footprint, in m (it waits).
pub const PERSONAL_SPACE_M: f64 = 0.3;

/// Random goals tried before a person stays where it is for now.
const GOAL_TRIES: usize = 100;

/// One walking person.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Person {
    /// Centre, in m.
    pub position: Vec2,
    /// Where it walks to, in m.
    pub goal: Vec2,
    /// Direction it faces (towards its goal), in rad.
    pub yaw_rad: f64,
    /// Whether it moved in the last step.
    pub walking: bool,
    /// How long it has been blocked, in s.
    pub blocked_s: f64,
}

/// Whether a person at `p` is clear of the scene, the robots and the other people (index
/// `me` skipped).
pub(crate) fn person_free(
    p: Vec2,
    me: usize,
    scene: &Scene,
    robots: &[Rect],
    people: &[Person],
) -> bool {
    scene.circle_free(p, PERSON_RADIUS_M)
        && robots
            .iter()
            .all(|r| !r.overlaps_circle(p, PERSON_RADIUS_M))
        && people
            .iter()
            .enumerate()
            .all(|(j, q)| j == me || q.position.distance(p) >= 2.0 * PERSON_RADIUS_M)
}

/// A random free point for a person, walkable from `from` in a straight line past the
/// static scene (three parallel rays across the person's width), and that `accept`s.
fn pick_goal(
    from: Vec2,
    scene: &Scene,
    rng: &mut Rng,
    accept: impl Fn(Vec2) -> bool,
) -> Option<Vec2> {
    let a = &scene.arena;
    let caster = scene.caster();
    let r = PERSON_RADIUS_M;
    (0..GOAL_TRIES).find_map(|_| {
        let g = Vec2::new(
            rng.uniform(r, a.width_m - r),
            rng.uniform(r, a.height_m - r),
        );
        let d = g.distance(from);
        if !scene.circle_free(g, r + 0.05) || d < 0.5 {
            return None;
        }
        let dir = (g - from).scale(1.0 / d);
        let side = Vec2::new(-dir.y, dir.x).scale(r);
        let clear = [-1.0, 0.0, 1.0]
            .iter()
            .all(|k| caster.ray(from + side.scale(*k), dir, &[]) > d);
        (clear && accept(g)).then_some(g)
    })
}

/// The people of the world.
#[derive(Debug, Clone)]
pub(crate) struct People {
    /// Each person.
    pub(crate) people: Vec<Person>,
    speed_mps: f64,
    patience_s: f64,
    rng: Rng,
}

impl People {
    /// Places `params.count` people at free random points clear of `robots` (grown by 0.3 m);
    /// `None` when one cannot be placed.
    pub(crate) fn new(
        params: &PeopleParams,
        scene: &Scene,
        robots: &[Rect],
        mut rng: Rng,
    ) -> Result<Self, usize> {
        let a = &scene.arena;
        let grown: Vec<Rect> = robots
            .iter()
            .map(|r| r.inflated(PERSONAL_SPACE_M))
            .collect();
        let mut people: Vec<Person> = Vec::with_capacity(params.count);
        for i in 0..params.count {
            let position = (0..10_000)
                .map(|_| {
                    Vec2::new(
                        rng.uniform(PERSON_RADIUS_M, a.width_m - PERSON_RADIUS_M),
                        rng.uniform(PERSON_RADIUS_M, a.height_m - PERSON_RADIUS_M),
                    )
                })
                .find(|p| person_free(*p, usize::MAX, scene, &grown, &people))
                .ok_or(i)?;
            let goal = pick_goal(position, scene, &mut rng, |_| true).unwrap_or(position);
            people.push(Person {
                position,
                goal,
                yaw_rad: (goal - position).angle(),
                walking: false,
                blocked_s: 0.0,
            });
        }
        Ok(Self {
            people,
            speed_mps: params.speed_mps,
            patience_s: params.patience_s,
            rng,
        })
    }

    /// The people as shapes for ray casts.
    pub(crate) fn shapes(&self, out: &mut Vec<Shape>) {
        out.extend(self.people.iter().map(|p| Shape::Circle {
            centre: p.position,
            radius_m: PERSON_RADIUS_M,
        }));
    }

    /// The walking speed in m/s.
    pub(crate) fn speed_mps(&self) -> f64 {
        self.speed_mps
    }

    /// One step of `dt_s`: each person in turn walks towards its goal unless that would touch
    /// the scene or another person, or come within [`PERSONAL_SPACE_M`] of a robot.
    pub(crate) fn step(&mut self, dt_s: f64, scene: &Scene, robots: [Rect; 2]) {
        let step_m = self.speed_mps * dt_s;
        let robots = robots.map(|r| r.inflated(PERSONAL_SPACE_M));
        for i in 0..self.people.len() {
            let p = self.people[i];
            let to_goal = p.goal - p.position;
            let d = to_goal.norm();
            if d <= step_m || p.blocked_s > self.patience_s {
                // A goal whose first 5 cm are free now, so that a person kept waiting turns
                // away from what holds it.
                let people = &self.people;
                let first_step_free = |g: Vec2| {
                    let dir = g - p.position;
                    let probe = p.position + dir.scale(0.05 / dir.norm());
                    person_free(probe, i, scene, &robots, people)
                };
                let goal = pick_goal(p.position, scene, &mut self.rng, first_step_free)
                    .unwrap_or(p.position);
                let person = &mut self.people[i];
                person.goal = goal;
                person.blocked_s = 0.0;
                person.walking = false;
                if goal != p.position {
                    person.yaw_rad = (goal - p.position).angle();
                }
                continue;
            }
            let next = p.position + to_goal.scale(step_m / d);
            let free = person_free(next, i, scene, &robots, &self.people);
            let person = &mut self.people[i];
            if free {
                person.position = next;
                person.walking = true;
                person.blocked_s = 0.0;
            } else {
                person.walking = false;
                person.blocked_s += dt_s;
            }
        }
    }
}
