//! The plain-data scene the camera renders: the arena, obstacles, people, the prey and the
//! camera's pose (world frame: metres, z up, yaw in radians counter-clockwise from +x).

use serde::{Deserialize, Serialize};

/// The room: inner walls span `x in [0, width]`, `y in [0, depth]`; a uniform ceiling at the
/// walls' top.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Arena {
    /// Extent along x, in metres. PRED18: 9.5.
    pub width: f64,
    /// Extent along y, in metres. PRED18: 6.7.
    pub depth: f64,
    /// Wall height (and ceiling height), in metres: 3.0.
    pub wall_height: f64,
}

impl Default for Arena {
    /// PRED18's 9.5 x 6.7 m room with 3 m walls.
    fn default() -> Self {
        Self {
            width: 9.5,
            depth: 6.7,
            wall_height: 3.0,
        }
    }
}

/// A static box obstacle standing on the floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoxObstacle {
    /// Centre x, in metres.
    pub x: f64,
    /// Centre y, in metres.
    pub y: f64,
    /// Half size along the box's own x axis, in metres.
    pub half_x: f64,
    /// Half size along the box's own y axis, in metres.
    pub half_y: f64,
    /// Orientation of the box's x axis, in radians.
    pub yaw: f64,
    /// Height, in metres.
    pub height: f64,
}

/// A vertical cylinder standing on the floor (a static obstacle or a person).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cylinder {
    /// Centre x, in metres.
    pub x: f64,
    /// Centre y, in metres.
    pub y: f64,
    /// Radius, in metres.
    pub radius: f64,
    /// Height, in metres.
    pub height: f64,
}

impl Cylinder {
    /// A person at `(x, y)` metres: radius 0.25 m, 1.75 m tall.
    pub fn person(x: f64, y: f64) -> Self {
        Self {
            x,
            y,
            radius: 0.25,
            height: 1.75,
        }
    }
}

/// A pose on the floor.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BodyPose {
    /// Footprint centre x, in metres.
    pub x: f64,
    /// Footprint centre y, in metres.
    pub y: f64,
    /// Heading (body x axis), in radians counter-clockwise from +x.
    pub yaw: f64,
}

/// A robot body's size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BodyDims {
    /// Along the body's x axis, in metres.
    pub length: f64,
    /// Along the body's y axis, in metres.
    pub width: f64,
    /// Height, in metres.
    pub height: f64,
}

impl Default for BodyDims {
    /// A Summit XL: 0.73 x 0.61 x 0.39 m.
    fn default() -> Self {
        Self {
            length: 0.73,
            width: 0.61,
            height: 0.39,
        }
    }
}

/// The camera's optical centre and heading (no roll, no pitch).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraPose {
    /// x, in metres.
    pub x: f64,
    /// y, in metres.
    pub y: f64,
    /// Heading of the optical axis, in radians counter-clockwise from +x.
    pub yaw: f64,
    /// Height above the floor, in metres.
    pub height: f64,
}

impl Default for CameraPose {
    /// At the arena's south-west quarter, looking along +x, 0.45 m high.
    fn default() -> Self {
        Self {
            x: 1.0,
            y: 3.35,
            yaw: 0.0,
            height: 0.45,
        }
    }
}

/// Everything the camera sees at one instant.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// The room.
    pub arena: Arena,
    /// Static boxes; the index keys each one's texture.
    pub boxes: Vec<BoxObstacle>,
    /// Static cylinders; the index keys each one's texture.
    pub cylinders: Vec<Cylinder>,
    /// People (cylinders in clothes); the index keys each one's clothes.
    pub people: Vec<Cylinder>,
    /// The prey robot's pose, if there is one.
    pub prey: Option<BodyPose>,
    /// The prey robot's size.
    pub prey_dims: BodyDims,
    /// Where the camera is.
    pub camera: CameraPose,
}

impl Scene {
    /// A demo scene: PRED18's room with two boxes, a low cylinder, a person, and the prey 2.5 m
    /// ahead of the default camera, a little to the left (the benches' and examples' scene).
    pub fn demo() -> Self {
        Self {
            boxes: vec![
                BoxObstacle {
                    x: 6.0,
                    y: 5.0,
                    half_x: 0.4,
                    half_y: 0.3,
                    yaw: 0.3,
                    height: 0.8,
                },
                BoxObstacle {
                    x: 7.5,
                    y: 1.5,
                    half_x: 0.6,
                    half_y: 0.25,
                    yaw: -0.2,
                    height: 1.2,
                },
            ],
            cylinders: vec![Cylinder {
                x: 5.0,
                y: 1.6,
                radius: 0.2,
                height: 0.3,
            }],
            people: vec![Cylinder::person(6.5, 3.0)],
            prey: Some(BodyPose {
                x: 3.5,
                y: 3.8,
                yaw: 0.6,
            }),
            ..Self::default()
        }
    }
}
