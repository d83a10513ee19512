//! PNG pictures of what was seen: depth, zone, blobs, tracks.

use std::path::{Path, PathBuf};

use omnisurf_core::blob::{Blob, Verdict};
use omnisurf_core::zone::{Zone, ZonePoint};

/// An RGB image to draw on.
#[derive(Debug, Clone, PartialEq)]
pub struct Canvas {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

/// A colour.
pub type Rgb = [u8; 3];

/// Distinct colours for labels and track ids.
pub const PALETTE: [Rgb; 8] = [
    [230, 25, 75],
    [60, 180, 75],
    [255, 225, 25],
    [0, 130, 200],
    [245, 130, 48],
    [145, 30, 180],
    [70, 240, 240],
    [240, 50, 230],
];

impl Canvas {
    /// A canvas filled with `background`.
    pub fn new(width: u32, height: u32, background: Rgb) -> Self {
        let rgb = background
            .iter()
            .copied()
            .cycle()
            .take((width * height * 3) as usize)
            .collect();
        Self { width, height, rgb }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Sets one pixel (ignored outside the canvas).
    pub fn put(&mut self, x: i64, y: i64, c: Rgb) {
        if x < 0 || y < 0 || x >= i64::from(self.width) || y >= i64::from(self.height) {
            return;
        }
        let i = ((y as u32 * self.width + x as u32) * 3) as usize;
        self.rgb[i..i + 3].copy_from_slice(&c);
    }

    /// Blends `c` over a pixel with opacity `a`.
    pub fn blend(&mut self, x: i64, y: i64, c: Rgb, a: f32) {
        if x < 0 || y < 0 || x >= i64::from(self.width) || y >= i64::from(self.height) {
            return;
        }
        let i = ((y as u32 * self.width + x as u32) * 3) as usize;
        for (dst, &src) in self.rgb[i..i + 3].iter_mut().zip(&c) {
            let old = f32::from(*dst);
            *dst = (old + (f32::from(src) - old) * a) as u8;
        }
    }

    /// A filled disc.
    pub fn disc(&mut self, x: f32, y: f32, r: f32, c: Rgb) {
        let ri = r.ceil() as i64;
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                if (dx * dx + dy * dy) as f32 <= r * r {
                    self.put(x.round() as i64 + dx, y.round() as i64 + dy, c);
                }
            }
        }
    }

    /// A straight line.
    pub fn line(&mut self, (x0, y0): (f32, f32), (x1, y1): (f32, f32), c: Rgb) {
        let steps = (x1 - x0).abs().max((y1 - y0).abs()).ceil().max(1.0) as i64;
        for s in 0..=steps {
            let t = s as f32 / steps as f32;
            self.put(
                (x0 + (x1 - x0) * t).round() as i64,
                (y0 + (y1 - y0) * t).round() as i64,
                c,
            );
        }
    }

    /// A rectangle outline.
    pub fn rect(&mut self, x0: f32, y0: f32, x1: f32, y1: f32, c: Rgb) {
        self.line((x0, y0), (x1, y0), c);
        self.line((x1, y0), (x1, y1), c);
        self.line((x1, y1), (x0, y1), c);
        self.line((x0, y1), (x0, y0), c);
    }

    /// Copies `other` in with its top-left corner at (x, y).
    pub fn paste(&mut self, other: &Canvas, x: u32, y: u32) {
        for row in 0..other.height {
            for col in 0..other.width {
                let i = ((row * other.width + col) * 3) as usize;
                self.put(
                    i64::from(x + col),
                    i64::from(y + row),
                    [other.rgb[i], other.rgb[i + 1], other.rgb[i + 2]],
                );
            }
        }
    }

    /// Writes the canvas as an 8-bit RGB PNG.
    pub fn save(&self, path: &Path) -> Result<(), SaveError> {
        let bytes = self
            .encode(png::Compression::Default)
            .map_err(|e| SaveError::Encode(EncodeError(e)))?;
        std::fs::write(path, bytes).map_err(|error| SaveError::Write {
            path: path.to_owned(),
            error,
        })
    }

    /// The canvas as 8-bit RGB PNG bytes, compressed fast (the console's
    /// live view encodes one per frame shown).
    pub fn png(&self) -> Result<Vec<u8>, EncodeError> {
        self.encode(png::Compression::Fast).map_err(EncodeError)
    }

    fn encode(&self, compression: png::Compression) -> Result<Vec<u8>, png::EncodingError> {
        let mut bytes = Vec::new();
        let mut encoder = png::Encoder::new(&mut bytes, self.width, self.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(compression);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(&self.rgb)?;
        writer.finish()?;
        Ok(bytes)
    }
}

/// Why a canvas could not be encoded as PNG: the encoder refused the image
/// (its own error, kept as the `source()`).
#[derive(Debug)]
pub struct EncodeError(png::EncodingError);

impl std::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

impl std::error::Error for EncodeError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.0)
    }
}

/// Why [`Canvas::save`] wrote no picture.
#[derive(Debug)]
#[non_exhaustive]
pub enum SaveError {
    /// The PNG encoder refused the image.
    Encode(EncodeError),
    /// The file cannot be written; displays as `<path>: <why>`.
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
}

impl std::fmt::Display for SaveError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Encode(e) => write!(f, "{e}"),
            Self::Write { path, error } => write!(f, "{}: {error}", path.display()),
        }
    }
}

impl std::error::Error for SaveError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Encode(e) => Some(e),
            Self::Write { error, .. } => Some(error),
        }
    }
}

/// Depth as grey (near bright, far dark); no reading is dark blue.
pub fn depth_image(
    pixels: &[u16],
    width: u32,
    height: u32,
    unit_mm: f32,
    range_mm: (f32, f32),
) -> Canvas {
    let mut c = Canvas::new(width, height, [0, 0, 40]);
    for (i, &d) in pixels.iter().enumerate().take((width * height) as usize) {
        if d == 0 {
            continue;
        }
        let mm = f32::from(d) * unit_mm;
        let t = ((mm - range_mm.0) / (range_mm.1 - range_mm.0)).clamp(0.0, 1.0);
        let g = (235.0 - 200.0 * t) as u8;
        c.put(
            i64::from(i as u32 % width),
            i64::from(i as u32 / width),
            [g, g, g],
        );
    }
    c
}

/// Tints the zone's pixels green.
pub fn draw_zone(c: &mut Canvas, zone: &Zone) {
    let height = c.height() as u16;
    for level in 0..zone.spec().rows {
        for col in 0..zone.width() {
            if let Some(row) = zone.row_of(col, level, height) {
                c.blend(i64::from(col), i64::from(row), [0, 200, 0], 0.25);
            }
        }
    }
}

/// Colours zone points by blob: contacts in the palette, rejected blobs grey.
pub fn draw_blobs(c: &mut Canvas, points: &[ZonePoint], labels: &[u16], blobs: &[Blob]) {
    for (p, &label) in points.iter().zip(labels) {
        let verdict = blobs.iter().find(|b| b.label == label).map(|b| b.verdict);
        let colour = match verdict {
            Some(Verdict::Contact) => PALETTE[usize::from(label) % PALETTE.len()],
            Some(Verdict::Near) => [255, 160, 255],
            Some(Verdict::Hovering) => [120, 120, 255],
            _ => [150, 150, 150],
        };
        c.put(i64::from(p.col), i64::from(p.row), colour);
    }
}

impl Canvas {
    /// A part of the canvas.
    pub fn crop(&self, x: u32, y: u32, width: u32, height: u32) -> Canvas {
        let mut out = Canvas::new(width, height, [255, 255, 255]);
        for row in 0..height.min(self.height.saturating_sub(y)) {
            for col in 0..width.min(self.width.saturating_sub(x)) {
                let i = (((y + row) * self.width + x + col) * 3) as usize;
                out.put(
                    i64::from(col),
                    i64::from(row),
                    [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]],
                );
            }
        }
        out
    }

    /// Scaled by `factor` with nearest-neighbour sampling.
    pub fn scaled(&self, factor: f32) -> Canvas {
        let (w, h) = (
            ((self.width as f32) * factor) as u32,
            ((self.height as f32) * factor) as u32,
        );
        let mut out = Canvas::new(w.max(1), h.max(1), [255, 255, 255]);
        for row in 0..h {
            for col in 0..w {
                let (sx, sy) = (
                    ((col as f32) / factor) as u32,
                    ((row as f32) / factor) as u32,
                );
                let i =
                    ((sy.min(self.height - 1) * self.width + sx.min(self.width - 1)) * 3) as usize;
                out.put(
                    i64::from(col),
                    i64::from(row),
                    [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]],
                );
            }
        }
        out
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_picture_that_cannot_be_written_names_its_file() {
        let path = Path::new("/nonexistent-dir/picture.png");
        let err = Canvas::new(2, 2, [0, 0, 0]).save(path).unwrap_err();
        assert!(matches!(err, SaveError::Write { .. }), "{err:?}");
        assert!(
            err.to_string()
                .starts_with("/nonexistent-dir/picture.png: "),
            "{err}"
        );
        assert!(
            std::error::Error::source(&err).is_some(),
            "keeps the io error"
        );
        assert!(Canvas::new(2, 2, [0, 0, 0]).png().is_ok());
    }
}
