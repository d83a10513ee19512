//! Reading a recording directory:
//!
//! ```text
//! DIR/camera.toml        intrinsics and depth unit (see `camera`)
//! DIR/frames/000000.png  16-bit grayscale depth; frame index = position in
//!                        the sorted list of frames/*.png
//! DIR/frames.csv         optional index,t_us; else 30 fps is assumed
//! DIR/truth.jsonl        optional ground truth (see `truth`)
//! ```

use std::fs;
use std::path::{Path, PathBuf};

use omnisurf_camera::CameraInfo;

use crate::camera::read_camera;
use crate::csv;
use crate::error::{ReplayError, ReplayErrorKind};
use crate::png16::read_png16;
use crate::truth::{read_truth, TruthFrame};

/// The frame time assumed without `frames.csv`: `index * 1e6 / 30` µs,
/// rounded to the nearest microsecond.
pub fn default_t_us(index: usize) -> u64 {
    let index = u64::try_from(index).unwrap_or(u64::MAX);
    index.saturating_mul(1_000_000).saturating_add(15) / 30
}

/// A recording directory opened for reading.
///
/// Opening validates `camera.toml` (fields present, of the right type,
/// positive where they must be, `Intrinsics::new_checked`), lists the
/// frames and reads `frames.csv`; frames themselves are decoded one at a
/// time by [`Recording::read_frame`].
#[derive(Debug, Clone)]
pub struct Recording {
    dir: PathBuf,
    camera: CameraInfo,
    frames: Vec<PathBuf>,
    t_us: Vec<u64>,
}

impl Recording {
    /// Opens `dir`. A missing `frames/` or one without PNG files is an error
    /// naming the directory.
    pub fn open(dir: &Path) -> Result<Self, ReplayError> {
        let camera = read_camera(&dir.join("camera.toml"))?;
        let frames = list_frames(dir)?;
        let csv_path = dir.join("frames.csv");
        let t_us = match fs::read_to_string(&csv_path) {
            Ok(text) => parse_frames_csv(&text, frames.len())
                .map_err(|kind| ReplayError::new(&csv_path, kind))?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                (0..frames.len()).map(default_t_us).collect()
            }
            Err(e) => return Err(ReplayError::io(&csv_path, e)),
        };
        Ok(Self {
            dir: dir.to_owned(),
            camera,
            frames,
            t_us,
        })
    }

    /// The directory this recording was opened from.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The camera from `camera.toml`.
    pub fn camera(&self) -> &CameraInfo {
        &self.camera
    }

    /// Number of frames (PNG files in `frames/`).
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Always false for an opened recording (`open` refuses an empty one);
    /// here because `len` is.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The PNG file of frame `index`.
    pub fn frame_path(&self, index: usize) -> Option<&Path> {
        self.frames.get(index).map(PathBuf::as_path)
    }

    /// Capture time of frame `index` in µs, from `frames.csv` or the 30 fps
    /// default. An index past the end gets the 30 fps default.
    pub fn t_us(&self, index: usize) -> u64 {
        self.t_us
            .get(index)
            .copied()
            .unwrap_or_else(|| default_t_us(index))
    }

    /// Decodes frame `index` into `buf`, resized to width x height; the
    /// buffer's allocation is reused from call to call.
    ///
    /// Errors (each naming the PNG file): not a PNG; not 16-bit grayscale
    /// (with the colour type and bit depth found); a size other than the
    /// camera's (both sizes given); truncated or corrupt data.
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
        let i = &self.camera.intrinsics;
        read_png16(path, u32::from(i.width), u32::from(i.height), buf)
    }

    /// The ground truth from `truth.jsonl`, or `None` when there is none.
    pub fn truth(&self) -> Result<Option<Vec<TruthFrame>>, ReplayError> {
        let path = self.dir.join("truth.jsonl");
        match read_truth(&path) {
            Ok(frames) => Ok(Some(frames)),
            Err(ReplayError {
                kind: ReplayErrorKind::NotFound,
                ..
            }) => Ok(None),
            Err(e) => Err(e),
        }
    }
}

/// `dir/frames/*.png` in sorted order.
fn list_frames(dir: &Path) -> Result<Vec<PathBuf>, ReplayError> {
    let frames_dir = dir.join("frames");
    let entries = match fs::read_dir(&frames_dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(ReplayError::new(dir, ReplayErrorKind::NoFramesDir));
        }
        Err(e) => return Err(ReplayError::io(&frames_dir, e)),
    };
    let mut frames = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| ReplayError::io(&frames_dir, e))?.path();
        let is_png = path
            .extension()
            .is_some_and(|x| x.eq_ignore_ascii_case("png"));
        if is_png && path.is_file() {
            frames.push(path);
        }
    }
    if frames.is_empty() {
        return Err(ReplayError::new(&frames_dir, ReplayErrorKind::NoFrames));
    }
    frames.sort();
    Ok(frames)
}

/// The time of each of `count` frames from `frames.csv`.
///
/// Every frame needs exactly one row, rows may come in any order, and
/// times must not go backwards from one frame to the next: the tracker
/// divides by the time step, and a recording that breaks these rules was
/// damaged or edited by hand, which is better said than guessed around.
/// Rows for frames past the last PNG are ignored (see `RecordingWriter`).
fn parse_frames_csv(text: &str, count: usize) -> Result<Vec<u64>, ReplayErrorKind> {
    // (t_us, line) for each frame.
    let mut rows: Vec<Option<(u64, usize)>> = vec![None; count];
    for (line, row) in csv::data_lines(text) {
        let [index, t_us] = csv::fields::<2>(line, row, "index,t_us")?;
        let index: usize = csv::integer(line, "index", index)?;
        let t_us: u64 = csv::integer(line, "t_us", t_us)?;
        let fail = |reason| ReplayErrorKind::Line {
            line,
            field: Some("index"),
            reason,
        };
        match rows.get_mut(index) {
            // A row past the last PNG: the recording was cut short between
            // writing a row and its frame, or trimmed by hand.
            None => {}
            Some(Some((_, first))) => {
                return Err(fail(format!(
                    "frame {index} already has a row (line {first})"
                )))
            }
            Some(slot) => *slot = Some((t_us, line)),
        }
    }
    let mut times = Vec::with_capacity(count);
    let mut previous: Option<u64> = None;
    for (index, row) in rows.into_iter().enumerate() {
        let (t_us, line) = row.ok_or(ReplayErrorKind::MissingRow(index))?;
        if let Some(before) = previous.filter(|&before| t_us < before) {
            return Err(ReplayErrorKind::Line {
                line,
                field: Some("t_us"),
                reason: format!(
                    "time goes backwards: frame {index} at {t_us} is before frame {} at {before}",
                    index - 1
                ),
            });
        }
        previous = Some(t_us);
        times.push(t_us);
    }
    Ok(times)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn csv_err(text: &str, count: usize) -> String {
        parse_frames_csv(text, count)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    }

    #[test]
    fn default_times_are_30_fps_rounded() {
        assert_eq!(default_t_us(0), 0);
        assert_eq!(default_t_us(1), 33_333);
        assert_eq!(default_t_us(2), 66_667);
        assert_eq!(default_t_us(7), 233_333);
        assert_eq!(default_t_us(30), 1_000_000);
    }

    #[test]
    fn frames_csv_rows_in_any_order() {
        assert_eq!(
            parse_frames_csv("index,t_us\n1,40\n0,10\n2,40\n", 3).unwrap(),
            [10, 40, 40]
        );
    }

    #[test]
    fn rows_past_the_last_frame_are_ignored() {
        assert_eq!(parse_frames_csv("0,0\n1,10\n2,20\n", 2).unwrap(), [0, 10]);
    }

    #[test]
    fn frames_csv_errors_name_line_and_field() {
        assert_eq!(
            csv_err("0,0\n1,abc\n", 2),
            "line 2, field `t_us`: not a non-negative integer: \"abc\""
        );
        assert_eq!(
            csv_err("0,0\n1\n", 2),
            "line 2: expected 2 fields (index,t_us), found 1"
        );
        assert_eq!(
            csv_err("0,0\n0,10\n", 2),
            "line 2, field `index`: frame 0 already has a row (line 1)"
        );
        assert_eq!(csv_err("index,t_us\n0,0\n", 2), "no row for frame 1");
        assert_eq!(
            csv_err("0,50\n1,10\n", 2),
            "line 2, field `t_us`: time goes backwards: frame 1 at 10 is before frame 0 at 50"
        );
    }
}
