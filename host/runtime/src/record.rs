//! `omnisurf record`: any source to a recording directory (docs/formats.md,
//! "Recording directory"), frames with their time stamps, so that a live run
//! can be replayed and shared. Damaged frames are skipped and counted; a lost
//! source is waited for; the recording ends when the source does, or after
//! the frames asked for.

use std::path::Path;

use omnisurf_replay::{RecordingWriter, ReplayError};

use omnisurf_frames::{FrameStream, Next};

/// What a recording holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RecordSummary {
    /// Frames written.
    pub frames: usize,
    /// Frames the source gave damaged, not written.
    pub bad: usize,
    /// Times the source was lost.
    pub lost: usize,
}

/// Why a recording stopped early.
#[derive(Debug)]
#[non_exhaustive]
pub enum RecordError {
    /// Creating, writing or finishing the recording failed (the writer's
    /// error names the file).
    Write(ReplayError),
}

impl std::fmt::Display for RecordError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Write(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RecordError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Write(e) => Some(e),
        }
    }
}

/// Writes up to `limit` frames of `source` to `dir`; `on_frame` sees each.
pub fn record(
    source: &mut dyn FrameStream,
    dir: &Path,
    limit: Option<usize>,
    mut on_frame: impl FnMut(&RecordSummary),
) -> Result<RecordSummary, RecordError> {
    let camera = source.camera().clone();
    let mut writer = RecordingWriter::create(dir, &camera).map_err(RecordError::Write)?;
    let mut summary = RecordSummary::default();
    let mut buf = Vec::new();
    let want = camera.intrinsics.width as usize * camera.intrinsics.height as usize;
    while limit.is_none_or(|n| summary.frames < n) {
        match source.next(&mut buf) {
            Next::Frame(info) if buf.len() == want => {
                writer
                    .write_frame(&buf, info.t_us)
                    .map_err(RecordError::Write)?;
                summary.frames += 1;
            }
            Next::Frame(_) | Next::Bad(_) => summary.bad += 1,
            Next::Lost(_) => summary.lost += 1,
            Next::End => break,
        }
        on_frame(&summary);
    }
    writer.finish().map_err(RecordError::Write)?;
    Ok(summary)
}
