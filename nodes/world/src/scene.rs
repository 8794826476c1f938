//! The static scene as plain data (arena, obstacles) and the sizes of the bodies, shared with
//! whoever draws or renders the world (`conventions.md`).

use serde::{Deserialize, Serialize};

use crate::geom::{ray_arena, Pose, Rect, Shape, Vec2};

/// Length of a Summit XL body along its own x axis, in m.
pub const BODY_LENGTH_M: f64 = 0.73;
/// Width of a Summit XL body along its own y axis, in m.
pub const BODY_WIDTH_M: f64 = 0.61;
/// Height of a Summit XL body, in m.
pub const BODY_HEIGHT_M: f64 = 0.39;
/// Radius of a walking person (a vertical cylinder), in m.
pub const PERSON_RADIUS_M: f64 = 0.25;
/// Height of a walking person, in m.
pub const PERSON_HEIGHT_M: f64 = 1.75;

/// The footprint rectangle of a Summit XL body at `pose` (its centre).
pub fn body_rect(pose: Pose) -> Rect {
    Rect {
        pose,
        half_x_m: BODY_LENGTH_M / 2.0,
        half_y_m: BODY_WIDTH_M / 2.0,
    }
}

/// A static obstacle, as listed in the config (`kind = "box"` or `kind = "cylinder"`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    /// An upright box.
    Box {
        /// Centre x in m.
        x_m: f64,
        /// Centre y in m.
        y_m: f64,
        /// Half size along the box's own x axis, in m.
        half_x_m: f64,
        /// Half size along the box's own y axis, in m.
        half_y_m: f64,
        /// Yaw of the box's x axis in rad (counter-clockwise from +x). Default 0.
        #[serde(default)]
        yaw_rad: f64,
        /// Height in m.
        height_m: f64,
    },
    /// An upright cylinder.
    Cylinder {
        /// Centre x in m.
        x_m: f64,
        /// Centre y in m.
        y_m: f64,
        /// Radius in m.
        radius_m: f64,
        /// Height in m.
        height_m: f64,
    },
}

impl Obstacle {
    /// The centre, in m.
    pub fn centre(&self) -> Vec2 {
        match *self {
            Self::Box { x_m, y_m, .. } | Self::Cylinder { x_m, y_m, .. } => Vec2::new(x_m, y_m),
        }
    }
    /// The box as a rectangle (`None` for a cylinder).
    pub fn rect(&self) -> Option<Rect> {
        match *self {
            Self::Box {
                x_m,
                y_m,
                half_x_m,
                half_y_m,
                yaw_rad,
                ..
            } => Some(Rect {
                pose: Pose::new(x_m, y_m, yaw_rad),
                half_x_m,
                half_y_m,
            }),
            Self::Cylinder { .. } => None,
        }
    }
    /// Whether the rectangle `r` overlaps this obstacle.
    pub fn overlaps_rect(&self, r: &Rect) -> bool {
        match self.rect() {
            Some(b) => r.overlaps_rect(&b),
            None => r.overlaps_circle(self.centre(), self.radius_m()),
        }
    }
    /// Whether a circle (centre, radius in m) overlaps this obstacle.
    pub fn overlaps_circle(&self, centre: Vec2, radius_m: f64) -> bool {
        match self.rect() {
            Some(b) => b.overlaps_circle(centre, radius_m),
            None => self.centre().distance(centre) < self.radius_m() + radius_m,
        }
    }
    /// The radius of a cylinder in m (0 for a box).
    fn radius_m(&self) -> f64 {
        match *self {
            Self::Cylinder { radius_m, .. } => radius_m,
            Self::Box { .. } => 0.0,
        }
    }
    /// The obstacle prepared for ray casts.
    pub fn shape(&self) -> Shape {
        match self.rect() {
            Some(b) => Shape::rect(&b),
            None => Shape::Circle {
                centre: self.centre(),
                radius_m: self.radius_m(),
            },
        }
    }
}

/// The arena: walls around `0..=width_m` x `0..=height_m`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Arena {
    /// Inner size along x, in m.
    pub width_m: f64,
    /// Inner size along y, in m.
    pub height_m: f64,
    /// Wall height, in m.
    pub wall_height_m: f64,
}

/// The static scene: the arena and its obstacles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// The walls.
    pub arena: Arena,
    /// The static obstacles, in config order.
    pub obstacles: Vec<Obstacle>,
}

/// What a body touched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Contact {
    /// An arena wall.
    Wall,
    /// The static obstacle of this index.
    Obstacle(usize),
    /// The walking person of this index.
    Person(usize),
    /// The other robot.
    Robot,
}

impl std::fmt::Display for Contact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Wall => f.write_str("a wall"),
            Self::Obstacle(i) => write!(f, "obstacles.{i}"),
            Self::Person(i) => write!(f, "person {i}"),
            Self::Robot => f.write_str("the other robot"),
        }
    }
}

impl Scene {
    /// What of the static scene the rectangle `r` touches (walls first), if anything.
    pub fn static_contact(&self, r: &Rect) -> Option<Contact> {
        if !r.inside_arena(self.arena.width_m, self.arena.height_m) {
            return Some(Contact::Wall);
        }
        self.obstacles
            .iter()
            .position(|o| o.overlaps_rect(r))
            .map(Contact::Obstacle)
    }

    /// Whether a circle (a person) is clear of walls and obstacles.
    pub fn circle_free(&self, centre: Vec2, radius_m: f64) -> bool {
        let a = &self.arena;
        centre.x > radius_m
            && centre.x < a.width_m - radius_m
            && centre.y > radius_m
            && centre.y < a.height_m - radius_m
            && !self
                .obstacles
                .iter()
                .any(|o| o.overlaps_circle(centre, radius_m))
    }

    /// The scene prepared for ray casts.
    pub fn caster(&self) -> Caster {
        Caster {
            width_m: self.arena.width_m,
            height_m: self.arena.height_m,
            statics: self.obstacles.iter().map(Obstacle::shape).collect(),
        }
    }
}

/// The walls and obstacles prepared for ray casts.
#[derive(Debug, Clone, PartialEq)]
pub struct Caster {
    width_m: f64,
    height_m: f64,
    statics: Vec<Shape>,
}

impl Caster {
    /// Distance along the ray (unit `dir`) from `origin` (inside the arena) to the nearest
    /// wall, obstacle or one of `dynamic`, in m.
    pub fn ray(&self, origin: Vec2, dir: Vec2, dynamic: &[Shape]) -> f64 {
        let walls = ray_arena(origin, dir, self.width_m, self.height_m);
        self.statics
            .iter()
            .chain(dynamic)
            .filter_map(|s| s.ray(origin, dir))
            .fold(walls, f64::min)
    }
}
