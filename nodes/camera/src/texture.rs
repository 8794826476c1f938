//! Procedural textures keyed by the seed: the striped lab floor, wall panels with windows, and
//! the albedos of obstacles, people's clothes and the prey robot. No asset files.
//!
//! Linear intensity is `albedo * shade * lamp` for lamp-lit surfaces (`lamp` is the
//! illumination times the flicker factor) and `WINDOW_RADIANCE * illumination` for windows.

use crate::rng::hash01;

/// Radiance of a window (daylight), relative to a white lamp-lit surface.
pub const WINDOW_RADIANCE: f32 = 3.0;
/// Fraction of a window's radiance the floor reflects (a glossy lab floor).
pub const FLOOR_REFLECTANCE: f32 = 0.12;
/// Albedo of the uniform ceiling.
pub const CEILING_ALBEDO: f32 = 0.7;
/// Albedo of the skirting board at the foot of the walls.
pub const SKIRTING_ALBEDO: f32 = 0.12;
/// Height of the skirting board, in metres.
pub const SKIRTING_HEIGHT_M: f32 = 0.1;
/// Width of one wall panel, in metres.
pub const PANEL_WIDTH_M: f32 = 1.2;
/// Window sill and top heights, in metres.
pub const WINDOW_Z_M: (f32, f32) = (0.9, 2.4);
/// Width of one window, in metres.
pub const WINDOW_WIDTH_M: f32 = 1.4;
/// Prey body albedo.
pub const PREY_BODY: f32 = 0.3;
/// Prey wheel albedo (darker).
pub const PREY_WHEEL: f32 = 0.05;
/// Prey side-marking albedo (bright).
pub const PREY_MARK: f32 = 0.95;
/// Prey top-plate albedo.
pub const PREY_TOP: f32 = 0.42;
/// Prey wheel radius and wheel-centre distance from the body centre along x, in metres.
pub const PREY_WHEEL_M: (f32, f32) = (0.125, 0.235);
/// Prey side marking: half length along the body and height band, in metres.
pub const PREY_MARK_M: (f32, f32, f32) = (0.13, 0.2, 0.33);
/// Heights of a person's trousers top and shirt top, in metres (the head above).
pub const PERSON_BANDS_M: (f32, f32) = (0.85, 1.5);
/// A person's skin albedo.
pub const SKIN_ALBEDO: f32 = 0.45;

/// A window on one wall: `s` from `s0` to `s1` metres along the wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Wall index (0 south `y = 0`, 1 east `x = width`, 2 north `y = depth`, 3 west `x = 0`).
    pub wall: u8,
    /// Start along the wall, in metres.
    pub s0: f32,
    /// End along the wall, in metres.
    pub s1: f32,
}

/// The seed-keyed texture parameters of a scene.
#[derive(Debug, Clone)]
pub struct Textures {
    seed: u64,
    /// Floor stripes: 1 / period (1/m), phase, dark and light albedo.
    pub floor_inv_period: f32,
    /// Phase of the floor stripes (periods).
    pub floor_phase: f32,
    /// Dark stripe albedo.
    pub floor_dark: f32,
    /// Light stripe albedo.
    pub floor_light: f32,
    /// 1 / period of the weaker cross stripes along y (1/m).
    pub cross_inv_period: f32,
    /// Phase of the cross stripes (periods).
    pub cross_phase: f32,
    /// The windows.
    pub windows: Vec<Window>,
}

impl Textures {
    /// Textures for an arena of `width` x `depth` metres, keyed by `seed`: windows on the north
    /// and east walls, about one per 3 m.
    pub fn new(seed: u64, width: f32, depth: f32) -> Self {
        let u = |a: u64, b: u64| hash01(seed, a, b);
        let mut windows = Vec::new();
        for (wall, len) in [(2u8, width), (1u8, depth)] {
            let n = (len / 3.0).floor().max(1.0) as u64;
            let spacing = len / n as f32;
            for i in 0..n {
                let centre = (i as f32 + 0.5) * spacing + (u(10 + u64::from(wall), i) - 0.5) * 0.6;
                let half = WINDOW_WIDTH_M / 2.0;
                let (s0, s1) = ((centre - half).max(0.1), (centre + half).min(len - 0.1));
                if s1 > s0 {
                    windows.push(Window { wall, s0, s1 });
                }
            }
        }
        Self {
            seed,
            floor_inv_period: 1.0 / (0.5 + 0.4 * u(1, 0)),
            floor_phase: u(2, 0),
            floor_dark: 0.18 + 0.08 * u(3, 0),
            floor_light: 0.45 + 0.15 * u(4, 0),
            cross_inv_period: 1.0 / (0.5 + 0.7 * u(5, 0)),
            cross_phase: u(6, 0),
            windows,
        }
    }

    /// Albedo of the wall panel at `s` metres along wall `wall` (darker at the panel seams).
    pub fn wall_albedo(&self, wall: u8, s: f32) -> f32 {
        let panel = (s / PANEL_WIDTH_M).max(0.0);
        let index = panel as u64;
        let seam = (panel - index as f32) < 0.02;
        let base = 0.45 + 0.2 * hash01(self.seed, 100 + u64::from(wall), index);
        if seam {
            base * 0.6
        } else {
            base
        }
    }

    /// The window at `s` metres along wall `wall`, if there is one.
    pub fn window_at(&self, wall: u8, s: f32) -> Option<&Window> {
        self.windows
            .iter()
            .find(|w| w.wall == wall && s >= w.s0 && s <= w.s1)
    }

    /// Side and top albedo of box obstacle `index`.
    pub fn box_albedo(&self, index: usize) -> (f32, f32) {
        let a = 0.2 + 0.5 * hash01(self.seed, 200, index as u64);
        (a, (a * 1.15).min(1.0))
    }

    /// Albedo of cylinder obstacle `index`.
    pub fn cylinder_albedo(&self, index: usize) -> f32 {
        0.25 + 0.5 * hash01(self.seed, 300, index as u64)
    }

    /// Trousers and shirt albedo of person `index`.
    pub fn clothes(&self, index: usize) -> (f32, f32) {
        (
            0.05 + 0.25 * hash01(self.seed, 400, index as u64),
            0.1 + 0.8 * hash01(self.seed, 401, index as u64),
        )
    }
}

/// A triangle wave of `a` periods smoothed into stripes: `0.5 +- 0.5 * fade`, edges `gain`
/// sharp; `|a| < 2^22`. Rounds with the `1.5 * 2^23` trick instead of `floor` or an integer
/// cast (both scalar on baseline x86-64), so the loop vectorises.
#[inline(always)]
pub fn stripe(a: f32, gain: f32, fade: f32) -> f32 {
    const ROUND: f32 = 12_582_912.0;
    let d = a - ((a + ROUND) - ROUND);
    let tri = 1.0 - 2.0 * d.abs();
    0.5 + ((tri - 0.5) * gain).clamp(-0.5, 0.5) * fade
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn textures_follow_the_seed() {
        let a = Textures::new(1, 9.5, 6.7);
        let b = Textures::new(1, 9.5, 6.7);
        let c = Textures::new(2, 9.5, 6.7);
        assert_eq!(a.windows, b.windows);
        assert_eq!(a.floor_phase, b.floor_phase);
        assert_ne!(a.floor_phase, c.floor_phase);
        assert!(a.windows.len() >= 4);
        assert!(a.windows.iter().all(|w| w.s0 < w.s1));
    }

    #[test]
    fn stripes_are_light_and_dark_and_fade_to_grey() {
        assert_eq!(stripe(0.0, 50.0, 1.0), 1.0);
        assert_eq!(stripe(0.5, 50.0, 1.0), 0.0);
        assert_eq!(stripe(0.5, 50.0, 0.0), 0.5);
        assert_eq!(stripe(-3.0, 50.0, 1.0), 1.0);
        assert_eq!(stripe(7.25, 1.0, 1.0), 0.5);
    }
}
