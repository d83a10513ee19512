//! Fingertip tracking and touch events (TR-459 §3.4).
//!
//! Each frame the tracker predicts every track with its own Kalman filter,
//! pairs detections with tracks one to one, and says what happened as
//! [`TouchEvent`]s:
//!
//! - a detection that pairs with no track starts a *tentative* track. It
//!   becomes a touch, with a `Start` and a fresh id, on its `dwell_frames`-th
//!   consecutive frame, and is dropped without a word if it misses a frame
//!   before that: this is what filters spurious detections;
//! - a touch that is seen again emits `Move` at its filtered position;
//! - a touch that is not seen *coasts*: for `coast_frames` frames it emits
//!   `Move` at its prediction (bridging transient detection failures), and on
//!   the next missed frame `End` at its last estimate. A coasting touch that
//!   is seen again goes on with the same id.
//!
//! Pairing is a globally optimal assignment (minimum total squared distance,
//! shortest augmenting paths, O(n³)) rather than nearest-first, so two
//! fingers passing close to each other do not swap ids. A pair is allowed only
//! when the detection lies within the gate τt of the track's predicted
//! position.
//!
//! Memory is fixed: `N` tracks in the struct, and an `N × N` cost matrix on
//! the stack during [`Tracker::update`].

use heapless::Vec;
use nalgebra::Vector2;

use crate::assign::assign;
use crate::check::positive;
use crate::config::{COAST_FRAMES, DWELL_FRAMES, MAX_TRACKS};
use crate::event::{Phase, TouchEvent};
use crate::kalman::{ConstantVelocity, Noise};
use crate::tuning::LIFTED_SAME_FINGER_MM;

/// Time step assumed for the first frame and when time stands still or goes
/// backwards: one frame at 30 fps.
const NOMINAL_DT_S: f32 = 1.0 / 30.0;
/// Longest time step used for prediction; a longer gap is clamped to it.
const MAX_DT_S: f32 = 1.0;
/// Speed spread of a new track, display px/s: large enough that its second
/// detection sets the velocity.
const INITIAL_VELOCITY_SIGMA: f32 = 1000.0;

/// A contact found in one frame, in display and surface coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Display coordinates (pixels of the display buffer F).
    pub u: f32,
    /// Display coordinates (pixels of the display buffer F).
    pub v: f32,
    /// Surface-frame position, mm.
    pub x_mm: f32,
    /// Surface-frame position, mm.
    pub y_mm: f32,
    /// Fingertip height above the surface, mm.
    pub height_mm: f32,
    /// Low enough to start a touch. A detection that is not can only keep a
    /// track alive (the release side of the touch hysteresis).
    pub touching: bool,
    /// Seen above the release height. A touch it pairs with ends on this
    /// frame if the frame before saw it rising (above the touch height),
    /// else on the next frame unless that frame sees it down again (a lost
    /// touch coasts `coast_frames`); a tentative one is dropped.
    pub lifted: bool,
    /// The sensor that saw it (after fusion: the one that saw it best). A
    /// track's events carry the sensor of its last detection, so a touch
    /// handed over between sensors keeps its id and changes its sensor.
    pub sensor: u8,
}

impl Detection {
    fn uv(&self) -> Vector2<f32> {
        Vector2::new(self.u, self.v)
    }
}

/// Tracking parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerConfig {
    /// Association gate τt, display pixels: a detection farther than this from
    /// a track's predicted position is never paired with it.
    pub gate: f32,
    /// A touch starts on the `dwell_frames`-th consecutive frame it is seen.
    pub dwell_frames: u8,
    /// Missed frames a touch coasts on its prediction; the next miss ends it.
    pub coast_frames: u8,
    /// Spectral density of the white acceleration of a fingertip, display
    /// px²/s³. Larger follows sharp moves with less lag, smaller smooths more.
    pub process_noise: f32,
    /// Standard deviation of a detection's position, display pixels.
    pub measurement_noise: f32,
}

impl Default for TrackerConfig {
    /// TR-459's dwell (4) and coast (~5) with a 60 px gate. The noises give
    /// a steady position gain of about 0.75 at 30 fps: 2 px of detection
    /// noise is smoothed a little, and a fingertip accelerating at
    /// 10⁴ px/s² lags by about 6 px.
    fn default() -> Self {
        Self {
            gate: 60.0,
            dwell_frames: DWELL_FRAMES,
            coast_frames: COAST_FRAMES,
            process_noise: 1.0e5,
            measurement_noise: 2.0,
        }
    }
}

/// Why a [`TrackerConfig`] was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TrackerConfigError {
    /// The gate is not finite and positive.
    BadGate,
    /// The process noise is not finite and positive.
    BadProcessNoise,
    /// The measurement noise is not finite and positive.
    BadMeasurementNoise,
    /// `dwell_frames` is zero: a touch must be seen at least once.
    ZeroDwell,
}

impl core::fmt::Display for TrackerConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::BadGate => "gate is not finite and positive",
            Self::BadProcessNoise => "process noise is not finite and positive",
            Self::BadMeasurementNoise => "measurement noise is not finite and positive",
            Self::ZeroDwell => "dwell frames must be at least 1",
        })
    }
}

impl core::error::Error for TrackerConfigError {}

impl TrackerConfig {
    /// Checks the gate and noises are finite and positive and the dwell is
    /// at least one frame.
    pub fn new_checked(self) -> Result<Self, TrackerConfigError> {
        if !positive(self.gate) {
            Err(TrackerConfigError::BadGate)
        } else if !positive(self.process_noise) {
            Err(TrackerConfigError::BadProcessNoise)
        } else if !positive(self.measurement_noise) {
            Err(TrackerConfigError::BadMeasurementNoise)
        } else if self.dwell_frames == 0 {
            Err(TrackerConfigError::ZeroDwell)
        } else {
            Ok(self)
        }
    }

    /// Each field that [`new_checked`](Self::new_checked) would refuse,
    /// replaced by its default.
    fn sanitized(self) -> Self {
        let d = Self::default();
        let or = |v: f32, d: f32| if positive(v) { v } else { d };
        Self {
            gate: or(self.gate, d.gate),
            dwell_frames: if self.dwell_frames == 0 {
                d.dwell_frames
            } else {
                self.dwell_frames
            },
            coast_frames: self.coast_frames,
            process_noise: or(self.process_noise, d.process_noise),
            measurement_noise: or(self.measurement_noise, d.measurement_noise),
        }
    }

    fn noise(&self) -> Noise {
        Noise {
            acceleration_density: self.process_noise,
            measurement_sigma: self.measurement_noise,
            initial_velocity_sigma: INITIAL_VELOCITY_SIGMA,
        }
    }
}

/// What one call did, counted; all counters saturate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TrackerStats {
    /// Tracks alive afterwards (tentative, down and coasting).
    pub tracks: u16,
    /// Touches down afterwards.
    pub touches_down: u16,
    /// Detections that could not get a track because all `N` were in use.
    pub tracks_refused: u16,
    /// Events that did not fit the caller's event buffer.
    pub events_dropped: u16,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Status {
    /// Seen on `seen` consecutive frames, not yet reported.
    Tentative { seen: u8 },
    /// Reported by a `Start`; `missed` consecutive frames coasted.
    Down { id: u16, missed: u8 },
    /// Ended or dropped this frame; removed before the call returns.
    Gone,
}

#[derive(Debug, Clone, Copy)]
struct Track {
    filter: ConstantVelocity,
    status: Status,
    /// What events report: (u, v) is the last estimate, always finite; the
    /// surface values are those of the last paired detection.
    last: Detection,
    /// How far the finger moved on the surface per frame between its last
    /// two paired detections, mm.
    pace_mm: Vector2<f32>,
}

/// Frame and time, shared by all events of a call.
#[derive(Clone, Copy)]
struct Stamp {
    frame: u32,
    t_us: u64,
}

impl Track {
    fn new(d: Detection, noise: Noise) -> Option<Self> {
        let filter = ConstantVelocity::new_checked(d.uv(), noise).ok()?;
        Some(Self {
            filter,
            status: Status::Tentative { seen: 1 },
            last: d,
            pace_mm: Vector2::zeros(),
        })
    }

    fn id(&self) -> Option<u16> {
        match self.status {
            Status::Down { id, .. } => Some(id),
            _ => None,
        }
    }

    /// Frames coasted since the last paired detection.
    fn missed(&self) -> u8 {
        match self.status {
            Status::Down { missed, .. } => missed,
            _ => 0,
        }
    }

    fn predict(&mut self, dt_s: f32) {
        if self.filter.predict(dt_s).is_err() {
            // Numerical failure: start again from the last good estimate.
            // That is finite, so the reset cannot fail.
            let _ = self.filter.reset(self.last.uv());
        }
    }

    fn correct(&mut self, d: Detection) {
        let frames = f32::from(self.missed()) + 1.0;
        let pace = Vector2::new(d.x_mm - self.last.x_mm, d.y_mm - self.last.y_mm) / frames;
        self.pace_mm = if pace.x.is_finite() && pace.y.is_finite() {
            pace
        } else {
            Vector2::zeros()
        };
        if self.filter.update(d.uv()).is_err() {
            let _ = self.filter.reset(d.uv());
        }
        self.last = d;
        self.adopt_estimate();
    }

    fn adopt_estimate(&mut self) {
        let p = self.filter.position();
        if p.x.is_finite() && p.y.is_finite() {
            (self.last.u, self.last.v) = (p.x, p.y);
        }
    }

    /// Advances the state machine by one frame; the event to emit, if any.
    fn step<const N: usize>(
        &mut self,
        detection: Option<Detection>,
        config: &TrackerConfig,
        ids: &mut Ids<N>,
    ) -> Option<(u16, Phase)> {
        // A finger seen lifted that the frame before saw rising through the
        // hysteresis (above the touch height, not yet the release one) ends
        // its touch on this frame. One seen lifted straight from a touch (a
        // finger behind another, a noisy reading) is a miss that leaves one
        // frame to come back.
        if let (Some(d), Status::Down { id, missed: 0 }) = (detection, self.status) {
            if d.lifted && !self.last.touching && !self.last.lifted {
                self.status = Status::Gone;
                return Some((id, Phase::End));
            }
        }
        let (detection, missed_at_least) = match detection {
            Some(d) if d.lifted => (None, config.coast_frames.saturating_sub(1)),
            other => (other, 0),
        };
        match (self.status, detection) {
            (Status::Tentative { seen }, Some(d)) => {
                self.correct(d);
                let seen = seen.saturating_add(1);
                if seen < config.dwell_frames {
                    self.status = Status::Tentative { seen };
                    return None;
                }
                let id = ids.fresh();
                self.status = Status::Down { id, missed: 0 };
                Some((id, Phase::Start))
            }
            (Status::Down { id, .. }, Some(d)) => {
                self.correct(d);
                self.status = Status::Down { id, missed: 0 };
                Some((id, Phase::Move))
            }
            (Status::Down { id, missed }, None)
                if missed.max(missed_at_least) < config.coast_frames =>
            {
                self.adopt_estimate();
                self.status = Status::Down {
                    id,
                    missed: missed.max(missed_at_least) + 1,
                };
                Some((id, Phase::Move))
            }
            (Status::Down { id, .. }, None) => {
                self.status = Status::Gone;
                Some((id, Phase::End))
            }
            (Status::Tentative { .. } | Status::Gone, None) | (Status::Gone, Some(_)) => {
                self.status = Status::Gone;
                None
            }
        }
    }

    fn event(&self, id: u16, phase: Phase, s: Stamp) -> TouchEvent {
        TouchEvent {
            frame: s.frame,
            t_us: s.t_us,
            sensor: self.last.sensor,
            id,
            phase,
            u: self.last.u,
            v: self.last.v,
            x_mm: self.last.x_mm,
            y_mm: self.last.y_mm,
            height_mm: self.last.height_mm,
        }
    }
}

/// Hands out touch ids: incrementing and wrapping, skipping ids in use.
struct Ids<const N: usize> {
    next: u16,
    in_use: Vec<u16, N>,
}

impl<const N: usize> Ids<N> {
    fn new(next: u16, tracks: &[Track]) -> Self {
        let mut in_use = Vec::new();
        for id in tracks.iter().filter_map(Track::id) {
            let _ = in_use.push(id); // at most N tracks
        }
        Self { next, in_use }
    }

    fn fresh(&mut self) -> u16 {
        // `in_use` holds at most N ids, so N + 1 tries find a free one.
        let mut id = self.next;
        for _ in 0..=N {
            id = self.next;
            self.next = id.wrapping_add(1);
            if !self.in_use.contains(&id) {
                break;
            }
        }
        // If the list is full (tracks that end this frame are still in it),
        // forgetting this id is harmless: ids handed out within one call
        // increase, so it cannot come round again before the next call.
        let _ = self.in_use.push(id);
        id
    }
}

fn push<const E: usize>(
    events: &mut Vec<TouchEvent, E>,
    event: TouchEvent,
    stats: &mut TrackerStats,
) {
    if event.phase != Phase::Move {
        debug!(
            "frame {}: touch {} {} at ({}, {})",
            event.frame,
            event.id,
            event.phase.as_str(),
            event.u,
            event.v
        );
    }
    if events.push(event).is_err() {
        stats.events_dropped = stats.events_dropped.saturating_add(1);
    }
}

fn saturate(n: usize) -> u16 {
    u16::try_from(n).unwrap_or(u16::MAX)
}

/// The multi-touch tracker for up to `N` tracks (tentative and down).
#[derive(Debug, Clone)]
pub struct Tracker<const N: usize = MAX_TRACKS> {
    config: TrackerConfig,
    tracks: Vec<Track, N>,
    next_id: u16,
    last_t_us: Option<u64>,
}

impl<const N: usize> Tracker<N> {
    /// An empty tracker. `config` should come from
    /// [`TrackerConfig::new_checked`]; a field it would refuse is replaced by
    /// its default (see [`config`](Self::config)), so the tracker cannot fail.
    pub fn new(config: TrackerConfig) -> Self {
        Self {
            config: config.sanitized(),
            tracks: Vec::new(),
            next_id: 0,
            last_t_us: None,
        }
    }

    /// The configuration in use.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// Every touch that is down: its last detection (with the estimated
    /// display position), and how far on the surface (mm) its finger will
    /// have moved since by the coming frame if it keeps the pace of its last
    /// two detections.
    pub fn down(&self) -> impl Iterator<Item = (&Detection, Vector2<f32>)> + '_ {
        self.tracks
            .iter()
            .filter(|t| t.id().is_some())
            .map(|t| (&t.last, t.pace_mm * (f32::from(t.missed()) + 1.0)))
    }

    /// Touches currently down (reported by a start and not yet ended).
    pub fn touches_down(&self) -> usize {
        self.tracks.iter().filter(|t| t.id().is_some()).count()
    }

    /// One frame's detections in; events out (appended to `events`; if it is
    /// full, the event is dropped and counted in `events_dropped`, the tracker
    /// state still advances).
    ///
    /// Detections with a non-finite `u` or `v` are ignored. At most `N`
    /// detections take part in the assignment: those within the gate of some
    /// track, the nearest first if there are more; every detection left
    /// unpaired then starts a tentative track while slots are free, and is
    /// counted in `tracks_refused` when none is.
    ///
    /// A touch has at most one event per frame. Tracks that end free their
    /// slots before new tracks are made, so a slot can be reused at once.
    pub fn update<const E: usize>(
        &mut self,
        detections: &[Detection],
        frame: u32,
        t_us: u64,
        events: &mut Vec<TouchEvent, E>,
    ) -> TrackerStats {
        let stamp = Stamp { frame, t_us };
        let mut stats = TrackerStats::default();
        let dt_s = self.dt_s(t_us);
        for track in self.tracks.iter_mut() {
            track.predict(dt_s);
        }
        let pairs = self.associate(detections);

        let mut ids = Ids::<N>::new(self.next_id, &self.tracks);
        for (track, pair) in self.tracks.iter_mut().zip(pairs.iter()) {
            let detection = pair.and_then(|k| detections.get(k)).copied();
            if let Some((id, phase)) = track.step(detection, &self.config, &mut ids) {
                push(events, track.event(id, phase, stamp), &mut stats);
            }
        }
        self.tracks.retain(|t| t.status != Status::Gone);

        for (k, d) in detections.iter().enumerate() {
            if !d.touching || !d.uv().iter().all(|c| c.is_finite()) || pairs.contains(&Some(k)) {
                continue;
            }
            if self.tracks.is_full() {
                stats.tracks_refused = stats.tracks_refused.saturating_add(1);
                continue;
            }
            let Some(mut track) = Track::new(*d, self.config.noise()) else {
                continue;
            };
            if self.config.dwell_frames <= 1 {
                let id = ids.fresh();
                track.status = Status::Down { id, missed: 0 };
                push(events, track.event(id, Phase::Start, stamp), &mut stats);
            }
            let _ = self.tracks.push(track);
        }
        self.next_id = ids.next;
        self.count(stats)
    }

    /// The source was lost: every touch that is down ends with `Cancel`;
    /// tentative tracks are discarded silently; the tracker is empty
    /// afterwards. Ids keep counting from where they were.
    pub fn cancel_all<const E: usize>(
        &mut self,
        frame: u32,
        t_us: u64,
        events: &mut Vec<TouchEvent, E>,
    ) -> TrackerStats {
        let stats = self.cancel_where(|_| true, Stamp { frame, t_us }, events);
        self.last_t_us = None;
        stats
    }

    /// One of several fused sensors was lost: the tracks it saw last end
    /// (with `Cancel` if they were down); the others go on.
    pub fn cancel_sensor<const E: usize>(
        &mut self,
        sensor: u8,
        frame: u32,
        t_us: u64,
        events: &mut Vec<TouchEvent, E>,
    ) -> TrackerStats {
        self.cancel_where(|t| t.last.sensor == sensor, Stamp { frame, t_us }, events)
    }

    fn cancel_where<const E: usize>(
        &mut self,
        cancel: impl Fn(&Track) -> bool,
        stamp: Stamp,
        events: &mut Vec<TouchEvent, E>,
    ) -> TrackerStats {
        let mut stats = TrackerStats::default();
        for track in self.tracks.iter().filter(|t| cancel(t)) {
            if let Some(id) = track.id() {
                push(events, track.event(id, Phase::Cancel, stamp), &mut stats);
            }
        }
        self.tracks.retain(|t| !cancel(t));
        self.count(stats)
    }

    fn count(&self, stats: TrackerStats) -> TrackerStats {
        TrackerStats {
            tracks: saturate(self.tracks.len()),
            touches_down: saturate(self.touches_down()),
            ..stats
        }
    }

    /// Seconds since the last frame, clamped to (0, 1]; a first frame, a
    /// repeated or a backward time stamp counts as one nominal frame.
    fn dt_s(&mut self, t_us: u64) -> f32 {
        let dt = match self.last_t_us {
            Some(last) if t_us > last => ((t_us - last) as f32 * 1e-6).min(MAX_DT_S),
            _ => NOMINAL_DT_S,
        };
        self.last_t_us = Some(t_us);
        dt
    }

    /// For each track (by index), the index in `detections` paired with it.
    fn associate(&self, detections: &[Detection]) -> [Option<usize>; N] {
        let mut pairs = [None; N];
        let gate2 = self.config.gate * self.config.gate;
        let mut predicted: Vec<Vector2<f32>, N> = Vec::new();
        for track in self.tracks.iter() {
            let _ = predicted.push(track.filter.position()); // at most N tracks
        }
        let d2 = |p: &Vector2<f32>, d: &Detection| (d.uv() - p).norm_squared();

        // Columns: up to N detections within some track's gate, nearest first.
        let mut columns: Vec<(usize, f32), N> = Vec::new();
        for (k, d) in detections.iter().enumerate() {
            let nearest = predicted
                .iter()
                .map(|p| d2(p, d))
                .fold(f32::INFINITY, f32::min);
            if nearest.is_nan() || nearest > gate2 {
                continue; // outside every gate
            }
            if let Err(candidate) = columns.push((k, nearest)) {
                let worst = columns.iter_mut().max_by(|a, b| a.1.total_cmp(&b.1));
                if let Some(worst) = worst.filter(|w| candidate.1 < w.1) {
                    *worst = candidate;
                }
            }
        }
        if columns.is_empty() {
            return pairs;
        }

        // Costs in units of the gate, so allowed pairs cost at most 1; a
        // forbidden pair (or padding) costs more than any n allowed ones
        // together, so the optimum pairs as many as it can, then the closest.
        let n = predicted.len().max(columns.len());
        let forbidden = n as f32 + 1.0;
        let mut cost = [[forbidden; N]; N];
        for ((row, p), track) in cost
            .iter_mut()
            .zip(predicted.iter())
            .zip(self.tracks.iter())
        {
            for (c, &(k, _)) in row.iter_mut().zip(columns.iter()) {
                let Some(d) = detections.get(k) else { continue };
                let dist2 = d2(p, d);
                // A lifted finger ends only its own touch, not a neighbour's
                // whose fingertip this frame missed.
                if dist2 <= gate2 && (!d.lifted || same_finger(&track.last, d)) {
                    *c = dist2 / gate2;
                }
            }
        }
        let col_for_row = assign(&cost, n);
        for ((pair, col), row) in pairs.iter_mut().zip(col_for_row.iter()).zip(cost.iter()) {
            let allowed = row.get(*col).is_some_and(|&c| c <= 1.0);
            if allowed {
                *pair = columns.get(*col).map(|&(k, _)| k);
            }
        }
        pairs
    }
}

fn same_finger(a: &Detection, b: &Detection) -> bool {
    let (dx, dy) = (a.x_mm - b.x_mm, a.y_mm - b.y_mm);
    dx * dx + dy * dy <= LIFTED_SAME_FINGER_MM * LIFTED_SAME_FINGER_MM
}

#[cfg(test)]
mod tests {
    use super::*;
    use heapless::index_set::FnvIndexSet;

    const FRAME_US: u64 = 33_333;

    type Events = Vec<TouchEvent, 64>;

    fn at_uv(u: f32, v: f32) -> Detection {
        Detection {
            u,
            v,
            x_mm: u / 2.0,
            y_mm: v / 2.0,
            height_mm: 1.0,
            touching: true,
            lifted: false,
            sensor: 1,
        }
    }

    /// Drives a tracker frame by frame with a running clock.
    struct Run<const N: usize> {
        tracker: Tracker<N>,
        frame: u32,
    }

    impl<const N: usize> Run<N> {
        fn new() -> Self {
            Self {
                tracker: Tracker::new(TrackerConfig::default()),
                frame: 0,
            }
        }

        fn frame(&mut self, detections: &[Detection]) -> (Events, TrackerStats) {
            let mut events = Events::new();
            let t_us = u64::from(self.frame) * FRAME_US;
            let stats = self
                .tracker
                .update(detections, self.frame, t_us, &mut events);
            self.frame += 1;
            (events, stats)
        }
    }

    fn phases(events: &Events) -> Vec<(u16, Phase), 64> {
        events.iter().map(|e| (e.id, e.phase)).collect()
    }

    #[test]
    fn a_touch_starts_on_its_dwell_frame_and_not_before() {
        let mut run = Run::<4>::new();
        for _ in 1..DWELL_FRAMES {
            let (events, stats) = run.frame(&[at_uv(100.0, 100.0)]);
            assert!(events.is_empty());
            assert_eq!((stats.tracks, stats.touches_down), (1, 0));
        }
        let (events, stats) = run.frame(&[at_uv(100.0, 100.0)]);
        assert_eq!(phases(&events), [(0, Phase::Start)]);
        assert_eq!(stats.touches_down, 1);
        let e = events.first().copied();
        let last = DWELL_FRAMES - 1;
        assert_eq!(
            e.map(|e| (e.frame, e.t_us, e.x_mm, e.height_mm)),
            Some((u32::from(last), u64::from(last) * FRAME_US, 50.0, 1.0))
        );
        let (events, _) = run.frame(&[at_uv(100.0, 100.0)]);
        assert_eq!(phases(&events), [(0, Phase::Move)]);
    }

    #[test]
    fn a_tentative_track_that_misses_a_frame_is_dropped_silently() {
        let mut run = Run::<4>::new();
        for _ in 1..DWELL_FRAMES {
            run.frame(&[at_uv(100.0, 100.0)]);
        }
        let (events, stats) = run.frame(&[]);
        assert!(events.is_empty());
        assert_eq!(stats.tracks, 0);
        for _ in 1..DWELL_FRAMES {
            assert!(
                run.frame(&[at_uv(100.0, 100.0)]).0.is_empty(),
                "dwell starts over"
            );
        }
        assert_eq!(
            phases(&run.frame(&[at_uv(100.0, 100.0)]).0),
            [(0, Phase::Start)]
        );
    }

    #[test]
    fn near_detections_keep_touches_but_do_not_start_them() {
        let near = Detection {
            touching: false,
            height_mm: 3.0,
            ..at_uv(100.0, 100.0)
        };
        let mut run = Run::<4>::new();
        for _ in 0..10 {
            let (events, stats) = run.frame(&[near]);
            assert!(events.is_empty());
            assert_eq!(
                stats.tracks, 0,
                "a fingertip above the touch height starts nothing"
            );
        }
        // Dwell with one near frame in the middle: it still counts.
        for _ in 2..DWELL_FRAMES {
            run.frame(&[at_uv(100.0, 100.0)]);
        }
        run.frame(&[near]);
        assert_eq!(
            phases(&run.frame(&[at_uv(100.0, 100.0)]).0),
            [(0, Phase::Start)]
        );
        for _ in 0..20 {
            assert_eq!(
                phases(&run.frame(&[near]).0),
                [(0, Phase::Move)],
                "a resting finger stays down"
            );
        }
    }

    #[test]
    fn a_lifted_finger_ends_its_touch_on_the_next_frame_unless_it_comes_back() {
        let lifted = Detection {
            touching: false,
            lifted: true,
            height_mm: 30.0,
            ..at_uv(100.0, 100.0)
        };
        let mut run = Run::<4>::new();
        down_at(&mut run, at_uv(100.0, 100.0));
        // One lifted frame coasts; back down, the touch goes on.
        assert_eq!(phases(&run.frame(&[lifted]).0), [(0, Phase::Move)]);
        assert_eq!(
            phases(&run.frame(&[at_uv(100.0, 100.0)]).0),
            [(0, Phase::Move)]
        );
        // Lifted, then lifted or lost: it ends, where a lost one coasts.
        assert_eq!(phases(&run.frame(&[lifted]).0), [(0, Phase::Move)]);
        assert_eq!(phases(&run.frame(&[lifted]).0), [(0, Phase::End)]);
        down_at(&mut run, at_uv(100.0, 100.0));
        assert_eq!(phases(&run.frame(&[lifted]).0), [(1, Phase::Move)]);
        assert_eq!(phases(&run.frame(&[]).0), [(1, Phase::End)]);
        // A tentative touch seen lifted is dropped: its dwell starts over.
        for _ in 1..DWELL_FRAMES {
            run.frame(&[at_uv(100.0, 100.0)]);
        }
        let (events, stats) = run.frame(&[lifted]);
        assert!(events.is_empty() && stats.tracks == 0, "{events:?}");
        assert!(run.frame(&[at_uv(100.0, 100.0)]).0.is_empty());
    }

    #[test]
    fn a_finger_rising_through_the_hysteresis_ends_its_touch_on_the_frame_it_is_seen_lifted() {
        let at = |height_mm: f32, touching: bool, lifted: bool| Detection {
            touching,
            lifted,
            height_mm,
            ..at_uv(100.0, 100.0)
        };
        let mut run = Run::<4>::new();
        down_at(&mut run, at_uv(100.0, 100.0));
        // Above the touch height, below the release one: still down.
        let near = at(3.0, false, false);
        assert_eq!(phases(&run.frame(&[near]).0), [(0, Phase::Move)]);
        assert_eq!(
            phases(&run.frame(&[at(8.0, false, true)]).0),
            [(0, Phase::End)]
        );
        // Coasted first: the detection before is not this frame's neighbour,
        // so the lift gets its frame to come back.
        down_at(&mut run, at_uv(100.0, 100.0));
        assert_eq!(phases(&run.frame(&[near]).0), [(1, Phase::Move)]);
        assert_eq!(phases(&run.frame(&[]).0), [(1, Phase::Move)]);
        assert_eq!(
            phases(&run.frame(&[at(8.0, false, true)]).0),
            [(1, Phase::Move)]
        );
        assert_eq!(phases(&run.frame(&[]).0), [(1, Phase::End)]);
    }

    fn down_at<const N: usize>(run: &mut Run<N>, d: Detection) {
        for _ in 0..DWELL_FRAMES {
            run.frame(&[d]);
        }
        assert_eq!(run.tracker.touches_down(), 1);
    }

    #[test]
    fn a_three_frame_gap_coasts_with_the_same_id() {
        let mut run = Run::<4>::new();
        down_at(&mut run, at_uv(100.0, 100.0));
        for _ in 0..3 {
            let (events, stats) = run.frame(&[]);
            assert_eq!(phases(&events), [(0, Phase::Move)]);
            assert_eq!(stats.touches_down, 1);
            let e = events.first().copied();
            assert_eq!(
                e.map(|e| e.x_mm),
                Some(50.0),
                "surface values of the last detection"
            );
        }
        assert_eq!(
            phases(&run.frame(&[at_uv(101.0, 100.0)]).0),
            [(0, Phase::Move)]
        );
    }

    #[test]
    fn a_six_frame_gap_ends_the_touch_once() {
        let mut run = Run::<4>::new();
        down_at(&mut run, at_uv(100.0, 100.0));
        let mut all: Vec<(u16, Phase), 64> = Vec::new();
        for _ in 0..6 {
            all.extend(phases(&run.frame(&[]).0));
        }
        let mut expected: Vec<(u16, Phase), 6> = Vec::from_array([(0, Phase::Move); 5]);
        assert_eq!(expected.push((0, Phase::End)), Ok(()));
        assert_eq!(all, expected);
        assert_eq!(run.tracker.touches_down(), 0);
        for _ in 0..4 {
            assert!(run.frame(&[]).0.is_empty());
        }
    }

    #[test]
    fn a_moving_touch_coasts_along_its_velocity() {
        let mut run = Run::<4>::new();
        for k in 0..10 {
            run.frame(&[at_uv(100.0 + 10.0 * k as f32, 200.0)]);
        }
        let (events, _) = run.frame(&[]);
        let u = events.first().map_or(f32::NAN, |e| e.u);
        assert!((u - 200.0).abs() < 2.0, "predicted u {u}");
    }

    #[test]
    fn two_fingers_crossing_keep_their_ids() {
        // They pass 8 px apart at 10 px/frame: by distance to the previous
        // positions they would swap; by prediction they do not.
        let mut run = Run::<4>::new();
        let mut u_of: [Vec<f32, 64>; 2] = [Vec::new(), Vec::new()];
        for k in 0..50 {
            let k = k as f32;
            let a = at_uv(50.0 + 10.0 * k, 100.0);
            let b = at_uv(545.0 - 10.0 * k, 108.0);
            for e in run.frame(&[a, b]).0.iter() {
                if let Some(us) = u_of.get_mut(usize::from(e.id)) {
                    assert_eq!(us.push(e.u), Ok(()));
                }
            }
        }
        let [a, b] = u_of;
        assert!(a.len() > 40 && b.len() > 40);
        assert!(
            a.windows(2).all(|w| w.first() < w.last()),
            "id 0 moves right throughout"
        );
        assert!(
            b.windows(2).all(|w| w.first() > w.last()),
            "id 1 moves left throughout"
        );
        assert_eq!(run.tracker.touches_down(), 2);
    }

    #[test]
    fn a_detection_outside_the_gate_starts_a_new_track() {
        let mut run = Run::<4>::new();
        down_at(&mut run, at_uv(100.0, 100.0));
        let (events, stats) = run.frame(&[at_uv(161.0, 100.0)]);
        assert_eq!(phases(&events), [(0, Phase::Move)]);
        let e = events.first().copied();
        assert!(
            e.is_some_and(|e| (e.u - 100.0).abs() < 1.0),
            "the touch coasted"
        );
        assert_eq!((stats.tracks, stats.touches_down), (2, 1));
        for _ in 2..DWELL_FRAMES {
            run.frame(&[at_uv(161.0, 100.0)]);
        }
        let (events, _) = run.frame(&[at_uv(161.0, 100.0)]);
        assert_eq!(phases(&events), [(0, Phase::Move), (1, Phase::Start)]);
    }

    #[test]
    fn the_assignment_is_optimal_where_nearest_first_is_not() {
        // Tracks at u = 0 and 10; detections at 6 and 16. Nearest first pairs
        // track 10 with 6 (4 px) and leaves 0 with 16; the optimum moves each
        // track by 6 px.
        let mut run = Run::<4>::new();
        for _ in 0..DWELL_FRAMES {
            run.frame(&[at_uv(100.0, 100.0), at_uv(110.0, 100.0)]);
        }
        assert_eq!(run.tracker.touches_down(), 2);
        let mut last = Events::new();
        for _ in 0..15 {
            last = run.frame(&[at_uv(116.0, 100.0), at_uv(106.0, 100.0)]).0;
        }
        let u = |id: u16| last.iter().find(|e| e.id == id).map_or(f32::NAN, |e| e.u);
        assert!(
            (u(0) - 106.0).abs() < 0.5 && (u(1) - 116.0).abs() < 0.5,
            "{last:?}"
        );
    }

    #[test]
    fn a_full_tracker_refuses_and_counts() {
        let mut run = Run::<2>::new();
        let three = [
            at_uv(100.0, 100.0),
            at_uv(300.0, 100.0),
            at_uv(500.0, 100.0),
        ];
        let (_, stats) = run.frame(&three);
        assert_eq!((stats.tracks, stats.tracks_refused), (2, 1));
        let (_, stats) = run.frame(&three);
        assert_eq!((stats.tracks, stats.tracks_refused), (2, 1));
    }

    #[test]
    fn a_full_event_buffer_drops_and_counts_but_the_state_advances() {
        let mut tracker = Tracker::<4>::new(TrackerConfig::default());
        let two = [at_uv(100.0, 100.0), at_uv(300.0, 100.0)];
        let mut stats = TrackerStats::default();
        for frame in 0..u32::from(DWELL_FRAMES) {
            let mut events = Vec::<TouchEvent, 1>::new();
            stats = tracker.update(&two, frame, u64::from(frame) * FRAME_US, &mut events);
        }
        assert_eq!((stats.events_dropped, stats.touches_down), (1, 2));
        assert_eq!(tracker.touches_down(), 2);
        let mut events = Events::new();
        tracker.update(&two, 4, 4 * FRAME_US, &mut events);
        assert_eq!(phases(&events), [(0, Phase::Move), (1, Phase::Move)]);
    }

    #[test]
    fn cancel_all_cancels_the_touches_that_are_down_only() {
        let mut run = Run::<4>::new();
        down_at(&mut run, at_uv(100.0, 100.0));
        run.frame(&[at_uv(100.0, 100.0), at_uv(300.0, 300.0)]);
        let mut events = Events::new();
        let stats = run.tracker.cancel_all(9, 9 * FRAME_US, &mut events);
        assert_eq!(phases(&events), [(0, Phase::Cancel)]);
        assert_eq!(events.first().map(|e| (e.frame, e.sensor)), Some((9, 1)));
        assert_eq!(stats, TrackerStats::default());
        assert_eq!(run.tracker.touches_down(), 0);
        assert!(
            run.frame(&[at_uv(100.0, 100.0)]).0.is_empty(),
            "a new touch dwells again"
        );
    }

    #[test]
    fn cancel_sensor_ends_only_the_tracks_that_sensor_saw_last() {
        let mut run = Run::<4>::new();
        let other = Detection {
            sensor: 2,
            ..at_uv(300.0, 300.0)
        };
        for _ in 0..4 {
            run.frame(&[at_uv(100.0, 100.0), other]);
        }
        let mut events = Events::new();
        run.tracker.cancel_sensor(2, 9, 9 * FRAME_US, &mut events);
        assert_eq!(phases(&events), [(1, Phase::Cancel)]);
        assert_eq!(events.first().map(|e| e.sensor), Some(2));
        assert_eq!(run.tracker.touches_down(), 1);
        assert_eq!(
            phases(&run.frame(&[at_uv(100.0, 100.0)]).0),
            [(0, Phase::Move)]
        );
    }

    #[test]
    fn ids_wrap_and_skip_ids_in_use() {
        let mut run = Run::<4>::new();
        run.tracker.next_id = u16::MAX;
        down_at(&mut run, at_uv(100.0, 100.0));
        run.tracker.next_id = u16::MAX; // as if 65 535 touches had come and gone
        let mut last = Events::new();
        for _ in 0..DWELL_FRAMES {
            last = run.frame(&[at_uv(100.0, 100.0), at_uv(300.0, 100.0)]).0;
        }
        assert_eq!(phases(&last), [(u16::MAX, Phase::Move), (0, Phase::Start)]);
    }

    #[test]
    fn time_may_stall_jump_or_go_backwards() {
        let mut tracker = Tracker::<4>::new(TrackerConfig::default());
        let mut events = Events::new();
        for (frame, t_us) in [0u64, 33_333, 33_333, 10, 5_000_000_000, 0, u64::MAX, 1]
            .into_iter()
            .enumerate()
        {
            let frame = u32::try_from(frame).unwrap_or(0);
            tracker.update(&[at_uv(100.0, 100.0)], frame, t_us, &mut events);
        }
        assert_eq!(tracker.touches_down(), 1);
        assert!(events
            .iter()
            .all(|e| (e.u - 100.0).abs() < 1e-3 && e.id == 0));
    }

    #[test]
    fn dwell_of_one_starts_at_once() {
        let config = TrackerConfig {
            dwell_frames: 1,
            ..TrackerConfig::default()
        };
        let mut tracker = Tracker::<4>::new(config);
        let mut events = Events::new();
        tracker.update(&[at_uv(1.0, 2.0)], 0, 0, &mut events);
        assert_eq!(phases(&events), [(0, Phase::Start)]);
    }

    #[test]
    fn configs_are_checked_and_bad_fields_replaced() {
        let good = TrackerConfig::default();
        assert_eq!(good.new_checked(), Ok(good));
        let bad = TrackerConfig {
            gate: f32::NAN,
            ..good
        };
        assert_eq!(bad.new_checked(), Err(TrackerConfigError::BadGate));
        let bad = TrackerConfig {
            process_noise: -1.0,
            ..good
        };
        assert_eq!(bad.new_checked(), Err(TrackerConfigError::BadProcessNoise));
        let bad = TrackerConfig {
            measurement_noise: 0.0,
            ..good
        };
        assert_eq!(
            bad.new_checked(),
            Err(TrackerConfigError::BadMeasurementNoise)
        );
        let bad = TrackerConfig {
            dwell_frames: 0,
            gate: -3.0,
            ..good
        };
        assert_eq!(bad.new_checked(), Err(TrackerConfigError::BadGate));
        assert_eq!(Tracker::<4>::new(bad).config(), &good);
    }

    #[test]
    fn non_finite_and_huge_detections_do_not_panic() {
        let mut run = Run::<4>::new();
        let weird = [
            at_uv(f32::NAN, 1.0),
            at_uv(f32::INFINITY, 1.0),
            at_uv(3.0e38, -3.0e38),
        ];
        for _ in 0..10 {
            let (_, stats) = run.frame(&weird);
            assert!(stats.tracks <= 1);
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

        /// Every start is followed by exactly one end or cancel, and ids are
        /// unique while down, whatever the detections do.
        #[test]
        fn starts_and_ends_pair_up(
            fingers in proptest::collection::vec((0.0f32..600.0, 0.0f32..400.0, -15.0f32..15.0, -15.0f32..15.0), 1..6),
            frames in proptest::collection::vec(
                (proptest::prelude::any::<u8>(), proptest::prelude::any::<u8>(),
                 proptest::collection::vec((0.0f32..600.0, 0.0f32..400.0), 0..3),
                 0u64..100_000, 0u8..40),
                1..80),
        ) {
            let mut tracker = Tracker::<4>::new(TrackerConfig::default());
            // Ids down; more than 16 at once would be a bug, and fail the inserts.
            let mut down = FnvIndexSet::<u16, 16>::new();
            let mut t_us = 0u64;
            for (frame, (mask_a, mask_b, clutter, step_us, special)) in frames.iter().enumerate() {
                let frame = u32::try_from(frame).unwrap_or(u32::MAX);
                // Mostly forwards; now and then backwards or stalled.
                t_us = if *special == 1 { t_us.saturating_sub(*step_us) } else { t_us + step_us };
                let mut events = Vec::<TouchEvent, 64>::new();
                let stats = if *special == 0 {
                    tracker.cancel_all(frame, t_us, &mut events)
                } else {
                    let mask = mask_a | mask_b; // each finger present 3/4 of the time
                    let mut detections = Vec::<Detection, 16>::new();
                    for (f, (u, v, du, dv)) in fingers.iter().enumerate() {
                        if mask & (1 << f) != 0 {
                            let k = frame as f32;
                            // Now and then some fingers are seen lifted.
                            let lifted = *special == 3 && mask_b & (1 << f) != 0;
                            let _ = detections.push(Detection {
                                touching: !lifted,
                                lifted,
                                ..at_uv(u + du * k, v + dv * k)
                            });
                        }
                    }
                    for (u, v) in clutter {
                        let _ = detections.push(at_uv(*u, *v));
                    }
                    if *special == 2 {
                        let _ = detections.push(at_uv(f32::NAN, 0.0));
                    }
                    tracker.update(&detections, frame, t_us, &mut events)
                };
                proptest::prop_assert_eq!(stats.events_dropped, 0);
                for e in &events {
                    proptest::prop_assert_eq!((e.frame, e.t_us, e.sensor), (frame, t_us, 1));
                    proptest::prop_assert!(e.u.is_finite() && e.v.is_finite());
                    match e.phase {
                        Phase::Start => proptest::prop_assert!(down.insert(e.id) == Ok(true), "id {} reused", e.id),
                        Phase::Move => proptest::prop_assert!(down.contains(&e.id)),
                        Phase::End => proptest::prop_assert!(*special != 0 && down.swap_remove(&e.id)),
                        Phase::Cancel => proptest::prop_assert!(*special == 0 && down.swap_remove(&e.id)),
                    }
                }
                proptest::prop_assert_eq!(usize::from(stats.touches_down), down.len());
                proptest::prop_assert_eq!(tracker.touches_down(), down.len());
                proptest::prop_assert!(usize::from(stats.tracks) <= 4);
            }
            let mut events = Vec::<TouchEvent, 64>::new();
            tracker.cancel_all(0, 0, &mut events);
            for e in &events {
                proptest::prop_assert!(e.phase == Phase::Cancel && down.swap_remove(&e.id));
            }
            proptest::prop_assert!(down.is_empty());
        }
    }
}
