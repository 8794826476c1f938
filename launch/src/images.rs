//! CNN inputs as pictures: one PNG per input, and a grid of many.

use std::io::Write;
use std::path::Path;

use anyhow::Context;

/// Grey levels of `values` (0..=1, rows top to bottom).
fn grey(values: &[f32]) -> Vec<u8> {
    values
        .iter()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect()
}

/// Encodes a `width` x `height` 8-bit grey image as PNG.
pub fn encode_grey(width: u32, height: u32, pixels: &[u8], out: impl Write) -> anyhow::Result<()> {
    let mut encoder = png::Encoder::new(out, width, height);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(pixels)?;
    writer.finish()?;
    Ok(())
}

/// Writes one `side` x `side` input as a PNG file.
pub fn write_input(path: &Path, side: usize, values: &[f32]) -> anyhow::Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    encode_grey(
        side as u32,
        side as u32,
        &grey(values),
        std::io::BufWriter::new(file),
    )
}

/// Lays out square inputs in a grid (`columns` wide, each scaled by `scale`, 2 px black gaps).
pub struct Grid {
    side: usize,
    scale: usize,
    columns: usize,
    tiles: Vec<Vec<u8>>,
}

/// Gap between tiles, in pixels.
const GAP: usize = 2;

impl Grid {
    /// An empty grid of `side`-pixel tiles.
    pub fn new(side: usize, scale: usize, columns: usize) -> Self {
        Self {
            side,
            scale: scale.max(1),
            columns: columns.max(1),
            tiles: Vec::new(),
        }
    }

    /// Adds one input.
    pub fn push(&mut self, values: &[f32]) {
        self.tiles.push(grey(values));
    }

    /// Tiles held.
    pub fn len(&self) -> usize {
        self.tiles.len()
    }

    /// True when no tile was added.
    pub fn is_empty(&self) -> bool {
        self.tiles.is_empty()
    }

    /// The grid's pixels and size.
    pub fn render(&self) -> (u32, u32, Vec<u8>) {
        let tile = self.side * self.scale;
        let cols = self.columns.min(self.tiles.len()).max(1);
        let rows = self.tiles.len().div_ceil(cols).max(1);
        let (w, h) = (cols * (tile + GAP) + GAP, rows * (tile + GAP) + GAP);
        let mut px = vec![0u8; w * h];
        for (k, t) in self.tiles.iter().enumerate() {
            let (ox, oy) = (
                GAP + (k % cols) * (tile + GAP),
                GAP + (k / cols) * (tile + GAP),
            );
            for y in 0..tile {
                for x in 0..tile {
                    px[(oy + y) * w + ox + x] = t[(y / self.scale) * self.side + x / self.scale];
                }
            }
        }
        (w as u32, h as u32, px)
    }

    /// Writes the grid as a PNG file.
    pub fn write(&self, path: &Path) -> anyhow::Result<()> {
        let (w, h, px) = self.render();
        let file = std::fs::File::create(path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        encode_grey(w, h, &px, std::io::BufWriter::new(file))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_png_decodes_back_to_its_grey_levels() {
        let mut bytes = Vec::new();
        encode_grey(2, 2, &[0, 127, 255, 10], &mut bytes).unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (2, 2));
        assert_eq!(&buf[..4], &[0, 127, 255, 10]);
    }

    #[test]
    fn the_grid_places_scaled_tiles_in_rows() {
        let mut g = Grid::new(2, 2, 2);
        g.push(&[1.0, 0.0, 0.0, 0.0]);
        g.push(&[0.0; 4]);
        g.push(&[0.0, 0.0, 0.0, 1.0]);
        let (w, h, px) = g.render();
        assert_eq!((w, h), (2 * (4 + 2) + 2, 2 * (4 + 2) + 2));
        // First tile's top-left pixel, scaled 2x, starts after the gap.
        assert_eq!(px[2 * w as usize + 2], 255);
        assert_eq!(px[3 * w as usize + 3], 255);
        assert_eq!(px[2 * w as usize + 4], 0);
        // Third tile (second row), bottom-right pixel.
        let (ox, oy) = (2usize, 2 + 6usize);
        assert_eq!(px[(oy + 3) * w as usize + ox + 3], 255);
    }
}
