//! The renderer: a column-by-column ray cast in the floor plane (walls, boxes, cylinders,
//! people, the prey's body), then, per column, the rows each surface covers painted far to near,
//! with the analytic floor and ceiling behind them. The end pixels of each painted span take
//! the new surface in proportion to their coverage (vertical anti-aliasing); surface classes
//! (`ids`) stay centre-sampled.
//!
//! Pinhole camera, no roll or pitch: column `x` looks along `fwd + right * u(x)` with
//! `u(x) = (x + 0.5 - 120) / f`, row `y` (0 at the bottom) at slope `k(y) = (y + 0.5 - 90) / f`.
//! A ray parameter `t` along `fwd + right * u` is the forward depth, so the point seen at row
//! `y` on a surface at depth `t` has height `h + k(y) * t`. Images are stored column-major
//! (`x * HEIGHT + y`) inside the crate: a column is painted contiguously.

use crate::params::{HEIGHT, PIXELS, WIDTH};
use crate::scene::Scene;
use crate::texture::{self as tex, stripe, Textures};

/// Surface class of a pixel, for the ground truth.
pub const ID_BACKGROUND: u8 = 0;
/// The pixel shows the prey.
pub const ID_PREY: u8 = 1;
/// The pixel shows an obstacle or a person.
pub const ID_OBSTACLE: u8 = 2;

/// Smallest depth a surface is drawn at, in metres (a camera inside a body skips it).
const NEAR_M: f32 = 0.02;
/// Light direction in the plane (unit), for the shading of vertical faces.
const LIGHT: (f32, f32) = (0.6, 0.8);

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Box(usize),
    Cylinder(usize),
    Person(usize),
    Prey,
}

/// A body's footprint.
#[derive(Debug, Clone, Copy)]
enum Shape {
    /// An oriented rectangle: half sizes, `(cos, sin)` of its yaw.
    Rect { half: (f32, f32), cs: (f32, f32) },
    /// A circle.
    Circle { radius: f32 },
}

/// A body standing on the floor, ready for the ray cast.
#[derive(Debug, Clone, Copy)]
struct Body {
    kind: Kind,
    centre: (f32, f32),
    shape: Shape,
    height: f32,
}

/// One ray's passage through one body.
#[derive(Debug, Clone, Copy)]
struct Hit {
    t_in: f32,
    t_out: f32,
    height: f32,
    kind: Kind,
    /// Prey only: 0 front, 1 back, 2 left, 3 right.
    face: u8,
    /// Prey only: coordinate along the face, metres from the face's centre.
    s: f32,
    /// Shading of the face seen (dimensionless).
    shade: f32,
}

/// The camera's renderer and its last image.
#[derive(Debug, Clone)]
pub struct Renderer {
    focal: f32,
    col_u: Vec<f32>,
    row_k: Vec<f32>,
    floor_t: Vec<f32>,
    floor_gain: Vec<f32>,
    floor_fade: Vec<f32>,
    textures: Textures,
    texture_key: (u64, u32, u32),
    bodies: Vec<Body>,
    hits: Vec<Hit>,
    subcolumns: usize,
    /// Paint target: `WIDTH * subcolumns` columns of linear intensity, column-major.
    sub: Vec<f32>,
    /// Linear intensity (the mean of each pixel's sub-columns), column-major.
    pub image: Vec<f32>,
    /// Surface class per sub-column pixel (`ID_*`), column-major: `(x * subcolumns + j) *
    /// HEIGHT + y` for sub-column `j` of column `x`.
    pub ids: Vec<u8>,
}

/// Rows `y` whose slope `k(y)` lies in `k_lo..=k_hi`, as `start..end` clamped to the image.
/// (Clamped first, so the integer casts are floors of non-negative values: no libm call.)
#[inline]
fn rows(focal: f32, k_lo: f32, k_hi: f32) -> (usize, usize) {
    if k_lo.is_nan() || k_hi.is_nan() || k_lo > k_hi {
        return (0, 0); // empty, or NaN
    }
    let c = HEIGHT as f32 / 2.0 - 0.5;
    let h = HEIGHT as f32;
    let lo = (c + focal * k_lo).clamp(0.0, h);
    let lo = lo as usize + usize::from((lo as usize as f32) < lo); // ceil
    let hi = (c + focal * k_hi + 1.0).clamp(0.0, h) as usize; // floor(x) + 1
    if hi > lo {
        (lo, hi)
    } else {
        (0, 0)
    }
}

/// Rows showing heights `z_lo..=z_hi` metres of a vertical surface at depth `t`, camera at `h`.
#[inline]
fn rows_z(focal: f32, h: f32, t: f32, z_lo: f32, z_hi: f32) -> (usize, usize) {
    rows(focal, (z_lo - h) / t, (z_hi - h) / t)
}

/// Continuous row coordinate of slope `k`: pixel `y` spans `y..y + 1`, its centre `y + 0.5`.
#[inline]
fn row_at(focal: f32, k: f32) -> f32 {
    HEIGHT as f32 / 2.0 + focal * k
}

/// A partly covered end pixel of a span: its row, the span's coverage of it, its value
/// before the span was painted.
type End = Option<(usize, f32, f32)>;

/// The partly covered end pixels (bottom, top) of the span `lo..hi` (row coordinates) in
/// `buf` (one column), with their values before painting: vertical anti-aliasing, so an edge
/// moving across a pixel changes it in proportion to the area it sweeps.
fn save_ends(buf: &[f32], lo: f32, hi: f32) -> [End; 2] {
    let h = HEIGHT as f32;
    if lo.is_nan() || hi.is_nan() || hi <= lo || hi <= 0.0 || lo >= h {
        return [None, None];
    }
    let bottom = (lo > 0.0).then(|| {
        let y = lo as usize; // floor: lo > 0
        (y, hi.min(y as f32 + 1.0) - lo)
    });
    let top = (hi < h).then(|| {
        let y = hi as usize; // floor: hi > 0
        (y, hi - lo.max(y as f32))
    });
    let top = top.filter(|&(y, cov)| cov > 0.0 && bottom.is_none_or(|(b, _)| b != y));
    let with_old = |e: Option<(usize, f32)>| {
        e.filter(|&(_, cov)| cov > 0.0 && cov < 1.0)
            .map(|(y, cov)| (y, cov, buf[y]))
    };
    [with_old(bottom), with_old(top)]
}

/// After a span was painted on rows `a..b` by centre sampling, mixes each partly covered end
/// pixel: `old + coverage * (surface - old)`, the surface's value taken from the pixel itself
/// or, when its centre was outside, from the painted neighbour (a span thinner than a pixel's
/// centre spacing stays as centre sampling left it).
fn blend_ends(buf: &mut [f32], ends: [End; 2], (a, b): (usize, usize)) {
    let painted = |y: usize| (a..b).contains(&y);
    for (i, (y, cov, old)) in ends
        .into_iter()
        .enumerate()
        .filter_map(|(i, e)| e.map(|e| (i, e)))
    {
        let neighbour = if i == 0 { y + 1 } else { y.wrapping_sub(1) };
        let surface = if painted(y) {
            buf[y]
        } else if painted(neighbour) {
            buf[neighbour]
        } else {
            continue;
        };
        buf[y] = old + cov * (surface - old);
    }
}

/// Intersection of the ray `o + t d` with an oriented rectangle (centre `c`, half sizes,
/// `cos/sin` of its yaw): `(t_in, t_out, face, s)` with face 0 `+x`, 1 `-x`, 2 `+y`, 3 `-y`
/// and `s` along the face from its centre.
fn hit_rect(
    o: (f32, f32),
    d: (f32, f32),
    c: (f32, f32),
    half: (f32, f32),
    cs: (f32, f32),
) -> Option<(f32, f32, u8, f32)> {
    let (rx, ry) = (o.0 - c.0, o.1 - c.1);
    let (ox, oy) = (cs.0 * rx + cs.1 * ry, -cs.1 * rx + cs.0 * ry);
    let (dx, dy) = (cs.0 * d.0 + cs.1 * d.1, -cs.1 * d.0 + cs.0 * d.1);
    let (ix, iy) = (1.0 / dx, 1.0 / dy);
    let (tx1, tx2) = ((-half.0 - ox) * ix, (half.0 - ox) * ix);
    let (ty1, ty2) = ((-half.1 - oy) * iy, (half.1 - oy) * iy);
    let (txn, txf) = (tx1.min(tx2), tx1.max(tx2));
    let (tyn, tyf) = (ty1.min(ty2), ty1.max(ty2));
    let t_in = txn.max(tyn);
    let t_out = txf.min(tyf);
    if !(t_out > t_in && t_in > NEAR_M) {
        return None;
    }
    if txn >= tyn {
        let face = if dx > 0.0 { 1 } else { 0 };
        Some((t_in, t_out, face, oy + t_in * dy))
    } else {
        let face = if dy > 0.0 { 3 } else { 2 };
        Some((t_in, t_out, face, ox + t_in * dx))
    }
}

/// Intersection of the ray with a vertical cylinder: `(t_in, t_out, shade)`.
fn hit_circle(o: (f32, f32), d: (f32, f32), c: (f32, f32), r: f32) -> Option<(f32, f32, f32)> {
    let (px, py) = (o.0 - c.0, o.1 - c.1);
    let a = d.0 * d.0 + d.1 * d.1;
    let b = px * d.0 + py * d.1;
    let q = px * px + py * py - r * r;
    let disc = b * b - a * q;
    if disc <= 0.0 {
        return None;
    }
    let root = disc.sqrt();
    let (t_in, t_out) = ((-b - root) / a, (-b + root) / a);
    if t_in <= NEAR_M {
        return None;
    }
    let (nx, ny) = ((px + t_in * d.0) / r, (py + t_in * d.1) / r);
    let inv = 1.0 / a.sqrt();
    let facing = -(nx * d.0 + ny * d.1) * inv;
    let lit = (nx * LIGHT.0 + ny * LIGHT.1).max(0.0);
    Some((t_in, t_out, 0.45 + 0.35 * facing + 0.2 * lit))
}

/// Per-column constants of the floor shader.
struct FloorK {
    o: (f32, f32),
    dir: (f32, f32),
    inv_period: f32,
    phase: f32,
    cross_inv_period: f32,
    cross_phase: f32,
    dark: f32,
    span: f32,
}

/// The floor of one column: stripes along x, weaker cross stripes along y, per-row depth and
/// anti-aliasing. Branch-free, so it vectorises.
#[inline(always)]
fn floor_span(k: &FloorK, out: &mut [f32], (ft, fg, ff): (&[f32], &[f32], &[f32])) {
    for (((px, &t), &g), &f) in out.iter_mut().zip(ft).zip(fg).zip(ff) {
        let wx = k.o.0 + t * k.dir.0;
        let wy = k.o.1 + t * k.dir.1;
        let v = stripe(wx * k.inv_period + k.phase, g, f);
        let c = stripe(wy * k.cross_inv_period + k.cross_phase, g, f);
        *px = (k.dark + k.span * v) * (0.85 + 0.15 * c);
    }
}

/// [`floor_span`] compiled for AVX2 (same operations, so the same bits: no FMA contraction).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn floor_span_avx2(k: &FloorK, out: &mut [f32], rows: (&[f32], &[f32], &[f32])) {
    floor_span(k, out, rows);
}

/// Shading of a vertical face with outward normal `n`.
fn face_shade(n: (f32, f32)) -> f32 {
    0.75 + 0.25 * (n.0 * LIGHT.0 + n.1 * LIGHT.1)
}

impl Renderer {
    /// A renderer for a focal length of `focal_px` pixels, textures keyed by `seed`, each pixel
    /// sampling its centre.
    pub fn new(focal_px: f64, seed: u64) -> Self {
        Self::with_subcolumns(focal_px, seed, 1)
    }

    /// As [`Renderer::new`], with `subcolumns` rays per pixel column (at `(j + 0.5) /
    /// subcolumns` across the pixel, averaged: horizontal anti-aliasing of vertical edges);
    /// at least 1.
    pub fn with_subcolumns(focal_px: f64, seed: u64, subcolumns: usize) -> Self {
        let focal = focal_px as f32;
        let s = subcolumns.max(1);
        let col_u = (0..WIDTH * s)
            .map(|i| {
                let x = (i / s) as f32 + ((i % s) as f32 + 0.5) / s as f32;
                (x - WIDTH as f32 / 2.0) / focal
            })
            .collect();
        let row_k = (0..HEIGHT)
            .map(|y| (y as f32 + 0.5 - HEIGHT as f32 / 2.0) / focal)
            .collect();
        Self {
            focal,
            col_u,
            row_k,
            floor_t: vec![0.0; HEIGHT],
            floor_gain: vec![1.0; HEIGHT],
            floor_fade: vec![0.0; HEIGHT],
            textures: Textures::new(seed, 9.5, 6.7),
            texture_key: (seed, 9.5f32.to_bits(), 6.7f32.to_bits()),
            bodies: Vec::with_capacity(16),
            hits: Vec::with_capacity(16),
            subcolumns: s,
            sub: vec![0.0; PIXELS * s],
            image: vec![0.0; PIXELS],
            ids: vec![ID_BACKGROUND; PIXELS * s],
        }
    }

    /// Rays per pixel column.
    pub fn subcolumns(&self) -> usize {
        self.subcolumns
    }

    /// Renders `scene` into [`Renderer::image`] and [`Renderer::ids`]; `lamp` multiplies the
    /// lamp-lit surfaces, `daylight` the windows.
    pub fn render(&mut self, scene: &Scene, lamp: f32, daylight: f32) {
        let (w, d) = (scene.arena.width as f32, scene.arena.depth as f32);
        let key = (self.texture_key.0, w.to_bits(), d.to_bits());
        if key != self.texture_key {
            self.textures = Textures::new(key.0, w, d);
            self.texture_key = key;
        }
        let h = scene.camera.height as f32;
        self.prepare_floor(scene.arena.depth.max(scene.arena.width) as f32, h);
        let (sn, cs) = scene.camera.yaw.sin_cos();
        let (sn, cs) = (sn as f32, cs as f32);
        let o = (scene.camera.x as f32, scene.camera.y as f32);
        self.prepare_bodies(scene);
        for x in 0..WIDTH * self.subcolumns {
            let u = self.col_u[x];
            let dir = (cs + sn * u, sn - cs * u);
            self.paint_column(scene, x, o, dir, h, lamp, daylight);
        }
        let s = self.subcolumns;
        if s == 1 {
            // Every pixel is painted each render, so the buffers can trade places.
            std::mem::swap(&mut self.sub, &mut self.image);
        } else {
            let inv = 1.0 / s as f32;
            for (x, out) in self.image.chunks_exact_mut(HEIGHT).enumerate() {
                let first = &self.sub[x * s * HEIGHT..(x * s + 1) * HEIGHT];
                out.copy_from_slice(first);
                for j in 1..s {
                    let next = &self.sub[(x * s + j) * HEIGHT..(x * s + j + 1) * HEIGHT];
                    for (o, &v) in out.iter_mut().zip(next) {
                        *o += v;
                    }
                }
                for o in out.iter_mut() {
                    *o *= inv;
                }
            }
        }
    }

    /// Per-row floor depth and stripe anti-aliasing for a camera at `h` metres.
    fn prepare_floor(&mut self, max_depth: f32, h: f32) {
        let period = 1.0 / self.textures.floor_inv_period;
        for y in 0..HEIGHT {
            let k = self.row_k[y];
            let t = if k < 0.0 { h / -k } else { f32::INFINITY };
            let t = t.min(4.0 * max_depth.max(1.0));
            // Pixel footprint on the floor: lateral t/f, radial t^2 / (f h).
            let blur = t / self.focal * (1.0 + t / h.max(0.01)) * 0.5;
            self.floor_t[y] = t;
            self.floor_gain[y] = (period / (2.0 * blur)).clamp(1.0, 50.0);
            self.floor_fade[y] = (1.5 - blur / period).clamp(0.0, 1.0);
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn paint_column(
        &mut self,
        scene: &Scene,
        x: usize,
        o: (f32, f32),
        dir: (f32, f32),
        h: f32,
        lamp: f32,
        daylight: f32,
    ) {
        let wall = wall_hit(scene, o, dir);
        let t_far = wall.map_or(f32::INFINITY, |w| w.0);
        self.collect_hits(o, dir, t_far);
        let focal = self.focal;
        let col = x * HEIGHT;
        // Background: floor, wall, ceiling.
        let (floor_end, ceil_start) = match wall {
            Some((t, _, _)) => {
                let wall_h = scene.arena.wall_height as f32;
                let (a, b) = rows_z(focal, h, t, 0.0, wall_h);
                if b > a {
                    (a, b)
                } else {
                    let (_, horizon) = rows(focal, f32::NEG_INFINITY, 0.0);
                    (horizon, horizon)
                }
            }
            None => {
                let (_, horizon) = rows(focal, f32::NEG_INFINITY, 0.0);
                (horizon, horizon)
            }
        };
        // With a wall, one row more of floor and ceiling: the wall's end pixels mix with them.
        let extra = usize::from(wall.is_some());
        self.paint_floor(col, (floor_end + extra).min(HEIGHT), o, dir, lamp);
        self.sub[col + ceil_start.saturating_sub(extra)..col + HEIGHT]
            .fill(tex::CEILING_ALBEDO * lamp);
        self.ids[col..col + HEIGHT].fill(ID_BACKGROUND);
        if let Some((t, index, s)) = wall {
            let wall_h = scene.arena.wall_height as f32;
            let column = &self.sub[col..col + HEIGHT];
            let ends = save_ends(
                column,
                row_at(focal, -h / t),
                row_at(focal, (wall_h - h) / t),
            );
            self.paint_wall(col, (floor_end, ceil_start), h, t, index, s, lamp, daylight);
            blend_ends(
                &mut self.sub[col..col + HEIGHT],
                ends,
                (floor_end, ceil_start),
            );
        }
        // Bodies, far to near.
        self.hits.sort_unstable_by(|a, b| b.t_in.total_cmp(&a.t_in));
        for i in 0..self.hits.len() {
            let hit = self.hits[i];
            self.paint_hit(col, h, &hit, lamp);
        }
    }

    fn paint_floor(&mut self, col: usize, end: usize, o: (f32, f32), dir: (f32, f32), lamp: f32) {
        let t = &self.textures;
        let k = FloorK {
            o,
            dir,
            inv_period: t.floor_inv_period,
            phase: t.floor_phase,
            cross_inv_period: t.cross_inv_period,
            cross_phase: t.cross_phase,
            dark: t.floor_dark * lamp,
            span: (t.floor_light - t.floor_dark) * lamp,
        };
        let out = &mut self.sub[col..col + end];
        let rows = (
            &self.floor_t[..end],
            &self.floor_gain[..end],
            &self.floor_fade[..end],
        );
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above), the only requirement of
            // `floor_span_avx2`.
            unsafe { floor_span_avx2(&k, out, rows) };
            return;
        }
        floor_span(&k, out, rows);
    }

    #[allow(clippy::too_many_arguments)]
    fn paint_wall(
        &mut self,
        col: usize,
        (a, b): (usize, usize),
        h: f32,
        t: f32,
        index: u8,
        s: f32,
        lamp: f32,
        daylight: f32,
    ) {
        let focal = self.focal;
        let shade = [0.9, 0.8, 0.95, 0.85][usize::from(index & 3)];
        let albedo = self.textures.wall_albedo(index, s) * shade;
        self.sub[col + a..col + b].fill(albedo * lamp);
        let (s0, s1) = rows_z(focal, h, t, 0.0, tex::SKIRTING_HEIGHT_M);
        let (s0, s1) = (s0.max(a), s1.min(b));
        // The skirting's top edge mixes with the wall (its bottom is the wall's, mixed later).
        let top = row_at(focal, (tex::SKIRTING_HEIGHT_M - h) / t);
        let [_, skirting_top] = save_ends(&self.sub[col..col + HEIGHT], top - 1.0, top);
        if s1 > s0 {
            self.sub[col + s0..col + s1].fill(tex::SKIRTING_ALBEDO * lamp);
        }
        blend_ends(
            &mut self.sub[col..col + HEIGHT],
            [None, skirting_top],
            (s0, s1),
        );
        if self.textures.window_at(index, s).is_some() {
            let radiance = tex::WINDOW_RADIANCE * daylight;
            let (z0, z1) = tex::WINDOW_Z_M;
            let (w0, w1) = rows_z(focal, h, t, z0, z1);
            let (w0, w1) = (w0.max(a), w1.min(b));
            let (lo, hi) = (row_at(focal, (z0 - h) / t), row_at(focal, (z1 - h) / t));
            let ends = save_ends(&self.sub[col..col + HEIGHT], lo, hi);
            if w1 > w0 {
                self.sub[col + w0..col + w1].fill(radiance);
            }
            blend_ends(&mut self.sub[col..col + HEIGHT], ends, (w0, w1));
            // The floor mirrors the wall: row k sees height -(h + k t) of it.
            let (r0, r1) = rows(focal, -(z1 + h) / t, -(z0 + h) / t);
            let r1 = r1.min(a);
            for px in &mut self.sub[col + r0.min(r1)..col + r1] {
                *px += tex::FLOOR_REFLECTANCE * radiance;
            }
        }
    }

    /// The scene's bodies in `f32`, their trigonometry done once per render.
    fn prepare_bodies(&mut self, scene: &Scene) {
        self.bodies.clear();
        let rect = |kind, x: f64, y: f64, half: (f64, f64), yaw: f64, height: f64| {
            let (sn, cs) = yaw.sin_cos();
            Body {
                kind,
                centre: (x as f32, y as f32),
                shape: Shape::Rect {
                    half: (half.0 as f32, half.1 as f32),
                    cs: (cs as f32, sn as f32),
                },
                height: height as f32,
            }
        };
        for (i, b) in scene.boxes.iter().enumerate() {
            let body = rect(
                Kind::Box(i),
                b.x,
                b.y,
                (b.half_x, b.half_y),
                b.yaw,
                b.height,
            );
            self.bodies.push(body);
        }
        let circle = |kind, c: &crate::scene::Cylinder| Body {
            kind,
            centre: (c.x as f32, c.y as f32),
            shape: Shape::Circle {
                radius: c.radius as f32,
            },
            height: c.height as f32,
        };
        for (i, c) in scene.cylinders.iter().enumerate() {
            self.bodies.push(circle(Kind::Cylinder(i), c));
        }
        for (i, c) in scene.people.iter().enumerate() {
            self.bodies.push(circle(Kind::Person(i), c));
        }
        if let Some(p) = scene.prey {
            let d = scene.prey_dims;
            let half = (d.length / 2.0, d.width / 2.0);
            self.bodies
                .push(rect(Kind::Prey, p.x, p.y, half, p.yaw, d.height));
        }
    }

    /// The bodies the ray `o + t dir` enters before `t_far`, into `self.hits`.
    fn collect_hits(&mut self, o: (f32, f32), dir: (f32, f32), t_far: f32) {
        self.hits.clear();
        for body in &self.bodies {
            let hit = match body.shape {
                Shape::Rect { half, cs } => {
                    hit_rect(o, dir, body.centre, half, cs).map(|(t_in, t_out, face, s)| Hit {
                        t_in,
                        t_out,
                        height: body.height,
                        kind: body.kind,
                        face,
                        s,
                        shade: face_shade(face_normal(face, cs)),
                    })
                }
                Shape::Circle { radius } => {
                    hit_circle(o, dir, body.centre, radius).map(|(t_in, t_out, shade)| Hit {
                        t_in,
                        t_out,
                        height: body.height,
                        kind: body.kind,
                        face: 0,
                        s: 0.0,
                        shade,
                    })
                }
            };
            if let Some(hit) = hit.filter(|h| h.t_in < t_far) {
                self.hits.push(hit);
            }
        }
    }

    fn paint_hit(&mut self, col: usize, h: f32, hit: &Hit, lamp: f32) {
        let focal = self.focal;
        let (a, b) = rows_z(focal, h, hit.t_in, 0.0, hit.height);
        let (ta, tb) = if hit.height < h {
            let dz = hit.height - h;
            rows(focal, dz / hit.t_in, dz / hit.t_out)
        } else {
            (0, 0)
        };
        let id = if hit.kind == Kind::Prey {
            ID_PREY
        } else {
            ID_OBSTACLE
        };
        self.ids[col + a..col + b].fill(id);
        self.ids[col + ta..col + tb.max(ta)].fill(id);
        // The body's whole span: the side from the floor up, then the top plate if seen.
        let lo = row_at(focal, -h / hit.t_in);
        let hi = if hit.height < h {
            row_at(focal, (hit.height - h) / hit.t_out)
        } else {
            row_at(focal, (hit.height - h) / hit.t_in)
        };
        let ends = save_ends(&self.sub[col..col + HEIGHT], lo, hi);
        let painted = match (b > a, tb > ta) {
            (true, true) => (a.min(ta), b.max(tb)),
            (false, true) => (ta, tb),
            _ => (a, b),
        };
        self.paint_body(col, h, hit, lamp, (a, b), (ta, tb));
        blend_ends(&mut self.sub[col..col + HEIGHT], ends, painted);
    }

    /// Paints a body's side rows `a..b` and top rows `ta..tb` by centre sampling.
    fn paint_body(
        &mut self,
        col: usize,
        h: f32,
        hit: &Hit,
        lamp: f32,
        (a, b): (usize, usize),
        (ta, tb): (usize, usize),
    ) {
        let side = &mut self.sub[col + a..col + b];
        let lit = hit.shade * lamp;
        match hit.kind {
            Kind::Box(i) => {
                let (side_a, top_a) = self.textures.box_albedo(i);
                side.fill(side_a * lit);
                self.sub[col + ta..col + tb.max(ta)].fill(top_a * lamp);
            }
            Kind::Cylinder(i) => {
                let albedo = self.textures.cylinder_albedo(i);
                side.fill(albedo * lit);
                self.sub[col + ta..col + tb.max(ta)].fill(albedo * 1.1 * lamp);
            }
            Kind::Person(i) => {
                let (trousers, shirt) = self.textures.clothes(i);
                let (z0, z1) = tex::PERSON_BANDS_M;
                for (y, px) in (a..b).zip(side.iter_mut()) {
                    let z = h + self.row_k[y] * hit.t_in;
                    let albedo = if z < z0 {
                        trousers
                    } else if z < z1 {
                        shirt
                    } else {
                        tex::SKIN_ALBEDO
                    };
                    *px = albedo * lit;
                }
            }
            Kind::Prey => {
                for (y, px) in (a..b).zip(side.iter_mut()) {
                    let z = h + self.row_k[y] * hit.t_in;
                    *px = prey_albedo(hit.face, hit.s, z, hit.height) * lit;
                }
                self.sub[col + ta..col + tb.max(ta)].fill(tex::PREY_TOP * lamp);
            }
        }
    }

    /// Copies the last image row-major (row 0 at the bottom) into `out` (`PIXELS` long).
    pub fn row_major(&self, out: &mut [f32]) {
        for x in 0..WIDTH {
            for y in 0..HEIGHT {
                out[y * WIDTH + x] = self.image[x * HEIGHT + y];
            }
        }
    }
}

/// Outward normal (world) of face `face` of a rectangle whose x axis is `(cos, sin)`.
fn face_normal(face: u8, (c, s): (f32, f32)) -> (f32, f32) {
    match face {
        0 => (c, s),
        1 => (-c, -s),
        2 => (-s, c),
        _ => (s, -c),
    }
}

/// Albedo of the prey's face `face` at `s` metres along it and height `z`: darker wheels, a
/// bright marking on each side (faces 2 and 3).
fn prey_albedo(face: u8, s: f32, z: f32, height: f32) -> f32 {
    let (r, wx) = tex::PREY_WHEEL_M;
    if face >= 2 {
        let dz = z - r;
        let ds = s.abs() - wx;
        if ds * ds + dz * dz < r * r {
            return tex::PREY_WHEEL;
        }
        let (half, z0, z1) = tex::PREY_MARK_M;
        if s.abs() < half && z > z0 && z < z1.min(height) {
            return tex::PREY_MARK;
        }
    } else if z < 2.0 * r && s.abs() > 0.2 {
        return tex::PREY_WHEEL;
    }
    tex::PREY_BODY
}

/// Where the ray leaves the arena: `(t, wall, s)` (wall 0 south `y = 0`, 1 east, 2 north,
/// 3 west; `s` metres along the wall from its x or y origin).
fn wall_hit(scene: &Scene, o: (f32, f32), d: (f32, f32)) -> Option<(f32, u8, f32)> {
    let (w, dep) = (scene.arena.width as f32, scene.arena.depth as f32);
    let (tx, wx) = if d.0 > 0.0 {
        ((w - o.0) / d.0, 1u8)
    } else {
        ((0.0 - o.0) / d.0, 3u8)
    };
    let (ty, wy) = if d.1 > 0.0 {
        ((dep - o.1) / d.1, 2u8)
    } else {
        ((0.0 - o.1) / d.1, 0u8)
    };
    let (t, wall) = if tx < ty { (tx, wx) } else { (ty, wy) };
    if !(t > NEAR_M && t.is_finite()) {
        return None;
    }
    let s = if wall == 1 || wall == 3 {
        o.1 + t * d.1
    } else {
        o.0 + t * d.0
    };
    Some((t, wall, s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_avx2_floor_gives_the_same_bits_as_the_baseline_one() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let mut r = Renderer::new(140.5, 3);
            r.prepare_floor(9.5, 0.45);
            let t = &r.textures;
            let k = FloorK {
                o: (1.3, 2.2),
                dir: (0.8, -0.3),
                inv_period: t.floor_inv_period,
                phase: t.floor_phase,
                cross_inv_period: t.cross_inv_period,
                cross_phase: t.cross_phase,
                dark: t.floor_dark,
                span: t.floor_light - t.floor_dark,
            };
            let rows = (&r.floor_t[..90], &r.floor_gain[..90], &r.floor_fade[..90]);
            let (mut a, mut b) = (vec![0.0f32; 90], vec![0.0f32; 90]);
            floor_span(&k, &mut a, rows);
            // SAFETY: AVX2 was detected above.
            unsafe { floor_span_avx2(&k, &mut b, rows) };
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b));
        }
    }

    #[test]
    fn rows_are_the_pixel_centres_inside_a_slope_range() {
        // Row y's centre has slope (y + 0.5 - 90) / f.
        let f = 100.0;
        assert_eq!(rows(f, -0.005, 0.005), (90 - 1, 91));
        assert_eq!(rows(f, f32::NEG_INFINITY, 0.0), (0, 90));
        assert_eq!(rows(f, 0.0, f32::INFINITY), (90, 180));
        assert_eq!(rows(f, 0.001, 0.002), (0, 0));
        assert_eq!(rows(f, f32::NAN, 0.5), (0, 0));
    }
}
