//! `omnisurf record`: any source to a recording directory (docs/formats.md,
//! "Recording directory"), frames with their time stamps, so that a live run
//! can be replayed and shared. Damaged frames are skipped and counted; a lost
//! source is waited for; the recording ends when the source does, or after
//! the frames asked for.

use std::path::Path;

use omnisurf_replay::RecordingWriter;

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

/// Writes up to `limit` frames of `source` to `dir`; `on_frame` sees each.
pub fn record(
    source: &mut dyn FrameStream,
    dir: &Path,
    limit: Option<usize>,
    mut on_frame: impl FnMut(&RecordSummary),
) -> Result<RecordSummary, String> {
    let camera = source.camera().clone();
    let mut writer = RecordingWriter::create(dir, &camera).map_err(|e| e.to_string())?;
    let mut summary = RecordSummary::default();
    let mut buf = Vec::new();
    let want = camera.intrinsics.width as usize * camera.intrinsics.height as usize;
    while limit.is_none_or(|n| summary.frames < n) {
        match source.next(&mut buf) {
            Next::Frame(info) if buf.len() == want => {
                writer
                    .write_frame(&buf, info.t_us)
                    .map_err(|e| e.to_string())?;
                summary.frames += 1;
            }
            Next::Frame(_) | Next::Bad(_) => summary.bad += 1,
            Next::Lost(_) => summary.lost += 1,
            Next::End => break,
        }
        on_frame(&summary);
    }
    writer.finish().map_err(|e| e.to_string())?;
    Ok(summary)
}
