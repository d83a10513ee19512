//! libfreenect "fakenect" dumps, as written by `fakenect-record`:
//!
//! ```text
//! DIR/INDEX.txt                 one file name per line, in capture order
//! DIR/d-<walltime>-<ts>.pgm     "P5 640 480 65535\n" + 640x480 u16 raw 11-bit
//!                               Kinect v1 disparity, LITTLE-endian (the raw
//!                               driver buffer, not big-endian as PGM wants)
//! DIR/r-*.ppm, DIR/a-*.dump     colour and accelerometer, ignored
//! DIR/camera.toml               optional (ours, not fakenect's): overrides
//!                               the default intrinsics
//! ```
//!
//! Frames are converted to millimetres (depth unit 1 mm) through a 2048-entry
//! table, so decoding is one lookup per pixel.

use std::fs::{self, File};
use std::io::{self, Read};
use std::path::{Path, PathBuf};

use omnisurf_camera::CameraInfo;
use omnisurf_core::camera::Intrinsics;

use crate::camera::read_camera;
use crate::error::{ReplayError, ReplayErrorKind};

/// The raw disparity value that means "no reading".
pub const KINECT_NO_READING: u16 = 2047;

/// Readings at or beyond this distance are dropped as no reading.
const MAX_DEPTH_MM: f64 = 10_000.0;

/// Converts one raw Kinect v1 disparity to millimetres, `0` for no reading.
///
/// The formula is the OpenKinect one (OpenKinect wiki, "Imaging
/// Information"; also ROS `kinect_node` and libfreenect's
/// `examples/glpclview.c`): `depth_m = 1 / (raw * -0.0030711016 + 3.3309495161)`.
/// It is only meaningful for raw < 2047; results that are not positive
/// (raw >= 1085) or reach 10 m (raw >= 1053) are dropped.
pub fn disparity_to_mm(raw: u16) -> u16 {
    if raw >= KINECT_NO_READING {
        return 0;
    }
    let denominator = f64::from(raw) * -0.003_071_101_6 + 3.330_949_516_1;
    let mm = 1000.0 / denominator;
    if denominator > 0.0 && mm < MAX_DEPTH_MM {
        // mm is in (300, 10000), so the cast cannot truncate.
        mm.round() as u16
    } else {
        0
    }
}

/// The Kinect v1 depth camera (640x480) with the intrinsics libfreenect's
/// `examples/glpclview.c` uses, "from a combination of the ros kinect_node
/// wiki, and nicolas burrus' posts": fx 594.21, fy 591.04, cx 339.5,
/// cy 242.7 (rounded from Nicolas Burrus's Kinect calibration, fx_d
/// 594.214, fy_d 591.041, cx_d 339.308, cy_d 242.739), no distortion.
/// Depth unit 1 mm, as [`Fakenect`] converts frames to millimetres.
pub fn kinect_v1_camera() -> CameraInfo {
    CameraInfo {
        intrinsics: Intrinsics::pinhole(640, 480, 594.21, 591.04, 339.5, 242.7),
        depth_unit_mm: 1.0,
        name: Some("Kinect v1 (libfreenect defaults)".to_owned()),
    }
}

/// A fakenect dump opened for reading.
#[derive(Clone)]
pub struct Fakenect {
    dir: PathBuf,
    camera: CameraInfo,
    frames: Vec<PathBuf>,
    t_us: Vec<u64>,
    /// `disparity_to_mm` for every 11-bit raw value.
    to_mm: Vec<u16>,
}

impl Fakenect {
    /// Opens `dir`: reads `INDEX.txt` (keeping only `d-*.pgm` lines) and the
    /// optional `camera.toml`, whose `depth_unit_mm` must be 1 because
    /// frames are converted to millimetres.
    pub fn open(dir: &Path) -> Result<Self, ReplayError> {
        let index_path = dir.join("INDEX.txt");
        let text = fs::read_to_string(&index_path).map_err(|e| ReplayError::io(&index_path, e))?;
        let (names, walltimes) =
            parse_index(&text).map_err(|kind| ReplayError::new(&index_path, kind))?;
        let camera = load_camera(&dir.join("camera.toml"))?;
        Ok(Self {
            dir: dir.to_owned(),
            camera,
            frames: names.iter().map(|n| dir.join(n)).collect(),
            t_us: relative_times(&walltimes),
            to_mm: (0..=KINECT_NO_READING).map(disparity_to_mm).collect(),
        })
    }

    /// The camera: [`kinect_v1_camera`] or the dump's `camera.toml`.
    pub fn camera(&self) -> &CameraInfo {
        &self.camera
    }

    /// Number of depth frames listed in `INDEX.txt`.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Always false for an opened dump (`open` refuses one without depth
    /// frames); here because `len` is.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The PGM file of frame `index`.
    pub fn frame_path(&self, index: usize) -> Option<&Path> {
        self.frames.get(index).map(PathBuf::as_path)
    }

    /// Capture time of frame `index`: the wall-clock time in its file name,
    /// in µs after the first frame's. Never decreases (a wall clock stepped
    /// back repeats the previous time); past the end, the last time.
    pub fn t_us(&self, index: usize) -> u64 {
        self.t_us
            .get(index)
            .or(self.t_us.last())
            .copied()
            .unwrap_or(0)
    }

    /// Decodes frame `index` into `buf` (resized to width x height), in mm.
    ///
    /// Errors, naming the PGM file: a header other than `P5 <w> <h> 65535`,
    /// a size other than the camera's, more or fewer pixel bytes than
    /// width x height x 2.
    pub fn read_frame(&self, index: usize, buf: &mut Vec<u16>) -> Result<(), ReplayError> {
        let path = self.frame_path(index).ok_or_else(|| {
            ReplayError::new(
                &self.dir,
                ReplayErrorKind::NoSuchFrame {
                    index,
                    len: self.len(),
                },
            )
        })?;
        self.read_pgm(path, buf)
            .map_err(|kind| ReplayError::new(path, kind))
    }

    fn read_pgm(&self, path: &Path, buf: &mut Vec<u16>) -> Result<(), ReplayErrorKind> {
        let io_error = |e| ReplayError::io(path, e).kind;
        let mut file = File::open(path).map_err(io_error)?;
        let file_len = file.metadata().map_err(io_error)?.len();
        // A fixed buffer on the stack: no allocation per frame.
        let mut chunk = [0u8; 32 * 1024];
        let n = read_full(&mut file, &mut chunk).map_err(io_error)?;
        let head = chunk.get(..n).unwrap_or_default();
        let header = parse_header(head)?;
        let i = &self.camera.intrinsics;
        let expected_size = (u32::from(i.width), u32::from(i.height));
        if (header.width, header.height) != expected_size {
            return Err(ReplayErrorKind::WrongSize {
                expected: expected_size,
                found: (header.width, header.height),
            });
        }
        let pixels = self.camera.pixel_count();
        let expected = 2 * pixels as u64;
        let found = file_len.saturating_sub(header.len as u64);
        if found != expected {
            return Err(ReplayErrorKind::DataLength { expected, found });
        }

        buf.clear();
        buf.reserve(pixels);
        let mut carry = None;
        let mut data = head.get(header.len..).unwrap_or_default();
        let mut read = 0u64;
        loop {
            read += data.len() as u64;
            if read > expected {
                break; // the file grew while being read; reported below
            }
            self.convert(data, &mut carry, buf);
            let n = read_full(&mut file, &mut chunk).map_err(io_error)?;
            if n == 0 {
                break;
            }
            data = chunk.get(..n).unwrap_or_default();
        }
        if read != expected {
            return Err(ReplayErrorKind::DataLength {
                expected,
                found: read,
            });
        }
        Ok(())
    }

    /// Appends the millimetre values of little-endian raw samples in `data`;
    /// `carry` holds an odd byte left from the previous chunk (the 17-byte
    /// header makes every chunk boundary fall mid-sample).
    fn convert(&self, mut data: &[u8], carry: &mut Option<u8>, out: &mut Vec<u16>) {
        let mm = |lo: u8, hi: u8| {
            self.to_mm
                .get(usize::from(u16::from_le_bytes([lo, hi])))
                .copied()
                .unwrap_or(0)
        };
        if let Some(lo) = carry.take() {
            match data.split_first() {
                Some((&hi, rest)) => {
                    out.push(mm(lo, hi));
                    data = rest;
                }
                None => {
                    *carry = Some(lo);
                    return;
                }
            }
        }
        let samples = data.chunks_exact(2);
        if let [odd] = *samples.remainder() {
            *carry = Some(odd);
        }
        out.extend(samples.map(|s| match *s {
            [lo, hi] => mm(lo, hi),
            _ => 0,
        }));
    }
}

impl std::fmt::Debug for Fakenect {
    /// Leaves out the 2048-entry conversion table.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fakenect")
            .field("dir", &self.dir)
            .field("camera", &self.camera)
            .field("frames", &self.frames.len())
            .finish_non_exhaustive()
    }
}

fn load_camera(path: &Path) -> Result<CameraInfo, ReplayError> {
    let camera = match read_camera(path) {
        Ok(camera) => camera,
        Err(ReplayError {
            kind: ReplayErrorKind::NotFound,
            ..
        }) => return Ok(kinect_v1_camera()),
        Err(e) => return Err(e),
    };
    if camera.depth_unit_mm != 1.0 {
        return Err(ReplayError::new(
            path,
            ReplayErrorKind::BadField {
                field: "depth_unit_mm".to_owned(),
                reason: format!(
                    "must be 1 for a fakenect dump (frames are converted to mm), found {}",
                    camera.depth_unit_mm
                ),
            },
        ));
    }
    Ok(camera)
}

/// The depth file names of `INDEX.txt` and the wall-clock time (µs since
/// the epoch) in each name.
fn parse_index(text: &str) -> Result<(Vec<String>, Vec<u64>), ReplayErrorKind> {
    let mut names = Vec::new();
    let mut times = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let name = line.trim();
        if !(name.starts_with("d-") && name.ends_with(".pgm")) {
            continue; // r-*.ppm, a-*.dump, blank lines
        }
        let t = walltime_us(name).ok_or_else(|| ReplayErrorKind::Line {
            line: i + 1,
            field: None,
            reason: format!("{name:?} is not d-<seconds>.<fraction>-<timestamp>.pgm"),
        })?;
        names.push(name.to_owned());
        times.push(t);
    }
    if names.is_empty() {
        return Err(ReplayErrorKind::NoFrames);
    }
    Ok((names, times))
}

/// The `<walltime>` of `d-<walltime>-<timestamp>.pgm` in µs, parsed as a
/// decimal (not a float) so that times are exact; digits past the sixth
/// decimal are dropped.
fn walltime_us(name: &str) -> Option<u64> {
    let stem = name.strip_prefix("d-")?.strip_suffix(".pgm")?;
    let (walltime, timestamp) = stem.rsplit_once('-')?;
    if timestamp.is_empty() || !timestamp.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let (secs, frac) = walltime.split_once('.').unwrap_or((walltime, ""));
    let all_digits = |s: &str| s.bytes().all(|b| b.is_ascii_digit());
    if secs.is_empty() || !all_digits(secs) || !all_digits(frac) {
        return None;
    }
    let mut micros = 0u64;
    for position in 0..6 {
        let digit = frac
            .as_bytes()
            .get(position)
            .map_or(0, |b| u64::from(b - b'0'));
        micros = micros * 10 + digit;
    }
    secs.parse::<u64>()
        .ok()?
        .checked_mul(1_000_000)?
        .checked_add(micros)
}

/// Times relative to the first, never decreasing.
fn relative_times(walltimes: &[u64]) -> Vec<u64> {
    let first = walltimes.first().copied().unwrap_or(0);
    let mut latest = 0;
    walltimes
        .iter()
        .map(|&t| {
            latest = latest.max(t.saturating_sub(first));
            latest
        })
        .collect()
}

struct Header {
    width: u32,
    height: u32,
    /// Bytes up to and including the single whitespace after maxval.
    len: usize,
}

/// Parses `P5 <width> <height> 65535` and the one whitespace byte that ends
/// a PGM header.
fn parse_header(bytes: &[u8]) -> Result<Header, ReplayErrorKind> {
    let shown = || {
        let line = bytes.split(|&b| b == b'\n').next().unwrap_or_default();
        let line = line.get(..40).unwrap_or(line);
        format!(
            "expected header \"P5 640 480 65535\", found {:?}",
            String::from_utf8_lossy(line)
        )
    };
    let mut pos = 0;
    let mut token = || -> Option<&[u8]> {
        while bytes.get(pos)?.is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        while bytes.get(pos).is_some_and(|b| !b.is_ascii_whitespace()) {
            pos += 1;
        }
        bytes.get(start..pos)
    };
    let number = |t: Option<&[u8]>| -> Option<u32> { std::str::from_utf8(t?).ok()?.parse().ok() };
    if token() != Some(b"P5".as_slice()) {
        return Err(ReplayErrorKind::BadHeader(shown()));
    }
    let (width, height, maxval) = (number(token()), number(token()), number(token()));
    let (Some(width), Some(height), Some(65535)) = (width, height, maxval) else {
        return Err(ReplayErrorKind::BadHeader(shown()));
    };
    if !bytes.get(pos).is_some_and(u8::is_ascii_whitespace) {
        return Err(ReplayErrorKind::BadHeader(shown()));
    }
    Ok(Header {
        width,
        height,
        len: pos + 1,
    })
}

/// Reads until `buf` is full or the file ends; returns the bytes read.
fn read_full(file: &mut File, buf: &mut [u8]) -> io::Result<usize> {
    let mut filled = 0;
    while let Some(rest) = buf.get_mut(filled..) {
        if rest.is_empty() {
            break;
        }
        match file.read(rest) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn disparity_formula() {
        // 1000 / (600 * -0.0030711016 + 3.3309495161) = 671.91
        assert_eq!(disparity_to_mm(600), 672);
        assert_eq!(disparity_to_mm(0), 300);
        assert_eq!(disparity_to_mm(1052), 9985);
        assert_eq!(disparity_to_mm(1053), 0, "10.3 m is past the range");
        assert_eq!(disparity_to_mm(1085), 0, "negative depth");
        assert_eq!(disparity_to_mm(2046), 0);
        assert_eq!(disparity_to_mm(KINECT_NO_READING), 0);
        assert_eq!(disparity_to_mm(u16::MAX), 0);
    }

    #[test]
    fn walltimes_parse_exactly() {
        assert_eq!(
            walltime_us("d-1294269588.592318-1234567.pgm"),
            Some(1_294_269_588_592_318)
        );
        assert_eq!(walltime_us("d-12.5-0.pgm"), Some(12_500_000));
        assert_eq!(walltime_us("d-12.12345678-0.pgm"), Some(12_123_456));
        assert_eq!(walltime_us("d-12-7.pgm"), Some(12_000_000));
        assert_eq!(walltime_us("d-abc-7.pgm"), None);
        assert_eq!(walltime_us("d-1.5.pgm"), None);
        assert_eq!(walltime_us("d-1.5-.pgm"), None);
        assert_eq!(walltime_us("d--1.5-3.pgm"), None);
    }

    #[test]
    fn times_never_go_back() {
        assert_eq!(relative_times(&[100, 150, 120, 200]), [0, 50, 50, 100]);
    }

    #[test]
    fn index_keeps_depth_lines_only() {
        let (names, _) =
            parse_index("r-1.0-1.ppm\nd-1.0-2.pgm\na-1.0-2.dump\n\nd-1.5-3.pgm\n").unwrap();
        assert_eq!(names, ["d-1.0-2.pgm", "d-1.5-3.pgm"]);
        let e = parse_index("r-1.0-1.ppm\n").err().unwrap();
        assert!(matches!(e, ReplayErrorKind::NoFrames));
        let e = parse_index("d-1.0-2.pgm\nd-x-2.pgm\n").err().unwrap();
        assert_eq!(
            e.to_string(),
            "line 2: \"d-x-2.pgm\" is not d-<seconds>.<fraction>-<timestamp>.pgm"
        );
    }

    #[test]
    fn headers() {
        let h = parse_header(b"P5 640 480 65535\n\x01\x02").unwrap();
        assert_eq!((h.width, h.height, h.len), (640, 480, 17));
        let h = parse_header(b"P5\n4 3\n65535 ").unwrap();
        assert_eq!((h.width, h.height, h.len), (4, 3, 13));
        for bad in [
            &b"P6 640 480 65535\n"[..],
            b"P5 640 480 255\n",
            b"P5 640 480",
            b"P5 x 480 65535\n",
            b"",
        ] {
            assert!(
                matches!(parse_header(bad), Err(ReplayErrorKind::BadHeader(_))),
                "{bad:?}"
            );
        }
        let e = parse_header(b"P6 640 480 255\nxx").err().unwrap();
        assert_eq!(
            e.to_string(),
            "not a fakenect depth PGM: expected header \"P5 640 480 65535\", found \"P6 640 480 255\""
        );
    }
}
