//! The frame loop: frames in order through the pipeline, events to a JSONL
//! sink, a status line every second of frames and at the end.

use std::io::Write;

use omnisurf_core::config::MAX_EVENTS;
use omnisurf_core::event::TouchEvent;
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::io::FrameInfo;
use omnisurf_core::pipeline::Pipeline;

use crate::frames::Frames;
use crate::jsonl::{Health, JsonlWriter, Status};

/// What a run did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunSummary {
    /// Frames processed.
    pub frames: u64,
    /// Frames dropped as unreadable or of the wrong size.
    pub frames_dropped: u64,
    /// Touch events produced.
    pub events: u64,
    /// `start` events.
    pub touches: u64,
    /// Zone points dropped at capacity.
    pub points_dropped: u64,
    /// Events dropped at capacity.
    pub events_dropped: u64,
}

/// Options of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RunOptions {
    /// Stop at the first bad frame instead of dropping it.
    pub strict: bool,
}

/// Runs every frame of `frames` through `pipeline`, handing each frame's
/// events to `on_events` (after they are written to `sink`, if any).
pub fn run<W: Write>(
    frames: &mut dyn Frames,
    pipeline: &mut Pipeline,
    mut sink: Option<&mut JsonlWriter<W>>,
    options: RunOptions,
    mut on_frame: impl FnMut(&Pipeline, FrameInfo, &[TouchEvent]),
) -> Result<RunSummary, String> {
    let camera = frames.camera().clone();
    let (width, height) = (camera.intrinsics.width, camera.intrinsics.height);
    let mut summary = RunSummary::default();
    let mut buf = Vec::new();
    let mut events: heapless::Vec<TouchEvent, MAX_EVENTS> = heapless::Vec::new();
    let mut last = FrameInfo { index: 0, t_us: 0 };
    let mut status_at = (0u64, 0u64);
    let io = |e: std::io::Error| format!("writing events: {e}");

    for i in 0..frames.len() {
        events.clear();
        let info = match frames.read(i, &mut buf) {
            Ok(info) => info,
            Err(e) if options.strict => return Err(e),
            Err(_) => {
                summary.frames_dropped += 1;
                continue;
            }
        };
        let frame = DepthFrame::new_checked(
            &buf,
            width,
            height,
            usize::from(width),
            camera.depth_unit_mm,
        );
        let stats = match frame.map(|f| pipeline.process(&f, info, &mut events)) {
            Ok(Ok(stats)) => stats,
            Ok(Err(e)) | Err(e) => {
                if options.strict {
                    return Err(format!("frame {i}: {e}"));
                }
                summary.frames_dropped += 1;
                continue;
            }
        };
        summary.frames += 1;
        summary.points_dropped += u64::from(stats.points_dropped);
        summary.events_dropped += u64::from(stats.events_dropped);
        summary.events += events.len() as u64;
        summary.touches += events
            .iter()
            .filter(|e| e.phase == omnisurf_core::event::Phase::Start)
            .count() as u64;
        if let Some(sink) = sink.as_deref_mut() {
            for e in &events {
                sink.event(e, stats.touches_down).map_err(io)?;
            }
            if info.t_us >= status_at.1 + 1_000_000 {
                let fps = (summary.frames - status_at.0) as f32 * 1e6
                    / (info.t_us - status_at.1).max(1) as f32;
                sink.status(&status(&summary, info, fps, Health::Ok, stats.touches_down))
                    .map_err(io)?;
                status_at = (summary.frames, info.t_us);
            }
        }
        on_frame(pipeline, info, &events);
        last = info;
    }

    // The source has ended: touches still down are cancelled.
    events.clear();
    let stats = pipeline.source_lost(last, &mut events);
    summary.events += events.len() as u64;
    if let Some(sink) = sink {
        for e in &events {
            sink.event(e, stats.touches_down).map_err(io)?;
        }
        sink.status(&status(&summary, last, 0.0, Health::Ended, 0))
            .map_err(io)?;
        sink.flush().map_err(io)?;
    }
    on_frame(pipeline, last, &events);
    Ok(summary)
}

fn status(s: &RunSummary, info: FrameInfo, fps: f32, health: Health, touches: u16) -> Status {
    Status {
        frame: info.index,
        t_us: info.t_us,
        sensor: 0,
        fps,
        health,
        frames_dropped: s.frames_dropped,
        points_dropped: s.points_dropped,
        events_dropped: s.events_dropped,
        touches,
    }
}
