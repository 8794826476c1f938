//! Plane geometry: points, poses, oriented rectangles, circles, their overlap tests and ray
//! casts. Metres and radians throughout; world frame as `conventions.md` (x in `0..=9.5`,
//! y in `0..=6.7` for the default arena, yaw counter-clockwise from +x).

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A point or vector in the plane, in metres.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vec2 {
    /// x in m.
    pub x: f64,
    /// y in m.
    pub y: f64,
}

impl Vec2 {
    /// The point `(x, y)`.
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    /// The unit vector at `angle_rad` from +x.
    pub fn from_angle(angle_rad: f64) -> Self {
        let (s, c) = angle_rad.sin_cos();
        Self::new(c, s)
    }
    /// Scaled by `k`.
    pub fn scale(self, k: f64) -> Self {
        Self::new(self.x * k, self.y * k)
    }
    /// Dot product.
    pub fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// Length in m.
    pub fn norm(self) -> f64 {
        self.x.hypot(self.y)
    }
    /// Distance to `o` in m.
    pub fn distance(self, o: Self) -> f64 {
        (self - o).norm()
    }
    /// Rotated counter-clockwise by `angle_rad`.
    pub fn rotate(self, angle_rad: f64) -> Self {
        let (s, c) = angle_rad.sin_cos();
        Self::new(c * self.x - s * self.y, s * self.x + c * self.y)
    }
    /// Angle from +x in radians, `(-pi, pi]`.
    pub fn angle(self) -> f64 {
        self.y.atan2(self.x)
    }
}

impl std::ops::Add for Vec2 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y)
    }
}

impl std::ops::Sub for Vec2 {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y)
    }
}

/// `angle_rad` wrapped to `(-pi, pi]`.
pub fn wrap_angle(angle_rad: f64) -> f64 {
    let mut a = angle_rad % (2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

/// A pose in the plane: position in m, yaw in radians (counter-clockwise from +x, `(-pi, pi]`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// x in m.
    pub x_m: f64,
    /// y in m.
    pub y_m: f64,
    /// Yaw in rad.
    pub yaw_rad: f64,
}

impl Pose {
    /// The pose `(x_m, y_m, yaw_rad)`, yaw wrapped.
    pub fn new(x_m: f64, y_m: f64, yaw_rad: f64) -> Self {
        Self {
            x_m,
            y_m,
            yaw_rad: wrap_angle(yaw_rad),
        }
    }
    /// The position.
    pub fn position(&self) -> Vec2 {
        Vec2::new(self.x_m, self.y_m)
    }
    /// A point given in this pose's body frame (x forward, y left), in the world frame.
    pub fn to_world(&self, body: Vec2) -> Vec2 {
        self.position() + body.rotate(self.yaw_rad)
    }
    /// A world point in this pose's body frame.
    pub fn to_body(&self, world: Vec2) -> Vec2 {
        (world - self.position()).rotate(-self.yaw_rad)
    }
}

/// An oriented rectangle: centre, half sizes along its own axes (m), yaw (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Centre and orientation.
    pub pose: Pose,
    /// Half size along the rectangle's own x axis, in m.
    pub half_x_m: f64,
    /// Half size along its own y axis, in m.
    pub half_y_m: f64,
}

impl Rect {
    /// The four corners in the world frame, counter-clockwise.
    pub fn corners(&self) -> [Vec2; 4] {
        let (hx, hy) = (self.half_x_m, self.half_y_m);
        [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]
            .map(|(x, y)| self.pose.to_world(Vec2::new(x, y)))
    }

    /// The same rectangle grown by `margin_m` on every side.
    pub fn inflated(&self, margin_m: f64) -> Self {
        Self {
            half_x_m: self.half_x_m + margin_m,
            half_y_m: self.half_y_m + margin_m,
            ..*self
        }
    }

    /// Whether the rectangle lies inside the axis-aligned box `0..=width_m` x `0..=height_m`.
    pub fn inside_arena(&self, width_m: f64, height_m: f64) -> bool {
        self.corners()
            .iter()
            .all(|c| c.x > 0.0 && c.x < width_m && c.y > 0.0 && c.y < height_m)
    }

    /// Whether two rectangles overlap (separating axis test on the four edge normals);
    /// touching edges do not count.
    pub fn overlaps_rect(&self, other: &Rect) -> bool {
        let a = self.corners();
        let b = other.corners();
        for axis_angle in [
            self.pose.yaw_rad,
            self.pose.yaw_rad + PI / 2.0,
            other.pose.yaw_rad,
            other.pose.yaw_rad + PI / 2.0,
        ] {
            let axis = Vec2::from_angle(axis_angle);
            let (amin, amax) = project(&a, axis);
            let (bmin, bmax) = project(&b, axis);
            if amax <= bmin || bmax <= amin {
                return false;
            }
        }
        true
    }

    /// Whether the rectangle and a circle (centre, radius in m) overlap.
    pub fn overlaps_circle(&self, centre: Vec2, radius_m: f64) -> bool {
        let local = self.pose.to_body(centre);
        let dx = local.x.abs() - self.half_x_m;
        let dy = local.y.abs() - self.half_y_m;
        let (ox, oy) = (dx.max(0.0), dy.max(0.0));
        ox * ox + oy * oy < radius_m * radius_m
    }

    /// Distance along the ray from `origin` in direction `dir` (a unit vector) to the
    /// rectangle's boundary, in m, as [`Shape::ray`].
    pub fn ray(&self, origin: Vec2, dir: Vec2) -> Option<f64> {
        Shape::rect(self).ray(origin, dir)
    }
}

/// A shape prepared for many ray casts (the rectangle's rotation computed once).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// An oriented rectangle.
    Rect {
        /// Centre.
        centre: Vec2,
        /// Cosine of its yaw.
        cos: f64,
        /// Sine of its yaw.
        sin: f64,
        /// Half size along its x axis, in m.
        half_x_m: f64,
        /// Half size along its y axis, in m.
        half_y_m: f64,
    },
    /// A circle.
    Circle {
        /// Centre.
        centre: Vec2,
        /// Radius in m.
        radius_m: f64,
    },
}

impl Shape {
    /// The rectangle `r`, prepared.
    pub fn rect(r: &Rect) -> Self {
        let (sin, cos) = r.pose.yaw_rad.sin_cos();
        Self::Rect {
            centre: r.pose.position(),
            cos,
            sin,
            half_x_m: r.half_x_m,
            half_y_m: r.half_y_m,
        }
    }

    /// Distance along the ray from `origin` in direction `dir` (a unit vector) to the shape,
    /// in m, `None` when the ray misses (slab method for a rectangle, in its own frame); from
    /// inside, `Some(0.0)` when the ray heads towards the centre, `None` when it heads out
    /// (so that a body already too close can still move away).
    pub fn ray(&self, origin: Vec2, dir: Vec2) -> Option<f64> {
        match *self {
            Self::Circle { centre, radius_m } => ray_circle(origin, dir, centre, radius_m),
            Self::Rect {
                centre,
                cos,
                sin,
                half_x_m,
                half_y_m,
            } => {
                let w = origin - centre;
                let o = Vec2::new(cos * w.x + sin * w.y, -sin * w.x + cos * w.y);
                let d = Vec2::new(cos * dir.x + sin * dir.y, -sin * dir.x + cos * dir.y);
                let mut t_near = f64::NEG_INFINITY;
                let mut t_far = f64::INFINITY;
                for (o, d, h) in [(o.x, d.x, half_x_m), (o.y, d.y, half_y_m)] {
                    if d.abs() < 1e-15 {
                        if o.abs() > h {
                            return None;
                        }
                    } else {
                        let inv = 1.0 / d;
                        let t1 = (-h - o) * inv;
                        let t2 = (h - o) * inv;
                        let (lo, hi) = if t1 < t2 { (t1, t2) } else { (t2, t1) };
                        t_near = t_near.max(lo);
                        t_far = t_far.min(hi);
                    }
                }
                if t_near > t_far || t_far < 0.0 {
                    None
                } else if t_near >= 0.0 {
                    Some(t_near)
                } else {
                    // From inside: blocked when heading towards the centre, free heading out.
                    ((centre - origin).dot(dir) >= 0.0).then_some(0.0)
                }
            }
        }
    }
}

fn project(points: &[Vec2; 4], axis: Vec2) -> (f64, f64) {
    points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            let v = p.dot(axis);
            (lo.min(v), hi.max(v))
        })
}

/// Distance along the ray from `origin` in direction `dir` (a unit vector) to a circle, in m:
/// `None` when the ray misses; from inside, `Some(0.0)` when the ray heads towards the centre
/// (or across it) and `None` when it heads out.
pub fn ray_circle(origin: Vec2, dir: Vec2, centre: Vec2, radius_m: f64) -> Option<f64> {
    let oc = origin - centre;
    let b = oc.dot(dir);
    let c = oc.dot(oc) - radius_m * radius_m;
    if c <= 0.0 {
        return (b <= 0.0).then_some(0.0);
    }
    let disc = b * b - c;
    if disc < 0.0 || b > 0.0 {
        return None;
    }
    Some(-b - disc.sqrt())
}

/// Distance along the ray from `origin` (inside the box `0..=width_m` x `0..=height_m`) in
/// direction `dir` (a unit vector) to the box's walls, in m.
/// From outside, a wall that the ray moves further beyond gives 0, one it moves back across
/// is not in the way.
pub fn ray_arena(origin: Vec2, dir: Vec2, width_m: f64, height_m: f64) -> f64 {
    let tx = if dir.x > 1e-15 {
        (width_m - origin.x) / dir.x
    } else if dir.x < -1e-15 {
        -origin.x / dir.x
    } else {
        f64::INFINITY
    };
    let ty = if dir.y > 1e-15 {
        (height_m - origin.y) / dir.y
    } else if dir.y < -1e-15 {
        -origin.y / dir.y
    } else {
        f64::INFINITY
    };
    tx.min(ty).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_wrap_into_minus_pi_exclusive_to_pi_inclusive() {
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(-5.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn rotated_rectangles_overlap_only_when_no_axis_separates_them() {
        let a = Rect {
            pose: Pose::new(0.0, 0.0, 0.0),
            half_x_m: 1.0,
            half_y_m: 0.5,
        };
        let mut b = Rect {
            pose: Pose::new(2.2, 0.0, PI / 4.0),
            half_x_m: 1.0,
            half_y_m: 0.1,
        };
        // b's corner reaches to 2.2 - (cos45 + 0.1 sin45) = 1.422: clear of a (x <= 1).
        assert!(!a.overlaps_rect(&b));
        // At 1.7 its axis-aligned bounds reach into a (to x = 0.92) but it passes below a's
        // corner (1, -0.5): the separating axis is b's own.
        b.pose.x_m = 1.7;
        assert!(!a.overlaps_rect(&b));
        b.pose.x_m = 1.3; // its axis crosses x = 1 at y = -0.3, inside a
        assert!(a.overlaps_rect(&b));
        assert!(b.overlaps_rect(&a));
    }

    #[test]
    fn a_ray_meets_a_rotated_box_at_its_near_face() {
        let r = Rect {
            pose: Pose::new(5.0, 0.0, PI / 2.0),
            half_x_m: 2.0,
            half_y_m: 0.5,
        };
        let t = r.ray(Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0));
        assert!((t.expect("hit") - 4.5).abs() < 1e-12);
        assert_eq!(r.ray(Vec2::new(0.0, 3.0), Vec2::new(1.0, 0.0)), None);
        assert_eq!(r.ray(Vec2::new(0.0, 0.0), Vec2::new(-1.0, 0.0)), None);
        assert_eq!(r.ray(Vec2::new(5.0, 0.0), Vec2::new(-1.0, 0.0)), Some(0.0));
    }

    #[test]
    fn a_ray_meets_a_circle_at_centre_distance_minus_radius() {
        let t = ray_circle(
            Vec2::new(0.0, 0.0),
            Vec2::new(0.0, 1.0),
            Vec2::new(0.0, 3.0),
            0.5,
        );
        assert!((t.expect("hit") - 2.5).abs() < 1e-12);
        assert_eq!(
            ray_circle(
                Vec2::new(0.0, 0.0),
                Vec2::new(0.0, -1.0),
                Vec2::new(0.0, 3.0),
                0.5
            ),
            None
        );
    }
}
