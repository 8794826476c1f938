//! The evaluation's pictures as PNG: an RGB canvas, a 5x7 pixel font, and the two plots.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use predator_messages::{CNN_OUTPUTS, CNN_OUTPUT_NAMES};

use crate::eval::BearingPoint;
use crate::format::ORIGIN_APS;

/// Why a plot cannot be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// The file cannot be created.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// PNG encoding failed.
    #[error("{file}: {source}")]
    Png {
        /// The file.
        file: PathBuf,
        /// Why.
        #[source]
        source: png::EncodingError,
    },
}

type Rgb = [u8; 3];
const WHITE: Rgb = [255, 255, 255];
const BLACK: Rgb = [0, 0, 0];
const GRID: Rgb = [200, 200, 200];
const ABSENT: Rgb = [235, 235, 235];
const DARK: Rgb = [8, 48, 107];
const DVS: Rgb = [31, 119, 180];
const APS: Rgb = [255, 127, 14];

/// The glyphs of the font, 5 columns (bit 4 = left) by 7 rows.
fn glyph(c: char) -> [u8; 7] {
    match c {
        '0' => [14, 17, 19, 21, 25, 17, 14],
        '1' => [4, 12, 4, 4, 4, 4, 14],
        '2' => [14, 17, 1, 2, 4, 8, 31],
        '3' => [31, 2, 4, 2, 1, 17, 14],
        '4' => [2, 6, 10, 18, 31, 2, 2],
        '5' => [31, 16, 30, 1, 1, 17, 14],
        '6' => [6, 8, 16, 30, 17, 17, 14],
        '7' => [31, 1, 2, 4, 8, 8, 8],
        '8' => [14, 17, 17, 14, 17, 17, 14],
        '9' => [14, 17, 17, 15, 1, 2, 12],
        '-' => [0, 0, 0, 31, 0, 0, 0],
        '.' => [0, 0, 0, 0, 0, 12, 12],
        ':' => [0, 12, 12, 0, 12, 12, 0],
        '%' => [24, 25, 2, 4, 8, 19, 3],
        '/' => [0, 1, 2, 4, 8, 16, 0],
        'A' => [14, 17, 17, 31, 17, 17, 17],
        'B' => [30, 17, 17, 30, 17, 17, 30],
        'C' => [14, 17, 16, 16, 16, 17, 14],
        'D' => [28, 18, 17, 17, 17, 18, 28],
        'E' => [31, 16, 16, 30, 16, 16, 31],
        'G' => [14, 17, 16, 23, 17, 17, 15],
        'I' => [14, 4, 4, 4, 4, 4, 14],
        'L' => [16, 16, 16, 16, 16, 16, 31],
        'M' => [17, 27, 21, 21, 17, 17, 17],
        'N' => [17, 17, 25, 21, 19, 17, 17],
        'O' => [14, 17, 17, 17, 17, 17, 14],
        'P' => [30, 17, 17, 30, 16, 16, 16],
        'R' => [30, 17, 17, 30, 20, 18, 17],
        'S' => [15, 16, 16, 14, 1, 1, 30],
        'T' => [31, 4, 4, 4, 4, 4, 4],
        'U' => [17, 17, 17, 17, 17, 17, 14],
        'V' => [17, 17, 17, 17, 17, 10, 4],
        'X' => [17, 17, 10, 4, 10, 17, 17],
        _ => [0; 7],
    }
}

/// Width in pixels of `text` at `scale`.
fn text_width(text: &str, scale: usize) -> usize {
    (text.chars().count() * 6).saturating_sub(1) * scale
}

struct Canvas {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Canvas {
    fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            rgb: WHITE.repeat(width * height),
        }
    }

    fn set(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = 3 * (y as usize * self.width + x as usize);
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    fn rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb) {
        for yy in y..y + h {
            for xx in x..x + w {
                self.set(xx, yy, c);
            }
        }
    }

    fn line(&mut self, (x0, y0): (i64, i64), (x1, y1): (i64, i64), c: Rgb) {
        let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
        let (sx, sy) = ((x1 - x0).signum(), (y1 - y0).signum());
        let (mut x, mut y, mut err) = (x0, y0, dx + dy);
        loop {
            self.set(x, y, c);
            if x == x1 && y == y1 {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
    }

    /// `text` with its top-left corner at `(x, y)`.
    fn text(&mut self, x: i64, y: i64, text: &str, scale: usize, c: Rgb) {
        let s = scale as i64;
        for (k, ch) in text.chars().enumerate() {
            let left = x + 6 * s * k as i64;
            for (row, bits) in glyph(ch).iter().enumerate() {
                for col in 0..5 {
                    if bits & (16 >> col) != 0 {
                        self.rect(left + col * s, y + row as i64 * s, s, s, c);
                    }
                }
            }
        }
    }

    /// `text` centred on `cx`, top at `y`.
    fn text_centred(&mut self, cx: i64, y: i64, text: &str, scale: usize, c: Rgb) {
        self.text(cx - text_width(text, scale) as i64 / 2, y, text, scale, c);
    }

    /// `text` written top to bottom, one character under the other, centred on `cy`.
    fn text_vertical(&mut self, x: i64, cy: i64, text: &str, scale: usize, c: Rgb) {
        let s = scale as i64;
        let n = text.chars().count() as i64;
        let top = cy - (n * 9 * s) / 2;
        for (k, ch) in text.chars().enumerate() {
            self.text(x, top + k as i64 * 9 * s, &ch.to_string(), scale, c);
        }
    }

    fn write(&self, path: &Path) -> Result<(), PlotError> {
        let png_error = |source| PlotError::Png {
            file: path.to_path_buf(),
            source,
        };
        let file = File::create(path).map_err(|source| PlotError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        let mut encoder =
            png::Encoder::new(BufWriter::new(file), self.width as u32, self.height as u32);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(png_error)?;
        writer.write_image_data(&self.rgb).map_err(png_error)?;
        writer.finish().map_err(png_error)
    }
}

/// White at 0 to dark blue at 1.
fn shade(v: f64) -> Rgb {
    let v = v.clamp(0.0, 1.0);
    let mix = |a: u8, b: u8| (f64::from(a) + (f64::from(b) - f64::from(a)) * v).round() as u8;
    [
        mix(WHITE[0], DARK[0]),
        mix(WHITE[1], DARK[1]),
        mix(WHITE[2], DARK[2]),
    ]
}

/// The confusion matrix: true class down the left, predicted along the top, each cell shaded by
/// its share of the row and labelled with it in percent; rows of absent classes grey.
pub(crate) fn confusion_png(
    path: &Path,
    confusion: &[[f64; CNN_OUTPUTS]; CNN_OUTPUTS],
    counts: &[[u64; CNN_OUTPUTS]; CNN_OUTPUTS],
) -> Result<(), PlotError> {
    const CELL: i64 = 56;
    const LEFT: i64 = 110;
    const TOP: i64 = 80;
    let n = CNN_OUTPUTS as i64;
    let mut c = Canvas::new(
        (LEFT + n * CELL + 20) as usize,
        (TOP + n * CELL + 20) as usize,
    );
    c.text_centred(LEFT + n * CELL / 2, 10, "PREDICTED", 3, BLACK);
    c.text(10, TOP - 30, "TRUE", 3, BLACK);
    for (i, name) in CNN_OUTPUT_NAMES.iter().enumerate() {
        let at = i as i64 * CELL;
        c.text_centred(LEFT + at + CELL / 2, TOP - 24, name, 2, BLACK);
        c.text(
            LEFT - 10 - text_width(name, 2) as i64,
            TOP + at + CELL / 2 - 7,
            name,
            2,
            BLACK,
        );
    }
    for (r, row) in confusion.iter().enumerate() {
        let present = counts[r].iter().sum::<u64>() > 0;
        for (k, &v) in row.iter().enumerate() {
            let (x, y) = (LEFT + k as i64 * CELL, TOP + r as i64 * CELL);
            c.rect(x, y, CELL, CELL, if present { shade(v) } else { ABSENT });
            if present && counts[r][k] > 0 {
                let label = format!("{}", (100.0 * v).round() as i64);
                let ink = if v > 0.5 { WHITE } else { BLACK };
                c.text_centred(x + CELL / 2, y + CELL / 2 - 7, &label, 2, ink);
            }
        }
    }
    for i in 0..=n {
        let at = i * CELL;
        c.line((LEFT, TOP + at), (LEFT + n * CELL, TOP + at), GRID);
        c.line((LEFT + at, TOP), (LEFT + at, TOP + n * CELL), GRID);
    }
    c.write(path)
}

/// Estimated against true bearing in degrees, both axes `-limit*1.1..limit*1.1`, grid every 20
/// degrees, the diagonal grey, DVS points blue and APS orange.
pub(crate) fn bearing_png(
    path: &Path,
    points: &[BearingPoint],
    limit_deg: f64,
) -> Result<(), PlotError> {
    const SIZE: i64 = 480;
    const LEFT: i64 = 80;
    const TOP: i64 = 50;
    let range = limit_deg * 1.1;
    let mut c = Canvas::new((LEFT + SIZE + 30) as usize, (TOP + SIZE + 70) as usize);
    let px = |deg: f64| LEFT + ((deg + range) / (2.0 * range) * SIZE as f64).round() as i64;
    let py = |deg: f64| TOP + SIZE - ((deg + range) / (2.0 * range) * SIZE as f64).round() as i64;
    c.text_centred(LEFT + SIZE / 2, 12, "BEARING: ESTIMATED VS TRUE", 2, BLACK);
    let ticks = [-40.0, -20.0, 0.0, 20.0, 40.0];
    for &t in &ticks {
        c.line((px(t), TOP), (px(t), TOP + SIZE), GRID);
        c.line((LEFT, py(t)), (LEFT + SIZE, py(t)), GRID);
        let label = format!("{t}");
        c.text_centred(px(t), TOP + SIZE + 8, &label, 2, BLACK);
        c.text(
            LEFT - 8 - text_width(&label, 2) as i64,
            py(t) - 7,
            &label,
            2,
            BLACK,
        );
    }
    c.line(
        (px(-range), py(-range)),
        (px(range), py(range)),
        [150, 150, 150],
    );
    for p in points {
        if !(p.true_deg.is_finite() && p.estimated_deg.is_finite()) {
            continue;
        }
        let colour = if p.origin == ORIGIN_APS { APS } else { DVS };
        c.rect(px(p.true_deg) - 1, py(p.estimated_deg) - 1, 3, 3, colour);
    }
    let (x0, y0, x1, y1) = (LEFT, TOP, LEFT + SIZE, TOP + SIZE);
    c.line((x0, y0), (x1, y0), BLACK);
    c.line((x0, y1), (x1, y1), BLACK);
    c.line((x0, y0), (x0, y1), BLACK);
    c.line((x1, y0), (x1, y1), BLACK);
    c.text_centred(LEFT + SIZE / 2, TOP + SIZE + 36, "TRUE DEG", 2, BLACK);
    c.text_vertical(8, TOP + SIZE / 2, "EST DEG", 2, BLACK);
    c.rect(LEFT + 12, TOP + 12, 10, 10, DVS);
    c.text(LEFT + 28, TOP + 10, "DVS", 2, BLACK);
    c.rect(LEFT + 12, TOP + 32, 10, 10, APS);
    c.text(LEFT + 28, TOP + 30, "APS", 2, BLACK);
    c.write(path)
}
