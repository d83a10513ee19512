//! The frame loop: frames in order through the pipeline, every event to the
//! outputs (JSONL, human-readable lines, and the robot-controller sinks),
//! heartbeats at 10 Hz of frame time, a JSONL status line every second.

use std::io::Write;

use omnisurf_core::config::MAX_EVENTS;
use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::gesture::{GestureConfig, GestureEvent, Recogniser};
use omnisurf_core::io::FrameInfo;
use omnisurf_core::pipeline::Pipeline;
use omnisurf_core::surface_pipeline::TouchPipeline;
use omnisurf_core::wire::{self, Health, Heartbeat};
use omnisurf_sinks::{Output, Sinks};

use crate::frames::Frames;
use crate::gestures::{command_line, gesture_line, GestureMap};
use crate::jsonl::{JsonlWriter, Status};

/// Heartbeats to the sinks, every 100 ms of frame time.
pub const HEARTBEAT_INTERVAL_US: u64 = 100_000;
/// JSONL status lines, every second of frame time.
const STATUS_INTERVAL_US: u64 = 1_000_000;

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
    /// Calibration identifier reported in heartbeats.
    pub calibration_id: u32,
}

/// Where a run's events go. The JSONL and human-readable writers are
/// synchronous (a file or the terminal: nothing is dropped); the sinks each
/// sit behind their own bounded queue and never block the frame loop.
#[derive(Default)]
pub struct Outputs {
    /// JSONL events and status lines.
    pub jsonl: Option<JsonlWriter<Box<dyn Write>>>,
    /// One line per event, for people.
    pub human: Option<Box<dyn Write>>,
    /// Serial, CAN and TUIO sinks.
    pub sinks: Sinks,
    /// Gesture recognition, if asked for: gestures and the commands they are
    /// bound to go to every output as their own events.
    pub gestures: Option<Gestures>,
}

/// The gesture recogniser of a run and the commands its gestures map to.
pub struct Gestures {
    /// The recogniser.
    pub recogniser: Box<Recogniser>,
    /// Gesture-to-command bindings (empty: gestures only, command 0).
    pub map: GestureMap,
    next_id: u16,
}

impl Gestures {
    /// A recogniser with the default thresholds and `map`'s bindings.
    pub fn new(map: GestureMap) -> Self {
        Self {
            recogniser: Box::new(Recogniser::new(GestureConfig::default())),
            map,
            next_id: 0,
        }
    }
}

impl Outputs {
    fn event(&mut self, e: &TouchEvent, fingers: u16) -> std::io::Result<()> {
        if let Some(j) = self.jsonl.as_mut() {
            j.event(e, fingers)?;
        }
        if let Some(h) = self.human.as_mut() {
            writeln!(
                h,
                "frame {:6}  t {:9.3} s  touch {:3} {:6}  u {:7.1} v {:7.1}  ({:7.1}, {:7.1}) mm  fingers {}",
                e.frame,
                e.t_us as f64 / 1e6,
                e.id,
                e.phase.as_str(),
                e.u,
                e.v,
                e.x_mm,
                e.y_mm,
                fingers
            )?;
        }
        self.sinks.push(Output::Touch { event: *e, fingers });
        Ok(())
    }

    /// Feeds a frame's touch events to the recogniser (or, at the end, flushes
    /// it) and sends what it recognised.
    fn gestures(
        &mut self,
        info: FrameInfo,
        events: &[TouchEvent],
        end: bool,
    ) -> std::io::Result<()> {
        let Some(g) = self.gestures.as_mut() else {
            return Ok(());
        };
        let mut found: heapless::Vec<GestureEvent, MAX_EVENTS> = heapless::Vec::new();
        if end {
            g.recogniser.finish(info, &mut found);
        } else {
            g.recogniser.update(info, events, &mut found);
        }
        for e in &found {
            let command = g.map.command_for(e);
            if let Some(j) = self.jsonl.as_mut() {
                j.line(|seq| gesture_line(seq, e))?;
                if let Some(c) = &command {
                    j.line(|seq| command_line(seq, c, &g.map))?;
                }
            }
            if let Some(h) = self.human.as_mut() {
                let bound =
                    command.map_or(String::new(), |c| format!("  -> command {}", c.command));
                writeln!(
                    h,
                    "frame {:6}  gesture {} with {} finger(s) at u {:7.1} v {:7.1}{bound}",
                    e.frame,
                    e.kind().as_str(),
                    e.fingers.count,
                    e.u,
                    e.v
                )?;
            }
            let gesture = wire::Gesture::from_event(e, g.next_id, command.map_or(0, |c| c.command));
            g.next_id = g.next_id.wrapping_add(1);
            self.sinks.push(Output::Gesture {
                t_us: e.t_us,
                gesture,
            });
        }
        Ok(())
    }

    fn heartbeat(&mut self, status: &Status, calibration_id: u32) {
        let sat = |v: u64| u32::try_from(v).unwrap_or(u32::MAX);
        let heartbeat = Heartbeat {
            frame: status.frame,
            sensor: status.sensor,
            health: status.health,
            fps_centi: (status.fps * 100.0).clamp(0.0, f32::from(u16::MAX)) as u16,
            calibration_id,
            frames_dropped: sat(status.frames_dropped),
            points_dropped: sat(status.points_dropped),
            events_dropped: sat(status.events_dropped),
            sink_dropped: 0,
            touches: status.touches,
            interval_ms: (HEARTBEAT_INTERVAL_US / 1000) as u16,
        };
        self.sinks.push(Output::Heartbeat {
            t_us: status.t_us,
            heartbeat,
        });
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if let Some(j) = self.jsonl.as_mut() {
            j.flush()?;
        }
        if let Some(h) = self.human.as_mut() {
            h.flush()?;
        }
        Ok(())
    }
}

/// Runs every frame of `frames` through `pipeline`, writing its events to
/// `out` and handing each frame's events to `on_frame`. When the source ends,
/// touches still down are cancelled and a last heartbeat says so.
pub fn run(
    frames: &mut dyn Frames,
    pipeline: &mut Pipeline,
    out: &mut Outputs,
    options: RunOptions,
    on_frame: impl FnMut(&Pipeline, FrameInfo, &[TouchEvent]),
) -> Result<RunSummary, String> {
    run_pipeline(frames, pipeline, out, options, on_frame)
}

/// [`run`] for any detector-and-tracker pipeline (lateral or surface).
pub fn run_pipeline<P: TouchPipeline>(
    frames: &mut dyn Frames,
    pipeline: &mut P,
    out: &mut Outputs,
    options: RunOptions,
    mut on_frame: impl FnMut(&P, FrameInfo, &[TouchEvent]),
) -> Result<RunSummary, String> {
    let camera = frames.camera().clone();
    let (width, height) = (camera.intrinsics.width, camera.intrinsics.height);
    let mut summary = RunSummary::default();
    let mut buf = Vec::new();
    let mut events: heapless::Vec<TouchEvent, MAX_EVENTS> = heapless::Vec::new();
    let mut last = FrameInfo { index: 0, t_us: 0 };
    // (frames, t_us) at the last status line, and t_us of the last heartbeat.
    let mut status_at = (0u64, 0u64);
    let mut heartbeat_at: Option<u64> = None;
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
        summary.touches += events.iter().filter(|e| e.phase == Phase::Start).count() as u64;
        let touches_down = stats.touches_down;
        for e in &events {
            out.event(e, touches_down).map_err(io)?;
        }
        out.gestures(info, &events, false).map_err(io)?;
        out.sinks.push(Output::FrameEnd {
            frame: info.index,
            t_us: info.t_us,
        });
        let elapsed = info.t_us.saturating_sub(status_at.1);
        let fps = (summary.frames - status_at.0) as f32 * 1e6 / elapsed.max(1) as f32;
        if heartbeat_at.is_none_or(|t| info.t_us >= t + HEARTBEAT_INTERVAL_US) {
            out.heartbeat(
                &status(&summary, info, fps, Health::Ok, touches_down),
                options.calibration_id,
            );
            heartbeat_at = Some(info.t_us);
        }
        if elapsed >= STATUS_INTERVAL_US {
            if let Some(j) = out.jsonl.as_mut() {
                j.status(&status(&summary, info, fps, Health::Ok, touches_down))
                    .map_err(io)?;
            }
            status_at = (summary.frames, info.t_us);
        }
        on_frame(pipeline, info, &events);
        last = info;
    }

    // The source has ended: touches still down are cancelled.
    events.clear();
    let stats = pipeline.source_lost(last, &mut events);
    summary.events += events.len() as u64;
    for e in &events {
        out.event(e, stats.touches_down).map_err(io)?;
    }
    out.gestures(last, &events, false).map_err(io)?;
    out.gestures(last, &[], true).map_err(io)?;
    let end = status(&summary, last, 0.0, Health::Ended, 0);
    out.heartbeat(&end, options.calibration_id);
    if let Some(j) = out.jsonl.as_mut() {
        j.status(&end).map_err(io)?;
    }
    out.flush().map_err(io)?;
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
