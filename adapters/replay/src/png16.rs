//! 16-bit grayscale PNG, the frame format of recordings.
//!
//! PNG stores 16-bit samples big-endian; these functions convert to and from
//! native `u16`. Decoding goes row by row into the caller's buffer, so a
//! frame costs no allocation of its own size (the decoder keeps one row).

use std::fs::{self, File};
use std::io::{BufRead, BufReader};
use std::path::Path;

use png::{BitDepth, ColorType};

use crate::error::{ReplayError, ReplayErrorKind};

const SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

/// Writes `pixels` (row-major, `width * height` of them) as a 16-bit
/// grayscale PNG with fast compression. Also meant for debug images.
pub fn write_png16(
    path: &Path,
    width: u32,
    height: u32,
    pixels: &[u16],
) -> Result<(), ReplayError> {
    PngScratch::default().write(path, width, height, pixels)
}

/// Buffers reused from one written frame to the next.
#[derive(Debug, Default)]
pub(crate) struct PngScratch {
    samples: Vec<u8>,
    encoded: Vec<u8>,
}

impl PngScratch {
    /// Encodes and writes straight to `path`.
    pub(crate) fn write(
        &mut self,
        path: &Path,
        width: u32,
        height: u32,
        pixels: &[u16],
    ) -> Result<(), ReplayError> {
        let bytes = self
            .encode(width, height, pixels)
            .map_err(|kind| ReplayError::new(path, kind))?;
        // Encoding into memory and writing once makes every I/O error visible
        // (a BufWriter would drop its flush error).
        fs::write(path, bytes).map_err(|e| ReplayError::io(path, e))
    }

    /// The PNG file's bytes, in a buffer reused by the next call.
    pub(crate) fn encode(
        &mut self,
        width: u32,
        height: u32,
        pixels: &[u16],
    ) -> Result<&[u8], ReplayErrorKind> {
        let expected = usize::try_from(u64::from(width) * u64::from(height)).unwrap_or(usize::MAX);
        if pixels.len() != expected {
            return Err(ReplayErrorKind::PixelCount {
                expected,
                found: pixels.len(),
            });
        }
        self.samples.clear();
        self.samples
            .extend(pixels.iter().flat_map(|p| p.to_be_bytes()));
        self.encoded.clear();
        let mut encoder = png::Encoder::new(&mut self.encoded, width, height);
        encoder.set_color(ColorType::Grayscale);
        encoder.set_depth(BitDepth::Sixteen);
        encoder.set_compression(png::Compression::Fast);
        let mut writer = encoder.write_header().map_err(ReplayErrorKind::Encode)?;
        writer
            .write_image_data(&self.samples)
            .map_err(ReplayErrorKind::Encode)?;
        writer.finish().map_err(ReplayErrorKind::Encode)?;
        Ok(&self.encoded)
    }
}

/// Decodes a 16-bit grayscale PNG of exactly `width` x `height` into `buf`
/// (resized to `width * height`).
pub(crate) fn read_png16(
    path: &Path,
    width: u32,
    height: u32,
    buf: &mut Vec<u16>,
) -> Result<(), ReplayError> {
    decode(path, width, height, buf).map_err(|kind| ReplayError::new(path, kind))
}

fn decode(path: &Path, width: u32, height: u32, buf: &mut Vec<u16>) -> Result<(), ReplayErrorKind> {
    let file = File::open(path).map_err(|e| ReplayError::io(path, e).kind)?;
    let mut input = BufReader::with_capacity(64 * 1024, file);
    let head = input.fill_buf().map_err(ReplayErrorKind::Io)?;
    if head.is_empty() {
        return Err(ReplayErrorKind::Corrupt("the file is empty"));
    }
    if !head.starts_with(&SIGNATURE) {
        // A prefix of the signature is a PNG cut short, not another format.
        return Err(if SIGNATURE.starts_with(head) {
            ReplayErrorKind::Corrupt("the file ends inside the PNG signature")
        } else {
            ReplayErrorKind::NotPng
        });
    }

    let mut reader = png::Decoder::new(input)
        .read_info()
        .map_err(ReplayErrorKind::Decode)?;
    let info = reader.info();
    if (info.color_type, info.bit_depth) != (ColorType::Grayscale, BitDepth::Sixteen) {
        return Err(ReplayErrorKind::NotGray16 {
            bit_depth: info.bit_depth as u8,
            color: color_name(info.color_type),
        });
    }
    if (info.width, info.height) != (width, height) {
        return Err(ReplayErrorKind::WrongSize {
            expected: (width, height),
            found: (info.width, info.height),
        });
    }
    let row_len = usize::try_from(width).unwrap_or(usize::MAX);
    let pixels = usize::try_from(u64::from(width) * u64::from(height))
        .map_err(|_| ReplayErrorKind::Corrupt("image too large"))?;
    buf.resize(pixels, 0);

    if info.interlaced {
        // Rare (our writer never interlaces): decode the whole frame into a
        // temporary buffer, which de-interlaces it.
        let mut bytes = vec![0u8; reader.output_buffer_size()];
        reader
            .next_frame(&mut bytes)
            .map_err(ReplayErrorKind::Decode)?;
        be_to_native(&bytes, buf);
    } else {
        for out in buf.chunks_exact_mut(row_len) {
            let row = reader
                .next_row()
                .map_err(ReplayErrorKind::Decode)?
                .ok_or(ReplayErrorKind::Corrupt("fewer rows than the height"))?;
            be_to_native(row.data(), out);
        }
    }
    // Reads to IEND, so that a file cut short after its pixel data is caught too.
    reader.finish().map_err(ReplayErrorKind::Decode)
}

fn be_to_native(bytes: &[u8], out: &mut [u16]) {
    for (o, b) in out.iter_mut().zip(bytes.chunks_exact(2)) {
        if let [hi, lo] = *b {
            *o = u16::from_be_bytes([hi, lo]);
        }
    }
}

fn color_name(c: ColorType) -> &'static str {
    match c {
        ColorType::Grayscale => "grayscale",
        ColorType::Rgb => "RGB",
        ColorType::Indexed => "indexed colour",
        ColorType::GrayscaleAlpha => "grayscale with alpha",
        ColorType::Rgba => "RGBA",
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn write_other(path: &Path, color: ColorType, depth: BitDepth, w: u32, h: u32) {
        let samples = color.samples() * if depth == BitDepth::Sixteen { 2 } else { 1 };
        let data = vec![7u8; samples * (w * h) as usize];
        let mut enc = png::Encoder::new(File::create(path).unwrap(), w, h);
        enc.set_color(color);
        enc.set_depth(depth);
        let mut writer = enc.write_header().unwrap();
        writer.write_image_data(&data).unwrap();
        writer.finish().unwrap();
    }

    fn read_err(path: &Path, w: u32, h: u32) -> String {
        let mut buf = Vec::new();
        let e = read_png16(path, w, h, &mut buf).err().unwrap();
        let text = e.to_string();
        let prefix = format!("{}: ", path.display());
        assert!(text.starts_with(&prefix), "{text} names the file");
        text[prefix.len()..].to_owned()
    }

    #[test]
    fn round_trip_keeps_every_value() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.png");
        let pixels: Vec<u16> = (0..12u16).map(|i| i.wrapping_mul(5471) ^ 0x8001).collect();
        write_png16(&path, 4, 3, &pixels).unwrap();
        let mut buf = vec![1, 2, 3];
        read_png16(&path, 4, 3, &mut buf).unwrap();
        assert_eq!(buf, pixels);
        assert_eq!(&fs::read(&path).unwrap()[..8], &SIGNATURE);
    }

    #[test]
    fn wrong_pixel_count_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let e = write_png16(&dir.path().join("a.png"), 4, 3, &[0; 11])
            .err()
            .unwrap();
        assert!(
            e.to_string()
                .ends_with("expected 12 pixels (width x height), got 11"),
            "{e}"
        );
    }

    #[test]
    fn other_formats_name_what_they_are() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.png");
        write_other(&path, ColorType::Grayscale, BitDepth::Eight, 4, 3);
        assert_eq!(
            read_err(&path, 4, 3),
            "not 16-bit grayscale (8-bit grayscale)"
        );
        write_other(&path, ColorType::Rgb, BitDepth::Eight, 4, 3);
        assert_eq!(read_err(&path, 4, 3), "not 16-bit grayscale (8-bit RGB)");
        write_other(&path, ColorType::Rgba, BitDepth::Sixteen, 4, 3);
        assert_eq!(read_err(&path, 4, 3), "not 16-bit grayscale (16-bit RGBA)");
    }

    #[test]
    fn wrong_size_names_both_sizes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.png");
        write_png16(&path, 4, 3, &[0; 12]).unwrap();
        assert_eq!(read_err(&path, 640, 480), "expected 640x480, found 4x3");
    }

    #[test]
    fn truncated_and_foreign_files_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.png");
        let pixels: Vec<u16> = (0..64 * 64).map(|i| (i * 7919 % 65536) as u16).collect();
        write_png16(&path, 64, 64, &pixels).unwrap();
        let bytes = fs::read(&path).unwrap();
        for cut in [bytes.len() / 2, bytes.len() - 4, 40, 5] {
            fs::write(&path, &bytes[..cut]).unwrap();
            assert!(
                read_err(&path, 64, 64).starts_with("truncated or corrupt"),
                "cut at {cut}"
            );
        }
        let mut flipped = bytes.clone();
        let mid = flipped.len() / 2;
        flipped[mid] ^= 0xff;
        fs::write(&path, &flipped).unwrap();
        assert!(read_err(&path, 64, 64).starts_with("truncated or corrupt"));
        fs::write(&path, b"P5 640 480 65535\n").unwrap();
        assert_eq!(read_err(&path, 64, 64), "not a PNG file");
        fs::write(&path, b"").unwrap();
        assert_eq!(
            read_err(&path, 64, 64),
            "truncated or corrupt: the file is empty"
        );
        assert_eq!(read_err(&dir.path().join("none.png"), 64, 64), "not found");
    }
}
