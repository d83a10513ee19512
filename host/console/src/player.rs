//! The console's frame loop: the source read through the same run loop as
//! `omnisurf run` (detector, tracker), with a recording held, stepped or
//! played at its own pace on the page's say, and every frame and step
//! handed to the shared [`View`].

use std::path::PathBuf;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use omnisurf_camera::CameraInfo;

use super::guide::Guide;
use super::message::Control;
use super::view::View;
use omnisurf_frames::{FrameStream, Next};
use omnisurf_runtime::outputs::Outputs;
use omnisurf_runtime::run::{run, RunOptions};
use omnisurf_runtime::sensors::Sensors;

/// A recording's frames further apart than this are shown this far apart.
const MAX_GAP: Duration = Duration::from_secs(1);
/// A paced recording this far behind its schedule starts a new one.
const MAX_LATE: Duration = Duration::from_millis(100);

/// Playback as the page sets it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Playback {
    /// Held at the frame shown.
    pub paused: bool,
    /// Steps asked so far (each source reads one frame a step while
    /// paused).
    pub steps: u64,
    /// Whether the source can be held at all (a recording, not a camera).
    pub pausable: bool,
}

/// What the frame loop and the server share.
pub struct Shared {
    view: Mutex<View>,
    playback: Mutex<Playback>,
    wake: Condvar,
    /// The guided calibration, when `--out` was given.
    guide: Mutex<Option<Guide>>,
    /// The calibration the guide saved, once the frame loop detects with it.
    calibrated: Mutex<Option<Calibrated>>,
}

/// What the page is told of a calibration the console took after it
/// started (the guide's, saved).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Calibrated {
    /// Its method, as the page names it.
    pub method: &'static str,
    /// Each sensor's id, in source order.
    pub ids: Vec<u8>,
}

/// How [`play`] stopped.
pub enum Played<'a> {
    /// The sources ended, or the frame loop failed (the view says it).
    Ended,
    /// The guide saved a calibration (its file): the source, read up to
    /// the frame on which it was saved, is to go on through its detector
    /// ([`resume`]).
    Saved(PathBuf, Vec<Controlled<'a>>),
}

/// Locks a mutex; a thread that panicked while holding it left data that is
/// still only counters and pictures, so the lock is taken anyway.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl Shared {
    /// A view of `cameras`, one per sensor in source order; `pausable`
    /// for recordings.
    pub fn new(cameras: &[&CameraInfo], pausable: bool) -> Self {
        let sizes: Vec<((u32, u32), f32)> = cameras
            .iter()
            .map(|c| {
                (
                    (
                        u32::from(c.intrinsics.width),
                        u32::from(c.intrinsics.height),
                    ),
                    c.depth_unit_mm,
                )
            })
            .collect();
        Self {
            view: Mutex::new(View::new(&sizes)),
            playback: Mutex::new(Playback {
                pausable,
                ..Playback::default()
            }),
            wake: Condvar::new(),
            guide: Mutex::new(None),
            calibrated: Mutex::new(None),
        }
    }

    /// The calibration taken after the start, if any.
    pub fn calibrated(&self) -> Option<Calibrated> {
        lock(&self.calibrated).clone()
    }

    /// The frame loop detects with `c` now.
    pub fn set_calibrated(&self, c: Calibrated) {
        *lock(&self.calibrated) = Some(c);
    }

    /// The guided calibration, set once before the frame loop starts.
    pub fn set_guide(&self, guide: Guide) {
        *lock(&self.guide) = Some(guide);
    }

    /// The guide, locked (`None` inside without `--out`).
    pub fn guide(&self) -> MutexGuard<'_, Option<Guide>> {
        lock(&self.guide)
    }

    /// Hands a frame to the guide, and starts a fit it asks for.
    fn guide_frame(self: &Arc<Self>, pixels: &[u16], t_us: u64) {
        {
            let mut guide = self.guide();
            let Some(g) = guide.as_mut() else { return };
            if let Err(e) = g.frame(pixels, t_us) {
                self.view().status.error = Some(format!("recording the session: {e}"));
            }
        }
        self.start_fit();
    }

    /// Starts the fit the guide asks for (after the last target, or L
    /// moved after a fit), if any, on a thread of its own, so frames and
    /// pages are not held up by it.
    pub fn start_fit(self: &Arc<Self>) {
        let job = {
            let mut guide = self.guide();
            let Some(g) = guide.as_mut() else { return };
            let job = g.fit_job();
            if let Some(job) = &job {
                g.fitting(job);
            }
            job
        };
        if let Some(job) = job {
            let shared = Arc::clone(self);
            std::thread::spawn(move || {
                let result = job.run();
                if let Some(g) = shared.guide().as_mut() {
                    g.fitted(result);
                }
            });
        }
    }

    /// The view, locked.
    pub fn view(&self) -> MutexGuard<'_, View> {
        lock(&self.view)
    }

    /// The playback state.
    pub fn playback(&self) -> Playback {
        *lock(&self.playback)
    }

    /// Applies a control message; a camera cannot be held.
    pub fn control(&self, c: Control) -> Result<Playback, ControlError> {
        let mut p = lock(&self.playback);
        if !p.pausable {
            return Err(ControlError::Live);
        }
        match c {
            Control::Pause => p.paused = true,
            Control::Play => p.paused = false,
            Control::Step => {
                p.paused = true;
                p.steps = p.steps.saturating_add(1);
            }
        }
        self.wake.notify_all();
        Ok(*p)
    }

    /// Blocks while paused with no step asked that a source which took
    /// `taken` steps has not taken; returns whether this frame is a step
    /// (then it is not paced).
    fn wait_turn(&self, taken: &mut u64) -> bool {
        let mut p = lock(&self.playback);
        loop {
            if !p.paused {
                *taken = p.steps;
                return false;
            }
            if *taken < p.steps {
                *taken += 1;
                return true;
            }
            p = self
                .wake
                .wait(p)
                .unwrap_or_else(std::sync::PoisonError::into_inner);
        }
    }
}

/// A source read under the page's playback control. A recording is paced
/// by its time stamps, each frame due one frame interval after the one
/// before; after a pause the schedule starts again, so it does not rush.
pub struct Controlled<'a> {
    inner: Box<dyn FrameStream + 'a>,
    shared: Arc<Shared>,
    /// The sensor's place in source order.
    k: usize,
    /// Steps taken while paused.
    taken: u64,
    pace: bool,
    /// When the last frame was due, and its time stamp.
    last: Option<(Instant, u64)>,
}

impl<'a> Controlled<'a> {
    /// `inner`, the `k`th source, under `shared`'s playback; recordings
    /// are paced.
    pub fn new(inner: Box<dyn FrameStream + 'a>, shared: Arc<Shared>, k: usize) -> Self {
        let pace = !inner.live();
        let taken = shared.playback().steps;
        Self {
            inner,
            shared,
            k,
            taken,
            pace,
            last: None,
        }
    }
}

impl FrameStream for Controlled<'_> {
    fn camera(&self) -> &CameraInfo {
        self.inner.camera()
    }

    fn next(&mut self, buf: &mut Vec<u16>) -> Next {
        let step = self.shared.wait_turn(&mut self.taken);
        let next = self.inner.next(buf);
        if let Next::Frame(info) = &next {
            let now = Instant::now();
            let due = match (self.pace, step, self.last) {
                (true, false, Some((previous, t))) => {
                    let due =
                        previous + Duration::from_micros(info.t_us.saturating_sub(t)).min(MAX_GAP);
                    // Far behind (after a pause or a step): a new schedule from now.
                    if due + MAX_LATE < now {
                        now
                    } else {
                        due
                    }
                }
                _ => now,
            };
            if let Some(wait) = due.checked_duration_since(now) {
                std::thread::sleep(wait);
            }
            self.last = Some((due, info.t_us));
        }
        if let (Next::Frame(info), 0) = (&next, self.k) {
            self.shared.guide_frame(buf, info.t_us);
        }
        let mut view = self.shared.view();
        match &next {
            Next::Frame(info) => view.frame_read(self.k, info.index, info.t_us, buf),
            Next::Bad(_) => view.unreadable(self.k),
            Next::Lost(_) => view.lost(self.k),
            Next::End => view.ended(self.k),
        }
        next
    }

    fn live(&self) -> bool {
        self.inner.live()
    }
}

/// Reads `streams` (one per sensor) to their end into the view: through
/// the detectors, fusion and tracker of `sensors` when the console was
/// given a calibration, else only as pictures. With `switch`, one source
/// and no calibration, it stops after the frame on which the guide saved
/// its calibration, and hands the source back.
pub fn play<'a>(
    streams: Vec<Box<dyn FrameStream + 'a>>,
    sensors: Option<&mut Sensors<'_>>,
    shared: &Arc<Shared>,
    switch: bool,
) -> Played<'a> {
    let controlled = streams
        .into_iter()
        .enumerate()
        .map(|(k, s)| Controlled::new(s, Arc::clone(shared), k))
        .collect();
    read(controlled, sensors, shared, switch)
}

/// Goes on reading the sources [`play`] handed back, through `sensors`
/// (none: the saved calibration could not be used; only pictures).
pub fn resume(
    streams: Vec<Controlled<'_>>,
    sensors: Option<&mut Sensors<'_>>,
    shared: &Arc<Shared>,
) {
    read(streams, sensors, shared, false);
}

fn read<'a>(
    mut controlled: Vec<Controlled<'a>>,
    sensors: Option<&mut Sensors<'_>>,
    shared: &Arc<Shared>,
    switch: bool,
) -> Played<'a> {
    let result = match sensors {
        Some(sensors) => {
            let mut outputs = Outputs::default();
            run(
                controlled
                    .into_iter()
                    .map(|c| Box::new(c) as Box<dyn FrameStream + 'a>)
                    .collect(),
                sensors,
                &mut outputs,
                RunOptions::default(),
                |sensors, info, events| {
                    let mut view = shared.view();
                    view.stepped(info.index);
                    view.events(events);
                    view.draw(info, Some(sensors), None);
                },
            )
            .map(|_| ())
            .map_err(|e| e.to_string())
        }
        // The guided calibration's one sensor: until the guide saves.
        None if switch && controlled.len() == 1 => {
            if let Some(mut one) = controlled.pop() {
                if let Some(path) = pictures(&mut one, 0, shared, true) {
                    return Played::Saved(path, vec![one]);
                }
            }
            Ok(())
        }
        None => {
            std::thread::scope(|scope| {
                for (k, mut controlled) in controlled.into_iter().enumerate() {
                    scope.spawn(move || pictures(&mut controlled, k, shared, false));
                }
            });
            Ok(())
        }
    };
    let mut view = shared.view();
    view.status.ended = true;
    if let Err(e) = result {
        view.status.error = Some(e);
    }
    Played::Ended
}

/// Reads the `k`th source as pictures only, to its end or (with `switch`)
/// until the guide saved a calibration, whose file it gives.
fn pictures(
    controlled: &mut Controlled<'_>,
    k: usize,
    shared: &Shared,
    switch: bool,
) -> Option<PathBuf> {
    let mut buf = Vec::new();
    loop {
        match controlled.next(&mut buf) {
            Next::Frame(info) => shared.view().draw(info, None, Some(k)),
            Next::End => return None,
            Next::Bad(_) | Next::Lost(_) => {}
        }
        if switch {
            if let Some(path) = shared.guide().as_mut().and_then(Guide::take_saved) {
                return Some(path);
            }
        }
    }
}

/// Why [`Shared::control`] refused a control message. Its text goes back
/// to the page as the reply's body.
#[derive(Debug)]
#[non_exhaustive]
pub enum ControlError {
    /// The source is a live camera, which cannot be held.
    Live,
}

impl std::fmt::Display for ControlError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Live => f.write_str("a live camera cannot be paused or stepped"),
        }
    }
}

impl std::error::Error for ControlError {}

#[cfg(test)]
mod tests {
    use super::*;
    use omnisurf_core::camera::Intrinsics;
    use omnisurf_frames::MemoryFrames;
    use omnisurf_frames::Sequential;

    fn frames(n: usize) -> Sequential<MemoryFrames> {
        Sequential::new(MemoryFrames {
            camera: CameraInfo {
                intrinsics: Intrinsics::pinhole(2, 2, 1.0, 1.0, 0.5, 0.5),
                depth_unit_mm: 1.0,
                name: None,
            },
            frames: vec![vec![700; 4]; n],
            t_us: (0..n as u64).map(|i| i * 1000).collect(),
        })
    }

    #[test]
    fn paused_recordings_wait_and_step_one_frame_at_a_time() {
        let source = frames(5);
        let shared = Arc::new(Shared::new(&[source.camera()], true));
        shared.control(Control::Pause).unwrap();
        let mut stream = Controlled::new(Box::new(source), Arc::clone(&shared), 0);
        let reader = std::thread::spawn(move || {
            let mut buf = Vec::new();
            let mut got = Vec::new();
            while let Next::Frame(info) = stream.next(&mut buf) {
                got.push(info.index);
            }
            got
        });
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(shared.view().status.frames, 0, "paused: nothing read");
        shared.control(Control::Step).unwrap();
        shared.control(Control::Step).unwrap();
        let deadline = Instant::now() + Duration::from_secs(5);
        while shared.view().status.frames < 2 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(shared.view().status.frames, 2, "two steps: two frames");
        assert_eq!(shared.view().status.frame, 1);
        shared.control(Control::Play).unwrap();
        assert_eq!(reader.join().unwrap(), vec![0, 1, 2, 3, 4]);
        assert!(shared.view().status.ended);
    }

    #[test]
    fn a_camera_cannot_be_held() {
        let shared = Shared::new(&[frames(1).camera()], false);
        assert!(shared.control(Control::Pause).is_err());
        assert!(!shared.playback().paused);
    }
}
