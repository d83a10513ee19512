//! The frame loop: each source in a thread of its own, their frames joined
//! into time steps by time stamp (sensors are not assumed to be in lockstep),
//! each step through the sensors' detectors, the merge and the tracker, every
//! event to the outputs (JSONL, human-readable lines, the robot-controller
//! sinks). Heartbeats go out at 10 Hz per sensor, a JSONL status line every
//! second, and both at once when a source's health changes. Heartbeats keep
//! frame time for recordings; for live sources they keep the clock, so a
//! stalled or dead camera is reported while no frame arrives.

use std::sync::mpsc::{self, Receiver, RecvTimeoutError, TryRecvError};
use std::time::{Duration, Instant};

use omnisurf_camera::CameraInfo;
use omnisurf_core::config::MAX_SENSORS;
use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::frame::{DepthFrame, FrameError};
use omnisurf_core::io::FrameInfo;
use omnisurf_core::wire::Health;
use omnisurf_sinks::Output;

use crate::jsonl::Status;
use crate::outputs::{Outputs, HEARTBEAT_INTERVAL_US};
use crate::sensors::{Events, Sensors};
use omnisurf_frames::{BadFrame, FrameStream, Next};

/// JSONL status lines, every second of frame time.
pub const STATUS_INTERVAL_US: u64 = 1_000_000;
/// One entry per source, without a heap allocation per time step.
type PerSource<T> = heapless::Vec<T, MAX_SENSORS>;
/// Frames of different sensors this close in time are one step (half a
/// frame at 30 fps).
pub const STEP_WINDOW_US: u64 = 16_667;
/// How long a step waits for a live sensor whose frame is late.
const STEP_WAIT: Duration = Duration::from_millis(40);
/// A live source silent this long is reported lost and its touches cancelled.
pub const STALL_TIMEOUT: Duration = Duration::from_millis(500);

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
    /// Detections merged into another sensor's (several sensors).
    pub merged: u64,
    /// Times a source was lost (an error, or silent for `STALL_TIMEOUT`).
    pub sources_lost: u64,
}

/// Options of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RunOptions {
    /// Stop at the first bad frame instead of dropping it.
    pub strict: bool,
    /// Calibration identifier reported in heartbeats.
    pub calibration_id: u32,
}

/// One source as the loop sees it (its health is in [`Core`]'s standings).
struct Source {
    frames: Receiver<(Next, Vec<u16>)>,
    spare: mpsc::Sender<Vec<u16>>,
    camera: CameraInfo,
    live: bool,
    head: Option<(Next, Vec<u16>)>,
    ended: bool,
}

impl Source {
    fn waiting(&self) -> bool {
        self.head.is_none() && !self.ended
    }

    /// What its thread sent (`Err`: it ended); `st` is its standing.
    fn take(&mut self, st: &mut Standing, got: Result<(Next, Vec<u16>), ()>) {
        match got {
            Ok(m) => {
                st.heard = Instant::now();
                self.head = Some(m);
            }
            Err(()) => self.ended = true,
        }
    }

    fn frame_t(&self) -> Option<u64> {
        match &self.head {
            Some((Next::Frame(info), _)) => Some(info.t_us),
            _ => None,
        }
    }
}

/// Runs every source through `sensors` (source k is the sensors' k-th) until
/// every source has ended, writing events to `out` and handing each step's
/// events to `on_step`. At the end, touches still down are cancelled and a
/// last heartbeat per sensor says so. The error is what stopped it early.
pub fn run(
    sources: Vec<Box<dyn FrameStream + '_>>,
    sensors: &mut Sensors<'_>,
    out: &mut Outputs,
    options: RunOptions,
    mut on_step: impl FnMut(&Sensors<'_>, FrameInfo, &[TouchEvent]),
) -> Result<RunSummary, RunError> {
    one_per_sensor(sources.len(), sensors)?;
    std::thread::scope(|scope| {
        let mut streams = Vec::new();
        for mut source in sources {
            let (tx, frames) = mpsc::sync_channel(2);
            let (spare, spares) = mpsc::channel::<Vec<u16>>();
            let camera = source.camera().clone();
            let live = source.live();
            scope.spawn(move || loop {
                let mut buf = spares.try_recv().unwrap_or_default();
                let next = source.next(&mut buf);
                let end = next.is_end();
                if tx.send((next, buf)).is_err() || end {
                    break;
                }
            });
            streams.push(Source {
                frames,
                spare,
                camera,
                live,
                head: None,
                ended: false,
            });
        }
        Loop {
            sources: streams,
            core: Core::new(sensors, out, options, Instant::now()),
            status_at: (0, 0),
        }
        .run(&mut on_step)
    })
}

/// The sources must be the calibrated sensors, in order.
pub(crate) fn one_per_sensor(sources: usize, sensors: &Sensors<'_>) -> Result<(), RunError> {
    if sources == sensors.len() {
        return Ok(());
    }
    Err(RunError::Sources {
        sources,
        sensors: sensors.len(),
    })
}

/// A source's health and times, as heartbeats and status lines tell them.
pub(crate) struct Standing {
    pub(crate) sensor: u8,
    pub(crate) health: Health,
    /// When it last sent anything (for stalls).
    pub(crate) heard: Instant,
    /// Its last frame.
    pub(crate) last: FrameInfo,
    /// Its messages dropped before the loop saw them (remote sensors),
    /// added to its status lines' `frames_dropped`.
    pub(crate) dropped: u64,
}

/// What this loop and the fusing node's loop (`remote.rs`) share: the
/// standings of the sources, where events go, heartbeats, status lines and
/// the summary.
pub(crate) struct Core<'a, 's> {
    pub(crate) standings: Vec<Standing>,
    pub(crate) sensors: &'a mut Sensors<'s>,
    pub(crate) out: &'a mut Outputs,
    pub(crate) options: RunOptions,
    pub(crate) summary: RunSummary,
    pub(crate) events: Events,
    /// The last step.
    pub(crate) last: FrameInfo,
    /// Frame time of the last heartbeat.
    heartbeat_at: Option<u64>,
    /// Clock time of the last heartbeat.
    heartbeat_wall: Instant,
}

fn io(e: std::io::Error) -> RunError {
    RunError::Write(e)
}

/// Why a run stopped before its sources ended.
#[derive(Debug)]
#[non_exhaustive]
pub enum RunError {
    /// The sources are not one per calibrated sensor.
    Sources {
        /// Sources given.
        sources: usize,
        /// Sensors calibrated.
        sensors: usize,
    },
    /// Writing events, heartbeats or status lines failed.
    Write(std::io::Error),
    /// A source could not read a frame (strict runs only): why.
    Source(BadFrame),
    /// A frame does not fit its sensor's camera (strict runs only).
    Frame {
        /// The sensor.
        sensor: u8,
        /// The frame's index.
        index: u32,
        /// Why.
        error: FrameError,
    },
    /// A detector refused a frame (strict runs only).
    Refused {
        /// The source (0-based).
        source: usize,
        /// The frame's index.
        index: u32,
        /// Why.
        error: FrameError,
    },
    /// The fusing node could not subscribe to its sensor nodes.
    #[cfg(feature = "zenoh")]
    Subscribe(omnisurf_zenoh::Error),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Sources { sources, sensors } => write!(
                f,
                "{sources} sources for {sensors} calibrated sensors: give one --source per sensor, in order"
            ),
            Self::Write(e) => write!(f, "writing events: {e}"),
            Self::Source(e) => write!(f, "{e}"),
            #[cfg(feature = "zenoh")]
            Self::Subscribe(e) => write!(f, "{e}"),
            Self::Frame {
                sensor,
                index,
                error,
            } => write!(f, "sensor {sensor} frame {index}: {error}"),
            Self::Refused {
                source,
                index,
                error,
            } => write!(f, "source {source} frame {index}: {error}"),
        }
    }
}

impl std::error::Error for RunError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Write(e) => Some(e),
            Self::Frame { error, .. } | Self::Refused { error, .. } => Some(error),
            #[cfg(feature = "zenoh")]
            Self::Subscribe(e) => Some(e),
            Self::Source(e) => Some(e),
            Self::Sources { .. } => None,
        }
    }
}

impl<'a, 's> Core<'a, 's> {
    /// One standing per sensor, all `Ok` and heard from at `now`.
    pub(crate) fn new(
        sensors: &'a mut Sensors<'s>,
        out: &'a mut Outputs,
        options: RunOptions,
        now: Instant,
    ) -> Self {
        let standings = (0..sensors.len())
            .map(|k| Standing {
                sensor: sensors.sensor(k).unwrap_or(k as u8),
                health: Health::Ok,
                heard: now,
                last: FrameInfo { index: 0, t_us: 0 },
                dropped: 0,
            })
            .collect();
        Self {
            standings,
            sensors,
            out,
            options,
            summary: RunSummary::default(),
            events: Events::new(),
            last: FrameInfo { index: 0, t_us: 0 },
            heartbeat_at: None,
            heartbeat_wall: now,
        }
    }

    /// When the next heartbeat is due by the clock.
    fn beat_wall(&self) -> Instant {
        self.heartbeat_wall + Duration::from_micros(HEARTBEAT_INTERVAL_US)
    }

    /// Source `k` is lost: its touches are cancelled and its health said at once.
    pub(crate) fn lost(&mut self, k: usize) -> Result<(), RunError> {
        let Some(s) = self.standings.get_mut(k) else {
            return Ok(());
        };
        if s.health == Health::Lost {
            return Ok(());
        }
        s.health = Health::Lost;
        let at = FrameInfo {
            index: s.last.index,
            t_us: self.last.t_us.max(s.last.t_us),
        };
        self.summary.sources_lost += 1;
        self.events.clear();
        let down = self.sensors.sensor_lost(k, at, &mut self.events);
        self.emit(at, down)?;
        self.frame_end(at);
        self.health_changed(k, at)
    }

    /// Source `k` gave a usable frame at `info`: if it was lost, it is back.
    pub(crate) fn back(&mut self, k: usize, info: FrameInfo) -> Result<(), RunError> {
        match self.standings.get_mut(k) {
            Some(s) if s.health == Health::Lost => s.health = Health::Ok,
            _ => return Ok(()),
        }
        self.health_changed(k, info)
    }

    /// Source `k`'s health, said at once.
    pub(crate) fn health_changed(&mut self, k: usize, at: FrameInfo) -> Result<(), RunError> {
        let Some(s) = self.standings.get(k) else {
            return Ok(());
        };
        let status = self.status_of(s, at, 0.0);
        self.out.heartbeat(&status, self.options.calibration_id);
        self.out.status(&status).map_err(io)?;
        self.out.flush().map_err(io)
    }

    /// With no step for a heartbeat's interval of the clock, heartbeats go
    /// out with frame time going on with the clock.
    pub(crate) fn beat_by_clock(&mut self, now: Instant) {
        if now.duration_since(self.heartbeat_wall) < Duration::from_micros(HEARTBEAT_INTERVAL_US) {
            return;
        }
        let since = self
            .standings
            .iter()
            .map(|s| now.duration_since(s.heard))
            .min()
            .unwrap_or_default();
        let info = FrameInfo {
            t_us: self.last.t_us + since.as_micros() as u64,
            ..self.last
        };
        self.heartbeats(info, 0.0);
    }

    /// Heartbeats at step `info` if one is due by frame time.
    pub(crate) fn beat_by_step(&mut self, info: FrameInfo, fps: f32) {
        if self
            .heartbeat_at
            .is_none_or(|t| info.t_us >= t + HEARTBEAT_INTERVAL_US || info.t_us < t)
        {
            self.heartbeats(info, fps);
            self.heartbeat_at = Some(info.t_us);
        }
    }

    fn heartbeats(&mut self, info: FrameInfo, fps: f32) {
        for s in &self.standings {
            let status = self.status_of(s, info, fps);
            self.out.heartbeat(&status, self.options.calibration_id);
        }
        self.heartbeat_wall = Instant::now();
    }

    /// A JSONL status line per source.
    pub(crate) fn statuses(&mut self, info: FrameInfo, fps: f32) -> Result<(), RunError> {
        for s in &self.standings {
            let status = self.status_of(s, info, fps);
            self.out.status(&status).map_err(io)?;
        }
        Ok(())
    }

    fn status_of(&self, s: &Standing, info: FrameInfo, fps: f32) -> Status {
        let sum = &self.summary;
        Status {
            frame: info.index,
            t_us: info.t_us,
            sensor: s.sensor,
            fps,
            health: s.health,
            frames_dropped: sum.frames_dropped + s.dropped,
            points_dropped: sum.points_dropped,
            events_dropped: sum.events_dropped,
            touches: self.sensors.tracker().touches_down() as u16,
        }
    }

    /// The step's events to every output, and to the gesture recogniser.
    pub(crate) fn emit(&mut self, info: FrameInfo, touches_down: u16) -> Result<(), RunError> {
        self.summary.events += self.events.len() as u64;
        self.summary.touches += self
            .events
            .iter()
            .filter(|e| e.phase == Phase::Start)
            .count() as u64;
        for e in &self.events {
            self.out.event(e, touches_down).map_err(io)?;
        }
        self.out.gestures(info, &self.events, false).map_err(io)
    }

    /// Tells the sinks a step's events are complete (TUIO sends its bundle,
    /// uinput its report), also after cancels outside a frame.
    pub(crate) fn frame_end(&mut self, info: FrameInfo) {
        self.out.sinks.push(Output::FrameEnd {
            frame: info.index,
            t_us: info.t_us,
        });
    }

    /// Every source has ended: touches still down are cancelled.
    pub(crate) fn finish(
        &mut self,
        on_step: &mut impl FnMut(&Sensors<'_>, FrameInfo, &[TouchEvent]),
    ) -> Result<(), RunError> {
        let last = self.last;
        self.events.clear();
        let down = self.sensors.all_lost(last, &mut self.events);
        self.emit(last, down)?;
        self.out.gestures(last, &[], true).map_err(io)?;
        self.frame_end(last);
        for k in 0..self.standings.len() {
            if let Some(s) = self.standings.get_mut(k) {
                s.health = Health::Ended;
            }
            self.health_changed(k, last)?;
        }
        on_step(self.sensors, last, &self.events);
        Ok(())
    }
}

/// The state of a run.
struct Loop<'a, 's> {
    sources: Vec<Source>,
    core: Core<'a, 's>,
    /// (frames, t_us) at the last status line.
    status_at: (u64, u64),
}

/// Gives the step's buffers back to their sources' threads.
fn recycle(sources: &[Source], taken: PerSource<(usize, FrameInfo, Vec<u16>)>) {
    for (k, _, buf) in taken {
        if let Some(s) = sources.get(k) {
            let _ = s.spare.send(buf);
        }
    }
}

impl Loop<'_, '_> {
    fn run(
        mut self,
        on_step: &mut impl FnMut(&Sensors<'_>, FrameInfo, &[TouchEvent]),
    ) -> Result<RunSummary, RunError> {
        let live = self.sources.iter().any(|s| s.live);
        loop {
            if live {
                self.gather_live();
                self.watch_live()?;
            } else {
                for (s, st) in self.sources.iter_mut().zip(&mut self.core.standings) {
                    if s.waiting() {
                        let got = s.frames.recv().map_err(|_| ());
                        s.take(st, got);
                    }
                }
            }
            if self.settle()? {
                continue; // a source had news; it may have more
            }
            let ready = self
                .sources
                .iter()
                .all(|s| s.ended || s.frame_t().is_some());
            let any = self.sources.iter().any(|s| s.frame_t().is_some());
            if any && (ready || live) {
                self.step(on_step)?;
            } else if self.sources.iter().all(|s| s.ended) {
                break;
            }
        }
        self.core.finish(on_step)?;
        Ok(self.core.summary)
    }

    /// Waits (by the clock) until every live source has a frame, or one has
    /// been waiting `STEP_WAIT`, or a heartbeat is due.
    fn gather_live(&mut self) {
        let started = Instant::now();
        let beat = self.core.beat_wall();
        loop {
            for (s, st) in self.sources.iter_mut().zip(&mut self.core.standings) {
                if s.waiting() {
                    match s.frames.try_recv() {
                        Ok(m) => s.take(st, Ok(m)),
                        Err(TryRecvError::Disconnected) => s.take(st, Err(())),
                        Err(TryRecvError::Empty) => {}
                    }
                }
            }
            let waiting: PerSource<usize> = (0..self.sources.len())
                .filter(|&k| self.sources.get(k).is_some_and(Source::waiting))
                .collect();
            let have = self.sources.iter().any(|s| s.head.is_some());
            let now = Instant::now();
            if waiting.is_empty() || (have && now >= started + STEP_WAIT) || now >= beat {
                return;
            }
            let until = if have { started + STEP_WAIT } else { beat };
            match waiting.as_slice() {
                [k] => {
                    if let (Some(s), Some(st)) =
                        (self.sources.get_mut(*k), self.core.standings.get_mut(*k))
                    {
                        match s.frames.recv_timeout(until.saturating_duration_since(now)) {
                            Ok(m) => s.take(st, Ok(m)),
                            Err(RecvTimeoutError::Disconnected) => s.take(st, Err(())),
                            Err(RecvTimeoutError::Timeout) => {}
                        }
                    }
                }
                _ => std::thread::sleep(Duration::from_millis(1)),
            }
        }
    }

    /// Clock-driven duties with live sources: stalls, and heartbeats while
    /// frames do not come.
    fn watch_live(&mut self) -> Result<(), RunError> {
        let now = Instant::now();
        for k in 0..self.sources.len() {
            let stalled = self
                .sources
                .get(k)
                .is_some_and(|s| s.live && !s.ended && s.head.is_none())
                && self.core.standings.get(k).is_some_and(|s| {
                    s.health == Health::Ok && now.duration_since(s.heard) >= STALL_TIMEOUT
                });
            if stalled {
                self.core.lost(k)?;
            }
        }
        self.core.beat_by_clock(now);
        Ok(())
    }

    /// Handles heads that are not frames. Returns whether there were any.
    fn settle(&mut self) -> Result<bool, RunError> {
        let mut news = false;
        for k in 0..self.sources.len() {
            let Some(s) = self.sources.get_mut(k) else {
                continue;
            };
            if matches!(s.head, Some((Next::Frame(_), _)) | None) {
                continue;
            }
            let Some((head, buf)) = s.head.take() else {
                continue;
            };
            let _ = s.spare.send(buf);
            news = true;
            match head {
                Next::Bad(e) => {
                    if self.core.options.strict {
                        return Err(RunError::Source(e));
                    }
                    self.core.summary.frames_dropped += 1;
                }
                Next::Lost(_) => self.core.lost(k)?,
                Next::End => {
                    s.ended = true;
                    if let Some(st) = self.core.standings.get_mut(k) {
                        st.health = Health::Ended;
                    }
                }
                Next::Frame(_) => {}
            }
        }
        Ok(news)
    }

    /// One time step: the earliest frame and those within `STEP_WINDOW_US`
    /// of it, one per source.
    fn step(
        &mut self,
        on_step: &mut impl FnMut(&Sensors<'_>, FrameInfo, &[TouchEvent]),
    ) -> Result<(), RunError> {
        let Some(t0) = self.sources.iter().filter_map(Source::frame_t).min() else {
            return Ok(());
        };
        let mut taken: PerSource<(usize, FrameInfo, Vec<u16>)> = PerSource::new();
        for (k, (s, st)) in self
            .sources
            .iter_mut()
            .zip(&mut self.core.standings)
            .enumerate()
        {
            if s.frame_t().is_some_and(|t| t <= t0 + STEP_WINDOW_US) {
                if let Some((Next::Frame(info), buf)) = s.head.take() {
                    st.last = info;
                    // At most one frame per source, and Sensors takes at most MAX_SENSORS.
                    let _ = taken.push((k, info, buf));
                }
            }
        }
        let Some(&(_, first, _)) = taken.first() else {
            return Ok(());
        };
        let info = FrameInfo {
            index: first.index,
            t_us: t0,
        };
        let core = &mut self.core;
        let mut frames: PerSource<(usize, DepthFrame<'_>)> = PerSource::new();
        let mut usable: PerSource<usize> = PerSource::new();
        for (k, _, buf) in &taken {
            let (Some(s), Some(st)) = (self.sources.get(*k), core.standings.get(*k)) else {
                continue;
            };
            match s.camera.frame(buf) {
                Ok(f) => {
                    let _ = frames.push((*k, f));
                    let _ = usable.push(*k);
                }
                Err(error) if core.options.strict => {
                    return Err(RunError::Frame {
                        sensor: st.sensor,
                        index: info.index,
                        error,
                    })
                }
                Err(_) => core.summary.frames_dropped += 1,
            }
        }
        if frames.is_empty() {
            drop(frames);
            recycle(&self.sources, taken);
            return Ok(());
        }
        core.events.clear();
        let outcome = core.sensors.step(&frames, info, &mut core.events);
        drop(frames);
        let stats = match outcome {
            Ok(stats) => stats,
            Err((source, error)) => {
                // No frame of this step was usable: the tracker did not advance.
                if core.options.strict {
                    return Err(RunError::Refused {
                        source,
                        index: info.index,
                        error,
                    });
                }
                core.summary.frames_dropped += 1;
                recycle(&self.sources, taken);
                return Ok(());
            }
        };
        if let Some(&(source, error)) = stats.refused.first() {
            if core.options.strict {
                return Err(RunError::Refused {
                    source,
                    index: info.index,
                    error,
                });
            }
        }
        core.summary.frames_dropped += stats.refused.len() as u64;
        core.summary.frames += 1;
        core.summary.points_dropped += u64::from(stats.frames.points_dropped);
        core.summary.events_dropped += u64::from(stats.frames.events_dropped);
        core.summary.merged += u64::from(stats.fusion.merged);
        core.emit(info, stats.frames.touches_down)?;
        core.frame_end(info);
        for k in usable {
            core.back(k, info)?;
        }
        recycle(&self.sources, taken);
        let elapsed = info.t_us.saturating_sub(self.status_at.1);
        let fps = (core.summary.frames - self.status_at.0) as f32 * 1e6 / elapsed.max(1) as f32;
        core.beat_by_step(info, fps);
        if elapsed >= STATUS_INTERVAL_US {
            core.statuses(info, fps)?;
            self.status_at = (core.summary.frames, info.t_us);
        }
        core.last = info;
        if let Some(bar) = core
            .out
            .progress
            .as_ref()
            .filter(|_| core.summary.frames.is_multiple_of(10))
        {
            bar.set_position(core.summary.frames);
            bar.set_message(format!(
                "{fps:.1} frames/s, {} touches down, {} frames dropped",
                stats.frames.touches_down, core.summary.frames_dropped
            ));
        }
        on_step(core.sensors, info, &core.events);
        Ok(())
    }
}
/// A calibration's identifier for heartbeats: a hash of the file's bytes,
/// so a receiver can tell when the sensor was recalibrated.
pub fn calibration_id(path: &std::path::Path) -> u32 {
    let bytes = std::fs::read(path).unwrap_or_default();
    // FNV-1a.
    bytes.iter().fold(0x811c_9dc5u32, |h, &b| {
        (h ^ u32::from(b)).wrapping_mul(0x0100_0193)
    })
}
