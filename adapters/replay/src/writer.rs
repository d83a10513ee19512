//! [`RecordingWriter`]: writes a recording directory that [`Recording`]
//! reads back.
//!
//! [`Recording`]: crate::Recording

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use omnisurf_camera::CameraInfo;

use crate::camera::write_camera;
use crate::error::{ReplayError, ReplayErrorKind};
use crate::png16::PngScratch;
use crate::truth::TruthFrame;

/// Six-digit frame names sort in frame order only up to this many frames.
const MAX_FRAMES: usize = 1_000_000;

/// Writes a recording directory frame by frame.
///
/// A recording cut short (a crash, Ctrl-C) stays readable: each frame is
/// encoded to `NNNNNN.png.tmp`, its `frames.csv` row is written, and only
/// then is it renamed to `NNNNNN.png`; readers ignore `.tmp` files and rows
/// past the last PNG. Every call hands its bytes to the OS before it
/// returns (no user-space buffering to lose). `truth.jsonl` is created
/// only if truth is written.
#[derive(Debug)]
pub struct RecordingWriter {
    frames_dir: PathBuf,
    camera: CameraInfo,
    csv_path: PathBuf,
    csv: File,
    truth_path: PathBuf,
    truth: Option<File>,
    line: Vec<u8>,
    frames: usize,
    last_t_us: u64,
    scratch: PngScratch,
}

impl RecordingWriter {
    /// Creates `dir` and `dir/frames/`, writes `camera.toml` and the
    /// `frames.csv` header. Refuses a directory whose `frames/` already holds
    /// PNG files (the frames would mix); removes a stale `truth.jsonl`.
    pub fn create(dir: &Path, camera: &CameraInfo) -> Result<Self, ReplayError> {
        let frames_dir = dir.join("frames");
        fs::create_dir_all(&frames_dir).map_err(|e| ReplayError::io(&frames_dir, e))?;
        let existing = fs::read_dir(&frames_dir).map_err(|e| ReplayError::io(&frames_dir, e))?;
        for entry in existing {
            let path = entry.map_err(|e| ReplayError::io(&frames_dir, e))?.path();
            if path
                .extension()
                .is_some_and(|x| x.eq_ignore_ascii_case("png"))
            {
                return Err(ReplayError::new(
                    &frames_dir,
                    ReplayErrorKind::AlreadyRecorded,
                ));
            }
        }
        write_camera(camera, &dir.join("camera.toml"))?;

        let truth_path = dir.join("truth.jsonl");
        match fs::remove_file(&truth_path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(ReplayError::io(&truth_path, e))
            }
            _ => {}
        }
        let csv_path = dir.join("frames.csv");
        let mut csv = File::create(&csv_path).map_err(|e| ReplayError::io(&csv_path, e))?;
        csv.write_all(b"index,t_us\n")
            .map_err(|e| ReplayError::io(&csv_path, e))?;
        Ok(Self {
            frames_dir,
            camera: camera.clone(),
            csv_path,
            csv,
            truth_path,
            truth: None,
            line: Vec::new(),
            frames: 0,
            last_t_us: 0,
            scratch: PngScratch::default(),
        })
    }

    /// Number of frames written so far (the index the next frame gets).
    pub fn frames_written(&self) -> usize {
        self.frames
    }

    /// Writes the next frame: `width * height` depth counts in the camera's
    /// unit (0 = no reading), captured at `t_us`, which must not be before
    /// the previous frame's.
    pub fn write_frame(&mut self, pixels: &[u16], t_us: u64) -> Result<(), ReplayError> {
        let index = self.frames;
        let path = self.frames_dir.join(format!("{index:06}.png"));
        if index >= MAX_FRAMES {
            return Err(ReplayError::new(path, ReplayErrorKind::TooManyFrames));
        }
        if index > 0 && t_us < self.last_t_us {
            return Err(ReplayError::new(
                &self.csv_path,
                ReplayErrorKind::BadField {
                    field: "t_us".to_owned(),
                    reason: format!(
                        "of frame {index} is {t_us}, before the previous frame's {}",
                        self.last_t_us
                    ),
                },
            ));
        }
        let i = &self.camera.intrinsics;
        let png = self
            .scratch
            .encode(u32::from(i.width), u32::from(i.height), pixels)
            .map_err(|kind| ReplayError::new(&path, kind))?;
        let tmp = path.with_extension("png.tmp");
        fs::write(&tmp, png).map_err(|e| ReplayError::io(&tmp, e))?;

        self.line.clear();
        // Writing into a Vec cannot fail.
        let _ = writeln!(self.line, "{index},{t_us}");
        self.csv
            .write_all(&self.line)
            .map_err(|e| ReplayError::io(&self.csv_path, e))?;
        fs::rename(&tmp, &path).map_err(|e| ReplayError::io(&path, e))?;
        self.frames += 1;
        self.last_t_us = t_us;
        Ok(())
    }

    /// Appends one line to `truth.jsonl` (created on first use).
    pub fn write_truth(&mut self, frame: &TruthFrame) -> Result<(), ReplayError> {
        let path = &self.truth_path;
        frame.check().map_err(|kind| ReplayError::new(path, kind))?;
        self.line.clear();
        serde_json::to_writer(&mut self.line, frame)
            .map_err(|e| ReplayError::new(path, ReplayErrorKind::Io(e.into())))?;
        self.line.push(b'\n');
        let truth = match &mut self.truth {
            Some(truth) => truth,
            None => self
                .truth
                .insert(File::create(path).map_err(|e| ReplayError::io(path, e))?),
        };
        truth
            .write_all(&self.line)
            .map_err(|e| ReplayError::io(path, e))
    }

    /// Ends the recording and returns the number of frames written.
    ///
    /// Everything is already with the OS; this syncs `frames.csv` and
    /// `truth.jsonl` to disk so that an error there is reported.
    pub fn finish(self) -> Result<usize, ReplayError> {
        self.csv
            .sync_data()
            .map_err(|e| ReplayError::io(&self.csv_path, e))?;
        if let Some(truth) = &self.truth {
            truth
                .sync_data()
                .map_err(|e| ReplayError::io(&self.truth_path, e))?;
        }
        Ok(self.frames)
    }
}
