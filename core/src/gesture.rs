//! Gestures from touch events: taps, holds, drags, swipes, two-finger pinch,
//! rotate and pan, and the finger-count touches of the Omni-surface paper.
//!
//! [`Recogniser::update`] is fed each frame's [`TouchEvent`]s and the frame's
//! time; it appends [`GestureEvent`]s to a caller's `heapless::Vec`.
//!
//! # The model
//!
//! Fingers that come down together form one *group*: the first `Start` opens
//! it, and every `Start` within [`GestureConfig::group_window_us`] of it
//! joins (up to [`MAX_FINGERS`]). One group is recognised at a time, over the
//! whole surface; it lasts until all its fingers are up. A group is either
//! *stationary* (no finger ever moved more than [`GestureConfig::slop_px`]
//! from where it started) or *moving*. What it becomes:
//!
//! | group | how | gesture |
//! |---|---|---|
//! | stationary, N fingers | all lifted within `lift_window_us`, first lift before `tap_max_us` | [`Gesture::Tap`] (N) |
//! | two such taps, same N | second starts within `double_tap_gap_us` of the first's end, within `double_tap_slop_px` | [`Gesture::DoubleTap`] (N) |
//! | stationary, N fingers | all lifted within `lift_window_us`, first lift in [`tap_max_us`, `long_press_us`) | [`Gesture::Touch`] (N = 1…5, the paper's finger-count gesture) |
//! | stationary, N fingers | still all down at `long_press_us` | [`Gesture::LongPress`] (N), fired while down |
//! | moving, 1 finger | fast and short: displacement ≥ `swipe_min_px`, ≤ `swipe_max_us`, ≥ `swipe_min_speed_px_s` | [`Gesture::Swipe`] with its direction |
//! | moving, 1 finger | otherwise | [`Gesture::Drag`] with its path summary |
//! | moving, 2 fingers | the largest of Δdistance / `pinch_min_px`, Δangle / `rotate_min_deg`, Δcentroid / `pan_min_px`, if ≥ 1 | [`Gesture::Pinch`], [`Gesture::Rotate`] or [`Gesture::Pan`] |
//! | moving, 3–5 fingers | Δcentroid ≥ `pan_min_px` | [`Gesture::Pan`] |
//!
//! Moving groups are decided when their first finger lifts; stationary ones
//! when their last finger lifts (or at `long_press_us`).
//!
//! # Interrupted and ambiguous cases (all deterministic)
//!
//! - A tap that moves beyond the slop becomes a drag or swipe, never a tap.
//! - A long press that fired is spent: moving or lifting afterwards fires
//!   nothing more.
//! - A stationary group where one finger lifts more than `lift_window_us`
//!   before the others is *ambiguous* (neither an N- nor an (N−1)-finger
//!   gesture): nothing fires, and it is counted.
//! - A moving two-finger group where one finger lifts early is decided at
//!   that lift, from the motion so far; the other finger fires nothing more.
//! - A finger that comes down after the group window, or a sixth finger,
//!   makes the group ambiguous: nothing fires until every finger is up.
//! - A `Phase::Cancel` of any finger cancels the group: nothing fires.
//! - A moving group whose motion matches no gesture is ambiguous.
//! - A tap waits `double_tap_gap_us` for a second tap (set it to 0 to fire
//!   taps at once and never recognise double taps); anything else that
//!   happens meanwhile fires the waiting tap first.
//!
//! Memory is fixed: the ids of up to `N` touches that are down, one group of
//! at most [`MAX_FINGERS`] fingers, and one waiting tap.

use heapless::Vec;

use crate::check::positive;
use crate::config::MAX_TRACKS;
use crate::event::{Phase, TouchEvent};
use crate::io::FrameInfo;

/// Most fingers in one gesture (one hand).
pub const MAX_FINGERS: usize = 5;

/// Thresholds of the recogniser; times in µs, distances in display pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GestureConfig {
    /// Fingers whose `Start`s are within this of the group's first `Start`
    /// form one group.
    pub group_window_us: u64,
    /// The fingers of a stationary group must all lift within this of the
    /// first lift.
    pub lift_window_us: u64,
    /// A finger that moves more than this from where it started makes its
    /// group a moving one.
    pub slop_px: f32,
    /// A stationary group lifted before this is a tap.
    pub tap_max_us: u64,
    /// A stationary group held this long is a long press (fired while down).
    pub long_press_us: u64,
    /// Longest gap from a tap's end to the next tap's start for a double
    /// tap; 0 disables double taps (and taps then fire without waiting).
    pub double_tap_gap_us: u64,
    /// Farthest the second tap of a double tap may be from the first.
    pub double_tap_slop_px: f32,
    /// Shortest displacement of a swipe.
    pub swipe_min_px: f32,
    /// Longest duration of a swipe (start to lift).
    pub swipe_max_us: u64,
    /// Slowest mean speed (displacement / duration) of a swipe, px/s.
    pub swipe_min_speed_px_s: f32,
    /// Change of the distance between two fingers that makes a pinch.
    pub pinch_min_px: f32,
    /// Change of the angle between two fingers that makes a rotation, degrees.
    pub rotate_min_deg: f32,
    /// Displacement of the fingers' centroid that makes a pan.
    pub pan_min_px: f32,
}

impl Default for GestureConfig {
    /// Thresholds for the lateral tracker's defaults (4-frame dwell, 5-frame
    /// coast at 30 fps, which lengthen a touch by about 70 ms) and a display
    /// of about 1 mm per pixel.
    fn default() -> Self {
        Self {
            group_window_us: 250_000,
            lift_window_us: 250_000,
            slop_px: 20.0,
            tap_max_us: 450_000,
            long_press_us: 1_500_000,
            double_tap_gap_us: 500_000,
            double_tap_slop_px: 60.0,
            swipe_min_px: 80.0,
            swipe_max_us: 800_000,
            swipe_min_speed_px_s: 450.0,
            pinch_min_px: 40.0,
            rotate_min_deg: 15.0,
            pan_min_px: 50.0,
        }
    }
}

/// Why a [`GestureConfig`] was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GestureConfigError {
    /// A distance or speed threshold is not finite and positive.
    BadDistance,
    /// A time window (group, lift, tap, swipe) is zero.
    ZeroTime,
    /// `tap_max_us` is not shorter than `long_press_us`.
    TapNotShorterThanLongPress,
    /// `group_window_us` is not shorter than `long_press_us`.
    WindowNotShorterThanLongPress,
}

impl core::fmt::Display for GestureConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::BadDistance => "a distance or speed threshold is not finite and positive",
            Self::ZeroTime => "a time window is zero",
            Self::TapNotShorterThanLongPress => "tap_max_us must be shorter than long_press_us",
            Self::WindowNotShorterThanLongPress => {
                "group_window_us must be shorter than long_press_us"
            }
        })
    }
}

impl core::error::Error for GestureConfigError {}

impl GestureConfig {
    /// Checks distances are finite and positive, time windows non-zero, and
    /// taps and group windows shorter than a long press.
    pub fn new_checked(self) -> Result<Self, GestureConfigError> {
        let distances = [
            self.slop_px,
            self.double_tap_slop_px,
            self.swipe_min_px,
            self.swipe_min_speed_px_s,
            self.pinch_min_px,
            self.rotate_min_deg,
            self.pan_min_px,
        ];
        if !distances.iter().all(|d| positive(*d)) {
            Err(GestureConfigError::BadDistance)
        } else if [
            self.group_window_us,
            self.lift_window_us,
            self.tap_max_us,
            self.swipe_max_us,
        ]
        .contains(&0)
        {
            Err(GestureConfigError::ZeroTime)
        } else if self.tap_max_us >= self.long_press_us {
            Err(GestureConfigError::TapNotShorterThanLongPress)
        } else if self.group_window_us >= self.long_press_us {
            Err(GestureConfigError::WindowNotShorterThanLongPress)
        } else {
            Ok(self)
        }
    }
}

/// Direction of a swipe in display coordinates (u right, v down).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SwipeDirection {
    /// Towards −u.
    Left,
    /// Towards +u.
    Right,
    /// Towards −v.
    Up,
    /// Towards +v.
    Down,
}

impl SwipeDirection {
    /// The lower-case name used in JSONL and mapping files.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Left => "left",
            Self::Right => "right",
            Self::Up => "up",
            Self::Down => "down",
        }
    }

    /// The dominant axis of a displacement.
    pub fn of(du: f32, dv: f32) -> Self {
        if libm::fabsf(du) >= libm::fabsf(dv) {
            if du >= 0.0 {
                Self::Right
            } else {
                Self::Left
            }
        } else if dv >= 0.0 {
            Self::Down
        } else {
            Self::Up
        }
    }
}

/// What was recognised, with its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Gesture {
    /// A short stationary touch.
    Tap,
    /// Two taps with the same fingers, close in time and place.
    DoubleTap,
    /// A stationary touch held past `long_press_us`.
    LongPress {
        /// How long it had been held when it fired, µs.
        held_us: u64,
    },
    /// N fingers down together, held, lifted (the paper's finger-count
    /// gesture); N is the event's finger count.
    Touch {
        /// From the first finger down to the first lift, µs.
        held_us: u64,
    },
    /// One finger moved and lifted.
    Drag {
        /// Where it started (display u, v).
        start: [f32; 2],
        /// Where it ended.
        end: [f32; 2],
        /// Length of the path travelled, px.
        length_px: f32,
        /// Start to lift, µs.
        duration_us: u64,
    },
    /// One finger moved fast and lifted.
    Swipe {
        /// Dominant direction.
        direction: SwipeDirection,
        /// Displacement from start to lift, px.
        distance_px: f32,
        /// Mean speed, px/s.
        speed_px_s: f32,
    },
    /// Two fingers moved apart (`scale > 1`, out) or together (`scale < 1`, in).
    Pinch {
        /// Final distance between the fingers over the initial one.
        scale: f32,
    },
    /// Two fingers turned about each other.
    Rotate {
        /// Angle turned, degrees, positive from +u towards +v (clockwise on
        /// a display whose v points down).
        angle_deg: f32,
    },
    /// Two or more fingers moved together.
    Pan {
        /// Displacement of the centroid, px.
        du: f32,
        /// Displacement of the centroid, px.
        dv: f32,
    },
}

/// The kind of a [`Gesture`], without parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum GestureKind {
    /// [`Gesture::Tap`].
    Tap,
    /// [`Gesture::DoubleTap`].
    DoubleTap,
    /// [`Gesture::LongPress`].
    LongPress,
    /// [`Gesture::Touch`].
    Touch,
    /// [`Gesture::Drag`].
    Drag,
    /// [`Gesture::Swipe`].
    Swipe,
    /// [`Gesture::Pinch`].
    Pinch,
    /// [`Gesture::Rotate`].
    Rotate,
    /// [`Gesture::Pan`].
    Pan,
}

impl GestureKind {
    /// Every kind, in order.
    pub const ALL: [Self; 9] = [
        Self::Tap,
        Self::DoubleTap,
        Self::LongPress,
        Self::Touch,
        Self::Drag,
        Self::Swipe,
        Self::Pinch,
        Self::Rotate,
        Self::Pan,
    ];

    /// The lower-case name used in JSONL and mapping files.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Tap => "tap",
            Self::DoubleTap => "double_tap",
            Self::LongPress => "long_press",
            Self::Touch => "touch",
            Self::Drag => "drag",
            Self::Swipe => "swipe",
            Self::Pinch => "pinch",
            Self::Rotate => "rotate",
            Self::Pan => "pan",
        }
    }

    /// The kind named `name` ([`as_str`](Self::as_str)).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.as_str() == name)
    }
}

impl Gesture {
    /// Its kind.
    pub const fn kind(&self) -> GestureKind {
        match self {
            Self::Tap => GestureKind::Tap,
            Self::DoubleTap => GestureKind::DoubleTap,
            Self::LongPress { .. } => GestureKind::LongPress,
            Self::Touch { .. } => GestureKind::Touch,
            Self::Drag { .. } => GestureKind::Drag,
            Self::Swipe { .. } => GestureKind::Swipe,
            Self::Pinch { .. } => GestureKind::Pinch,
            Self::Rotate { .. } => GestureKind::Rotate,
            Self::Pan { .. } => GestureKind::Pan,
        }
    }
}

/// The fingers of a gesture: how many, and their touch ids.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Fingers {
    /// Number of fingers (1…5).
    pub count: u8,
    /// Touch ids; the first `count` are meaningful.
    pub ids: [u16; MAX_FINGERS],
}

impl Fingers {
    /// The ids in use.
    pub fn ids(&self) -> &[u16] {
        self.ids.get(..usize::from(self.count)).unwrap_or(&[])
    }
}

/// One recognised gesture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GestureEvent {
    /// What, with its parameters.
    pub gesture: Gesture,
    /// Frame in which it was recognised.
    pub frame: u32,
    /// Time it was recognised, µs.
    pub t_us: u64,
    /// Time its first finger came down (its `Start`), µs.
    pub start_us: u64,
    /// Sensor of its first finger.
    pub sensor: u8,
    /// Where, in display coordinates: the fingers' centroid where they came
    /// down (taps, touches, long presses, swipes, pinch, rotate, pan; a
    /// double tap's first tap), or where a drag ended.
    pub u: f32,
    /// See `u`.
    pub v: f32,
    /// The fingers involved.
    pub fingers: Fingers,
}

impl GestureEvent {
    /// Its kind.
    pub const fn kind(&self) -> GestureKind {
        self.gesture.kind()
    }
}

/// What one call did; all counters saturate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GestureStats {
    /// Gestures appended to the output.
    pub emitted: u16,
    /// Gestures that did not fit the output.
    pub dropped: u16,
    /// Groups that ended ambiguous (nothing fired).
    pub ambiguous: u16,
    /// Groups cancelled by a `Phase::Cancel` (nothing fired).
    pub cancelled: u16,
    /// `Start`s ignored because `N` touches were already down.
    pub touches_refused: u16,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Member {
    id: u16,
    start: [f32; 2],
    last: [f32; 2],
    path_px: f32,
    max_disp_px: f32,
    down: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Undecided.
    Open,
    /// Decided (fired, ambiguous or cancelled): nothing more until all up.
    Done,
}

#[derive(Debug, Clone, PartialEq)]
struct Group {
    start_us: u64,
    sensor: u8,
    members: Vec<Member, MAX_FINGERS>,
    moved: bool,
    first_lift_us: Option<u64>,
    state: State,
}

impl Group {
    fn fingers(&self) -> Fingers {
        let mut f = Fingers::default();
        for (slot, m) in f.ids.iter_mut().zip(&self.members) {
            *slot = m.id;
        }
        f.count = u8::try_from(self.members.len()).unwrap_or(u8::MAX);
        f
    }

    fn centroid(&self, last: bool) -> [f32; 2] {
        let n = self.members.len().max(1) as f32;
        let (mut u, mut v) = (0.0, 0.0);
        for m in &self.members {
            let p = if last { m.last } else { m.start };
            u += p[0];
            v += p[1];
        }
        [u / n, v / n]
    }

    fn member(&mut self, id: u16) -> Option<&mut Member> {
        self.members.iter_mut().find(|m| m.id == id)
    }

    fn all_up(&self) -> bool {
        self.members.iter().all(|m| !m.down)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct PendingTap {
    event: GestureEvent,
    end_us: u64,
}

/// The gesture recogniser for up to `N` touches down at once.
#[derive(Debug, Clone)]
pub struct Recogniser<const N: usize = MAX_TRACKS> {
    config: GestureConfig,
    down: Vec<u16, N>,
    group: Option<Group>,
    pending: Option<PendingTap>,
    frame: u32,
}

/// Appends `e` or counts it dropped.
fn emit<const E: usize>(e: GestureEvent, out: &mut Vec<GestureEvent, E>, stats: &mut GestureStats) {
    if out.push(e).is_ok() {
        stats.emitted = stats.emitted.saturating_add(1);
    } else {
        stats.dropped = stats.dropped.saturating_add(1);
    }
}

fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    libm::hypotf(a[0] - b[0], a[1] - b[1])
}

impl<const N: usize> Default for Recogniser<N> {
    fn default() -> Self {
        Self::new(GestureConfig::default())
    }
}

impl<const N: usize> Recogniser<N> {
    /// A recogniser with `config`; a config that
    /// [`GestureConfig::new_checked`] refuses is replaced by the default.
    pub fn new(config: GestureConfig) -> Self {
        Self {
            config: config.new_checked().unwrap_or_default(),
            down: Vec::new(),
            group: None,
            pending: None,
            frame: 0,
        }
    }

    /// The thresholds in use.
    pub fn config(&self) -> &GestureConfig {
        &self.config
    }

    /// Touches down now.
    pub fn touches_down(&self) -> usize {
        self.down.len()
    }

    /// Feeds one frame's touch events; appends what was recognised to `out`.
    pub fn update<const E: usize>(
        &mut self,
        info: FrameInfo,
        events: &[TouchEvent],
        out: &mut Vec<GestureEvent, E>,
    ) -> GestureStats {
        let mut stats = GestureStats::default();
        self.frame = info.index;
        for e in events {
            self.event(e, out, &mut stats);
        }
        self.tick(info.t_us, out, &mut stats);
        stats
    }

    /// The source ended: a waiting tap fires now. Touches still down are
    /// forgotten (the tracker cancels them first, which fires nothing).
    pub fn finish<const E: usize>(
        &mut self,
        info: FrameInfo,
        out: &mut Vec<GestureEvent, E>,
    ) -> GestureStats {
        let mut stats = GestureStats::default();
        self.frame = info.index;
        self.flush_pending(out, &mut stats);
        self.group = None;
        self.down.clear();
        stats
    }

    fn event<const E: usize>(
        &mut self,
        e: &TouchEvent,
        out: &mut Vec<GestureEvent, E>,
        stats: &mut GestureStats,
    ) {
        let pos = [e.u, e.v];
        match e.phase {
            Phase::Start => {
                if self.down.contains(&e.id) {
                    return;
                }
                if self.down.push(e.id).is_err() {
                    stats.touches_refused = stats.touches_refused.saturating_add(1);
                    return;
                }
                let member = Member {
                    id: e.id,
                    start: pos,
                    last: pos,
                    path_px: 0.0,
                    max_disp_px: 0.0,
                    down: true,
                };
                let window = self.config.group_window_us;
                match self.group.as_mut() {
                    None => {
                        let mut members = Vec::new();
                        let _ = members.push(member);
                        self.group = Some(Group {
                            start_us: e.t_us,
                            sensor: e.sensor,
                            members,
                            moved: false,
                            first_lift_us: None,
                            state: State::Open,
                        });
                        // A waiting tap that this touch cannot pair with fires now.
                        let pairs = self.pending.is_some_and(|p| {
                            e.t_us.saturating_sub(p.end_us) <= self.config.double_tap_gap_us
                        });
                        if !pairs {
                            self.flush_pending(out, stats);
                        }
                    }
                    Some(g) => {
                        let joins = g.state == State::Open
                            && g.first_lift_us.is_none()
                            && e.t_us.saturating_sub(g.start_us) <= window;
                        if (!joins || g.members.push(member).is_err()) && g.state == State::Open {
                            g.state = State::Done;
                            stats.ambiguous = stats.ambiguous.saturating_add(1);
                            self.flush_pending(out, stats);
                        }
                    }
                }
            }
            Phase::Move => {
                let slop = self.config.slop_px;
                if let Some(g) = self.group.as_mut() {
                    let lifted = g.first_lift_us.is_some();
                    if let Some(m) = g.member(e.id) {
                        m.path_px += dist(m.last, pos);
                        m.last = pos;
                        m.max_disp_px = m.max_disp_px.max(dist(m.start, pos));
                        if m.max_disp_px > slop && !lifted {
                            g.moved = true;
                        }
                    }
                }
            }
            Phase::End | Phase::Cancel => {
                let Some(k) = self.down.iter().position(|&id| id == e.id) else {
                    return;
                };
                self.down.swap_remove(k);
                let cancel = e.phase == Phase::Cancel;
                let mut decide = false;
                if let Some(g) = self.group.as_mut() {
                    let slop = self.config.slop_px;
                    let lifted = g.first_lift_us.is_some();
                    if let Some(m) = g.member(e.id) {
                        m.path_px += dist(m.last, pos);
                        m.last = pos;
                        m.max_disp_px = m.max_disp_px.max(dist(m.start, pos));
                        m.down = false;
                        if m.max_disp_px > slop && !lifted {
                            g.moved = true;
                        }
                        if g.state == State::Open {
                            if cancel {
                                g.state = State::Done;
                                stats.cancelled = stats.cancelled.saturating_add(1);
                            } else {
                                if !lifted {
                                    g.first_lift_us = Some(e.t_us);
                                }
                                decide = g.moved || g.all_up();
                            }
                        }
                    }
                }
                if decide {
                    self.decide(e.t_us, out, stats);
                }
                if self.down.is_empty() {
                    self.group = None;
                }
            }
        }
    }

    /// Time-driven decisions: long presses, lift windows, waiting taps.
    fn tick<const E: usize>(
        &mut self,
        t_us: u64,
        out: &mut Vec<GestureEvent, E>,
        stats: &mut GestureStats,
    ) {
        let c = self.config;
        let mut long_press = false;
        let mut ambiguous = false;
        let mut candidate = false;
        if let Some(g) = self.group.as_mut() {
            if g.state == State::Open && !g.moved {
                let held = t_us.saturating_sub(g.start_us);
                match g.first_lift_us {
                    None if held >= c.long_press_us => long_press = true,
                    None => candidate = held < c.tap_max_us,
                    Some(lift) if t_us.saturating_sub(lift) > c.lift_window_us => {
                        g.state = State::Done;
                        ambiguous = true;
                    }
                    Some(lift) => candidate = lift.saturating_sub(g.start_us) < c.tap_max_us,
                }
            }
        }
        if ambiguous {
            stats.ambiguous = stats.ambiguous.saturating_add(1);
        }
        if long_press {
            self.decide(t_us, out, stats);
        }
        if let Some(p) = self.pending {
            if !candidate && t_us.saturating_sub(p.end_us) > c.double_tap_gap_us {
                self.flush_pending(out, stats);
            }
        }
    }

    fn flush_pending<const E: usize>(
        &mut self,
        out: &mut Vec<GestureEvent, E>,
        stats: &mut GestureStats,
    ) {
        if let Some(p) = self.pending.take() {
            emit(p.event, out, stats);
        }
    }

    /// Decides the open group at time `t_us`.
    fn decide<const E: usize>(
        &mut self,
        t_us: u64,
        out: &mut Vec<GestureEvent, E>,
        stats: &mut GestureStats,
    ) {
        let c = self.config;
        let Some(g) = self.group.as_mut() else {
            return;
        };
        if g.state != State::Open {
            return;
        }
        g.state = State::Done;
        let g = g.clone();
        let held = g.first_lift_us.unwrap_or(t_us).saturating_sub(g.start_us);
        let start = g.centroid(false);
        let mut event = GestureEvent {
            gesture: Gesture::Tap,
            frame: self.frame,
            t_us,
            start_us: g.start_us,
            sensor: g.sensor,
            u: start[0],
            v: start[1],
            fingers: g.fingers(),
        };
        let gesture = if g.moved {
            self.moving(&g, held)
        } else if g.first_lift_us.is_none() || held >= c.long_press_us {
            Some(Gesture::LongPress { held_us: held })
        } else if held >= c.tap_max_us {
            Some(Gesture::Touch { held_us: held })
        } else {
            // A tap: pair it with a waiting one, or wait for a second.
            if c.double_tap_gap_us == 0 {
                emit(event, out, stats);
                return;
            }
            if let Some(p) = self.pending {
                let pairs = p.event.fingers.count == event.fingers.count
                    && g.start_us.saturating_sub(p.end_us) <= c.double_tap_gap_us
                    && dist([p.event.u, p.event.v], start) <= c.double_tap_slop_px;
                if pairs {
                    self.pending = None;
                    event.gesture = Gesture::DoubleTap;
                    event.u = p.event.u;
                    event.v = p.event.v;
                    event.start_us = p.event.start_us;
                    emit(event, out, stats);
                    return;
                }
            }
            self.flush_pending(out, stats);
            self.pending = Some(PendingTap {
                event,
                end_us: t_us,
            });
            return;
        };
        self.flush_pending(out, stats);
        match gesture {
            Some(gesture) => {
                event.gesture = gesture;
                if let Gesture::Drag { end, .. } = gesture {
                    event.u = end[0];
                    event.v = end[1];
                }
                emit(event, out, stats);
            }
            None => stats.ambiguous = stats.ambiguous.saturating_add(1),
        }
    }

    /// What a moving group that was held `held_us` is, if anything.
    fn moving(&self, g: &Group, held_us: u64) -> Option<Gesture> {
        let c = &self.config;
        match g.members.as_slice() {
            [m] => {
                let d = dist(m.start, m.last);
                let secs = (held_us.max(1) as f32) * 1e-6;
                let speed = d / secs;
                if d >= c.swipe_min_px
                    && held_us <= c.swipe_max_us
                    && speed >= c.swipe_min_speed_px_s
                {
                    Some(Gesture::Swipe {
                        direction: SwipeDirection::of(
                            m.last[0] - m.start[0],
                            m.last[1] - m.start[1],
                        ),
                        distance_px: d,
                        speed_px_s: speed,
                    })
                } else {
                    Some(Gesture::Drag {
                        start: m.start,
                        end: m.last,
                        length_px: m.path_px,
                        duration_us: held_us,
                    })
                }
            }
            [a, b] => {
                let v0 = [b.start[0] - a.start[0], b.start[1] - a.start[1]];
                let v1 = [b.last[0] - a.last[0], b.last[1] - a.last[1]];
                let d0 = libm::hypotf(v0[0], v0[1]);
                let d1 = libm::hypotf(v1[0], v1[1]);
                let cross = v0[0] * v1[1] - v0[1] * v1[0];
                let dot = v0[0] * v1[0] + v0[1] * v1[1];
                let angle = libm::atan2f(cross, dot).to_degrees();
                let c0 = g.centroid(false);
                let c1 = g.centroid(true);
                let (du, dv) = (c1[0] - c0[0], c1[1] - c0[1]);
                let scores = [
                    libm::fabsf(d1 - d0) / c.pinch_min_px,
                    libm::fabsf(angle) / c.rotate_min_deg,
                    libm::hypotf(du, dv) / c.pan_min_px,
                ];
                let (best, score) =
                    scores
                        .iter()
                        .copied()
                        .enumerate()
                        .fold(
                            (0, f32::MIN),
                            |acc, (i, s)| if s > acc.1 { (i, s) } else { acc },
                        );
                if score.is_nan() || score < 1.0 || d0.is_nan() || d0 <= 0.0 {
                    return None;
                }
                Some(match best {
                    0 => Gesture::Pinch { scale: d1 / d0 },
                    1 => Gesture::Rotate { angle_deg: angle },
                    _ => Gesture::Pan { du, dv },
                })
            }
            _ => {
                let c0 = g.centroid(false);
                let c1 = g.centroid(true);
                let (du, dv) = (c1[0] - c0[0], c1[1] - c0[1]);
                (libm::hypotf(du, dv) >= c.pan_min_px).then_some(Gesture::Pan { du, dv })
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;

    const FRAME_US: u64 = 33_333;

    /// Room for every session below: frames, gestures and fingers at once.
    const FRAMES: usize = 256;
    const GESTURES: usize = 16;
    const FINGERS: usize = 8;

    /// A scripted session: per frame, the touch events (id, phase, u, v).
    struct Session {
        r: Recogniser,
        frame: u32,
        out: Vec<GestureEvent, GESTURES>,
        /// One per frame.
        stats: Vec<GestureStats, FRAMES>,
    }

    impl Session {
        fn new() -> Self {
            Self::with(GestureConfig::default())
        }

        fn with(c: GestureConfig) -> Self {
            Self {
                r: Recogniser::new(c),
                frame: 0,
                out: Vec::new(),
                stats: Vec::new(),
            }
        }

        fn t(&self) -> u64 {
            u64::from(self.frame) * FRAME_US
        }

        fn step(&mut self, events: &[(u16, Phase, f32, f32)]) {
            let t = self.t();
            let evs: Vec<TouchEvent, FINGERS> = events
                .iter()
                .map(|&(id, phase, u, v)| TouchEvent {
                    frame: self.frame,
                    t_us: t,
                    sensor: 0,
                    id,
                    phase,
                    u,
                    v,
                    x_mm: 0.0,
                    y_mm: 0.0,
                    height_mm: 0.0,
                })
                .collect();
            let mut out: Vec<GestureEvent, 8> = Vec::new();
            let s = self.r.update(
                FrameInfo {
                    index: self.frame,
                    t_us: t,
                },
                &evs,
                &mut out,
            );
            self.out.extend(out.iter().copied());
            self.stats.push(s).unwrap();
            self.frame += 1;
        }

        fn idle(&mut self, frames: u32) {
            for _ in 0..frames {
                self.step(&[]);
            }
        }

        /// Fingers `ids` at `at` (one point each) held still for `frames`
        /// frames, then lifted together.
        fn hold(&mut self, ids: &[u16], at: &[[f32; 2]], frames: u32) {
            let starts: Vec<_, FINGERS> = ids
                .iter()
                .zip(at)
                .map(|(&id, p)| (id, Phase::Start, p[0], p[1]))
                .collect();
            self.step(&starts);
            for _ in 1..frames {
                let moves: Vec<_, FINGERS> = ids
                    .iter()
                    .zip(at)
                    .map(|(&id, p)| (id, Phase::Move, p[0] + 0.5, p[1] - 0.5))
                    .collect();
                self.step(&moves);
            }
            let ends: Vec<_, FINGERS> = ids
                .iter()
                .zip(at)
                .map(|(&id, p)| (id, Phase::End, p[0], p[1]))
                .collect();
            self.step(&ends);
        }

        /// Fingers moving along `path(k, s)` for s in 0..=1 over `frames` frames.
        fn trace(&mut self, ids: &[u16], frames: u32, path: impl Fn(usize, f32) -> [f32; 2]) {
            for f in 0..=frames {
                let s = f as f32 / frames as f32;
                let phase = match f {
                    0 => Phase::Start,
                    f if f == frames => Phase::End,
                    _ => Phase::Move,
                };
                let evs: Vec<_, FINGERS> = ids
                    .iter()
                    .enumerate()
                    .map(|(k, &id)| {
                        let p = path(k, s);
                        (id, phase, p[0], p[1])
                    })
                    .collect();
                self.step(&evs);
            }
        }

        fn kinds(&self) -> Vec<GestureKind, GESTURES> {
            self.out.iter().map(|e| e.kind()).collect()
        }

        fn ambiguous(&self) -> u16 {
            self.stats.iter().map(|s| s.ambiguous).sum()
        }
    }

    const P: [f32; 2] = [400.0, 300.0];

    fn spread(n: usize) -> Vec<[f32; 2], FINGERS> {
        (0..n).map(|k| [400.0 + 50.0 * k as f32, 300.0]).collect()
    }

    #[test]
    fn the_default_config_is_valid_and_bad_ones_are_refused() {
        assert!(GestureConfig::default().new_checked().is_ok());
        let bad = |f: fn(&mut GestureConfig)| {
            let mut c = GestureConfig::default();
            f(&mut c);
            c.new_checked().err()
        };
        assert_eq!(
            bad(|c| c.slop_px = f32::NAN),
            Some(GestureConfigError::BadDistance)
        );
        assert_eq!(
            bad(|c| c.pan_min_px = -1.0),
            Some(GestureConfigError::BadDistance)
        );
        assert_eq!(
            bad(|c| c.tap_max_us = 0),
            Some(GestureConfigError::ZeroTime)
        );
        assert_eq!(
            bad(|c| c.tap_max_us = c.long_press_us),
            Some(GestureConfigError::TapNotShorterThanLongPress)
        );
        assert_eq!(
            bad(|c| c.group_window_us = 2_000_000),
            Some(GestureConfigError::WindowNotShorterThanLongPress)
        );
        assert_eq!(bad(|c| c.double_tap_gap_us = 0), None);
        // A bad config given to the recogniser is replaced by the default.
        let c = GestureConfig {
            slop_px: 0.0,
            ..GestureConfig::default()
        };
        assert_eq!(*Recogniser::<4>::new(c).config(), GestureConfig::default());
    }

    #[test]
    fn a_tap_fires_after_the_double_tap_gap() {
        let mut s = Session::new();
        s.hold(&[1], &[P], 6);
        assert!(s.out.is_empty(), "the tap waits for a second one");
        s.idle(20);
        assert_eq!(s.kinds(), [GestureKind::Tap]);
        let e = s.out[0];
        assert_eq!(e.fingers.ids(), [1]);
        assert!((e.u - P[0]).abs() < 1.0 && (e.v - P[1]).abs() < 1.0);
        assert_eq!(e.start_us, 0);
    }

    #[test]
    fn without_double_taps_a_tap_fires_at_once() {
        let mut s = Session::with(GestureConfig {
            double_tap_gap_us: 0,
            ..GestureConfig::default()
        });
        s.hold(&[1], &[P], 6);
        assert_eq!(s.kinds(), [GestureKind::Tap]);
    }

    #[test]
    fn two_taps_close_in_time_and_place_are_one_double_tap() {
        let mut s = Session::new();
        s.hold(&[1], &[P], 6);
        s.idle(8);
        s.hold(&[2], &[[P[0] + 10.0, P[1]]], 6);
        s.idle(30);
        assert_eq!(s.kinds(), [GestureKind::DoubleTap]);
        assert_eq!(s.out[0].fingers.count, 1);
    }

    #[test]
    fn two_taps_far_apart_or_late_are_two_taps() {
        let mut s = Session::new();
        s.hold(&[1], &[P], 6);
        s.idle(8);
        s.hold(&[2], &[[P[0] + 200.0, P[1]]], 6);
        s.idle(30);
        assert_eq!(s.kinds(), [GestureKind::Tap, GestureKind::Tap]);
        let mut s = Session::new();
        s.hold(&[1], &[P], 6);
        s.idle(25);
        s.hold(&[2], &[P], 6);
        s.idle(30);
        assert_eq!(s.kinds(), [GestureKind::Tap, GestureKind::Tap]);
    }

    #[test]
    fn a_tap_then_a_drag_is_a_tap_then_a_drag_in_order() {
        let mut s = Session::new();
        s.hold(&[1], &[P], 6);
        s.idle(5);
        s.trace(&[2], 40, |_, t| [P[0] + 150.0 * t, P[1]]);
        s.idle(30);
        assert_eq!(s.kinds(), [GestureKind::Tap, GestureKind::Drag]);
    }

    #[test]
    fn a_held_touch_is_a_touch_with_its_finger_count_for_one_to_five_fingers() {
        for n in 1..=5 {
            let mut s = Session::new();
            let ids: Vec<u16, FINGERS> = (1..=n as u16).collect();
            s.hold(&ids, &spread(n), 25);
            s.idle(30);
            assert_eq!(s.kinds(), [GestureKind::Touch], "{n} fingers");
            let e = s.out[0];
            assert_eq!(usize::from(e.fingers.count), n);
            assert_eq!(e.fingers.ids(), ids.as_slice());
            let cu = 400.0 + 25.0 * (n - 1) as f32;
            assert!((e.u - cu).abs() < 1.0, "centroid {} vs {cu}", e.u);
            assert!(matches!(e.gesture, Gesture::Touch { held_us } if held_us > 450_000));
        }
    }

    #[test]
    fn fingers_arriving_within_the_window_form_one_group() {
        let mut s = Session::new();
        s.step(&[(1, Phase::Start, 400.0, 300.0)]);
        s.idle(3);
        s.step(&[(2, Phase::Start, 450.0, 300.0)]);
        s.idle(20);
        s.step(&[(1, Phase::End, 400.0, 300.0), (2, Phase::End, 450.0, 300.0)]);
        s.idle(30);
        assert_eq!(s.kinds(), [GestureKind::Touch]);
        assert_eq!(s.out[0].fingers.count, 2);
    }

    #[test]
    fn a_multi_finger_tap_and_long_press() {
        let mut s = Session::new();
        s.hold(&[1, 2, 3], &spread(3), 6);
        s.idle(30);
        assert_eq!(s.kinds(), [GestureKind::Tap]);
        assert_eq!(s.out[0].fingers.count, 3);
        let mut s = Session::new();
        s.hold(&[1, 2], &spread(2), 60);
        s.idle(30);
        assert_eq!(s.kinds(), [GestureKind::LongPress]);
        assert_eq!(s.out[0].fingers.count, 2);
    }

    #[test]
    fn a_long_press_fires_while_down_and_is_spent() {
        let mut s = Session::new();
        s.step(&[(1, Phase::Start, P[0], P[1])]);
        s.idle(44);
        assert!(s.out.is_empty(), "not yet at 1.47 s");
        s.idle(2);
        assert_eq!(s.kinds(), [GestureKind::LongPress]);
        // Moving and lifting afterwards fire nothing more.
        s.trace(&[1], 1, |_, _| [P[0] + 300.0, P[1]]);
        s.step(&[
            (1, Phase::Move, P[0] + 300.0, P[1]),
            (1, Phase::End, P[0] + 300.0, P[1]),
        ]);
        s.idle(30);
        assert_eq!(s.kinds(), [GestureKind::LongPress]);
    }

    #[test]
    fn a_tap_that_moves_becomes_a_drag_with_its_path() {
        let mut s = Session::new();
        // Comes down, stays a little, then moves 120 px right and 90 px down, slowly.
        s.step(&[(1, Phase::Start, P[0], P[1])]);
        s.step(&[(1, Phase::Move, P[0] + 2.0, P[1])]);
        for k in 1..=30 {
            let t = k as f32 / 30.0;
            s.step(&[(1, Phase::Move, P[0] + 120.0 * t, P[1] + 90.0 * t)]);
        }
        s.step(&[(1, Phase::End, P[0] + 120.0, P[1] + 90.0)]);
        assert_eq!(
            s.kinds(),
            [GestureKind::Drag],
            "fires at the lift, without waiting"
        );
        let e = s.out[0];
        let Gesture::Drag {
            start,
            end,
            length_px,
            duration_us,
        } = e.gesture
        else {
            panic!("{e:?}")
        };
        assert_eq!(start, P);
        assert_eq!(end, [P[0] + 120.0, P[1] + 90.0]);
        assert!((length_px - 150.0).abs() < 5.0, "{length_px}");
        assert_eq!(duration_us, 32 * FRAME_US);
        assert_eq!((e.u, e.v), (end[0], end[1]), "a drag is where it ended");
    }

    #[test]
    fn a_jitter_inside_the_slop_is_still_a_tap() {
        let mut s = Session::new();
        s.step(&[(1, Phase::Start, P[0], P[1])]);
        for k in 0..5 {
            let d = if k % 2 == 0 { 15.0 } else { -15.0 };
            s.step(&[(1, Phase::Move, P[0] + d, P[1])]);
        }
        s.step(&[(1, Phase::End, P[0], P[1])]);
        s.idle(30);
        assert_eq!(s.kinds(), [GestureKind::Tap]);
    }

    #[test]
    fn swipes_in_four_directions() {
        for (d, dir) in [
            ([1.0, 0.0], SwipeDirection::Right),
            ([-1.0, 0.0], SwipeDirection::Left),
            ([0.2, 1.0], SwipeDirection::Down),
            ([0.3, -1.0], SwipeDirection::Up),
        ] {
            let mut s = Session::new();
            // 200 px in 8 frames: 750 px/s.
            s.trace(&[1], 8, |_, t| {
                [P[0] + 200.0 * d[0] * t, P[1] + 200.0 * d[1] * t]
            });
            assert_eq!(s.kinds(), [GestureKind::Swipe], "{dir:?}");
            let Gesture::Swipe {
                direction,
                speed_px_s,
                ..
            } = s.out[0].gesture
            else {
                panic!()
            };
            assert_eq!(direction, dir);
            assert!(speed_px_s > 700.0, "{speed_px_s}");
        }
        assert_eq!(SwipeDirection::Left.as_str(), "left");
    }

    #[test]
    fn a_slow_or_long_fast_move_is_a_drag() {
        let mut s = Session::new();
        s.trace(&[1], 40, |_, t| [P[0] + 200.0 * t, P[1]]);
        assert_eq!(s.kinds(), [GestureKind::Drag]);
        let mut s = Session::new();
        // 750 px/s, but for a whole second: longer than a swipe.
        s.trace(&[1], 30, |_, t| [P[0] + 750.0 * t, P[1]]);
        assert_eq!(s.kinds(), [GestureKind::Drag]);
    }

    fn two(s: &mut Session, f: impl Fn(usize, f32) -> [f32; 2]) {
        s.trace(&[1, 2], 30, f);
        s.idle(30);
    }

    #[test]
    fn pinch_in_and_out() {
        for (from, to) in [(100.0f32, 200.0f32), (200.0, 80.0)] {
            let mut s = Session::new();
            two(&mut s, |k, t| {
                let half = 0.5 * (from + (to - from) * t);
                let sign = if k == 0 { -1.0 } else { 1.0 };
                [P[0] + sign * half, P[1]]
            });
            assert_eq!(s.kinds(), [GestureKind::Pinch]);
            let Gesture::Pinch { scale } = s.out[0].gesture else {
                panic!()
            };
            assert!((scale - to / from).abs() < 0.02, "{scale}");
            assert!((s.out[0].u - P[0]).abs() < 1.0, "the centroid");
            assert_eq!(s.out[0].fingers.ids(), [1, 2]);
        }
    }

    #[test]
    fn rotate_both_ways() {
        for turn in [40.0f32, -30.0] {
            let mut s = Session::new();
            two(&mut s, |k, t| {
                let a = (turn * t).to_radians();
                let r = if k == 0 { -60.0 } else { 60.0 };
                [P[0] + r * libm::cosf(a), P[1] + r * libm::sinf(a)]
            });
            assert_eq!(s.kinds(), [GestureKind::Rotate]);
            let Gesture::Rotate { angle_deg } = s.out[0].gesture else {
                panic!()
            };
            assert!((angle_deg - turn).abs() < 1.0, "{angle_deg} vs {turn}");
        }
    }

    #[test]
    fn two_and_three_finger_pan() {
        for n in [2usize, 3] {
            let mut s = Session::new();
            let ids: Vec<u16, FINGERS> = (1..=n as u16).collect();
            s.trace(&ids, 30, |k, t| {
                [400.0 + 60.0 * k as f32 + 150.0 * t, 300.0 - 80.0 * t]
            });
            s.idle(30);
            assert_eq!(s.kinds(), [GestureKind::Pan], "{n} fingers");
            let Gesture::Pan { du, dv } = s.out[0].gesture else {
                panic!()
            };
            // Decided at the first lift: the other fingers are one frame short.
            assert!(
                (du - 150.0).abs() < 5.0 && (dv + 80.0).abs() < 5.0,
                "{n}: {du} {dv}"
            );
        }
    }

    #[test]
    fn two_fingers_that_barely_move_are_ambiguous() {
        let mut s = Session::new();
        // Both move 25 px (beyond the slop) the same way: a 25 px pan, below 50.
        two(&mut s, |k, t| [400.0 + 80.0 * k as f32 + 25.0 * t, 300.0]);
        assert!(s.out.is_empty(), "{:?}", s.out);
        assert_eq!(s.ambiguous(), 1);
    }

    #[test]
    fn a_two_finger_touch_where_one_finger_lifts_early_fires_nothing() {
        let mut s = Session::new();
        s.step(&[
            (1, Phase::Start, 400.0, 300.0),
            (2, Phase::Start, 450.0, 300.0),
        ]);
        s.idle(5);
        s.step(&[(2, Phase::End, 450.0, 300.0)]);
        s.idle(20);
        s.step(&[(1, Phase::End, 400.0, 300.0)]);
        s.idle(30);
        assert!(s.out.is_empty(), "{:?}", s.out);
        assert_eq!(s.ambiguous(), 1);
        // The next gesture is recognised normally.
        s.hold(&[3], &[P], 20);
        s.idle(30);
        assert_eq!(s.kinds(), [GestureKind::Touch]);
    }

    #[test]
    fn a_two_finger_touch_lifted_within_the_window_is_a_two_finger_touch() {
        let mut s = Session::new();
        s.step(&[
            (1, Phase::Start, 400.0, 300.0),
            (2, Phase::Start, 450.0, 300.0),
        ]);
        s.idle(20);
        s.step(&[(2, Phase::End, 450.0, 300.0)]);
        s.idle(3);
        s.step(&[(1, Phase::End, 400.0, 300.0)]);
        s.idle(30);
        assert_eq!(s.kinds(), [GestureKind::Touch]);
        assert_eq!(s.out[0].fingers.count, 2);
    }

    #[test]
    fn a_pinch_where_one_finger_lifts_early_is_decided_at_that_lift() {
        let mut s = Session::new();
        s.trace(&[1, 2], 20, |k, t| {
            let half = 50.0 + 60.0 * t;
            [P[0] + if k == 0 { -half } else { half }, P[1]]
        });
        // (trace lifted both; now the same, but finger 2 lifts early and 1 goes on.)
        assert_eq!(s.kinds(), [GestureKind::Pinch]);
        let mut s = Session::new();
        s.step(&[
            (1, Phase::Start, 350.0, 300.0),
            (2, Phase::Start, 450.0, 300.0),
        ]);
        for k in 1..=15 {
            let d = 4.0 * k as f32;
            s.step(&[
                (1, Phase::Move, 350.0 - d, 300.0),
                (2, Phase::Move, 450.0 + d, 300.0),
            ]);
        }
        s.step(&[(2, Phase::End, 510.0, 300.0)]);
        assert_eq!(s.kinds(), [GestureKind::Pinch]);
        // Finger 1 drags on and lifts: nothing more.
        s.trace(&[], 1, |_, _| P);
        for k in 0..20 {
            s.step(&[(1, Phase::Move, 290.0 - 10.0 * k as f32, 300.0)]);
        }
        s.step(&[(1, Phase::End, 90.0, 300.0)]);
        s.idle(30);
        assert_eq!(s.kinds(), [GestureKind::Pinch]);
    }

    #[test]
    fn a_cancelled_touch_fires_nothing() {
        // A tap cancelled (source lost).
        let mut s = Session::new();
        s.step(&[(1, Phase::Start, P[0], P[1])]);
        s.idle(4);
        s.step(&[(1, Phase::Cancel, P[0], P[1])]);
        s.idle(30);
        assert!(s.out.is_empty());
        assert_eq!(s.stats.iter().map(|s| s.cancelled).sum::<u16>(), 1);
        // A drag cancelled.
        let mut s = Session::new();
        s.step(&[(1, Phase::Start, P[0], P[1])]);
        for k in 1..20 {
            s.step(&[(1, Phase::Move, P[0] + 10.0 * k as f32, P[1])]);
        }
        s.step(&[(1, Phase::Cancel, P[0] + 200.0, P[1])]);
        s.idle(30);
        assert!(s.out.is_empty());
        // One finger of a two-finger hold cancelled: the other's lift fires nothing.
        let mut s = Session::new();
        s.step(&[
            (1, Phase::Start, 400.0, 300.0),
            (2, Phase::Start, 450.0, 300.0),
        ]);
        s.idle(10);
        s.step(&[(2, Phase::Cancel, 450.0, 300.0)]);
        s.idle(3);
        s.step(&[(1, Phase::End, 400.0, 300.0)]);
        s.idle(30);
        assert!(s.out.is_empty());
        // A tap waiting for its double is not lost to a later cancel.
        let mut s = Session::new();
        s.hold(&[1], &[P], 6);
        s.step(&[(2, Phase::Start, P[0], P[1])]);
        s.step(&[(2, Phase::Cancel, P[0], P[1])]);
        s.idle(30);
        assert_eq!(s.kinds(), [GestureKind::Tap]);
    }

    #[test]
    fn a_late_finger_makes_the_group_ambiguous_until_all_are_up() {
        let mut s = Session::new();
        s.step(&[(1, Phase::Start, 400.0, 300.0)]);
        s.idle(15);
        s.step(&[(2, Phase::Start, 500.0, 300.0)]);
        s.idle(10);
        s.step(&[(1, Phase::End, 400.0, 300.0)]);
        s.idle(10);
        s.step(&[(2, Phase::End, 500.0, 300.0)]);
        s.idle(30);
        assert!(s.out.is_empty(), "{:?}", s.out);
        assert_eq!(s.ambiguous(), 1);
        // A sixth finger too.
        let mut s = Session::new();
        let ids: Vec<u16, FINGERS> = (1..=6).collect();
        s.hold(&ids, &spread(6), 20);
        s.idle(30);
        assert!(s.out.is_empty());
    }

    #[test]
    fn touches_beyond_capacity_are_refused_and_overflow_is_counted() {
        let mut r: Recogniser<2> = Recogniser::default();
        let ev = |id, phase, t_us| TouchEvent {
            frame: 0,
            t_us,
            sensor: 0,
            id,
            phase,
            u: 100.0 * f32::from(id),
            v: 0.0,
            x_mm: 0.0,
            y_mm: 0.0,
            height_mm: 0.0,
        };
        let mut out: Vec<GestureEvent, 0> = Vec::new();
        let s = r.update(
            FrameInfo { index: 0, t_us: 0 },
            &[
                ev(1, Phase::Start, 0),
                ev(2, Phase::Start, 0),
                ev(3, Phase::Start, 0),
            ],
            &mut out,
        );
        assert_eq!(s.touches_refused, 1);
        assert_eq!(r.touches_down(), 2);
        let s = r.update(
            FrameInfo {
                index: 60,
                t_us: 2_000_000,
            },
            &[],
            &mut out,
        );
        assert_eq!((s.emitted, s.dropped), (0, 1), "the long press did not fit");
        // Ends of unknown ids are ignored.
        let s = r.update(
            FrameInfo {
                index: 61,
                t_us: 2_033_333,
            },
            &[ev(9, Phase::End, 2_033_333)],
            &mut out,
        );
        assert_eq!(s, GestureStats::default());
    }

    #[test]
    fn finish_fires_a_waiting_tap() {
        let mut s = Session::new();
        s.hold(&[1], &[P], 6);
        let mut out: Vec<GestureEvent, 4> = Vec::new();
        s.r.finish(
            FrameInfo {
                index: 8,
                t_us: 8 * FRAME_US,
            },
            &mut out,
        );
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].kind(), GestureKind::Tap);
    }

    #[test]
    fn kinds_have_names() {
        for k in GestureKind::ALL {
            assert_eq!(GestureKind::from_name(k.as_str()), Some(k));
        }
        assert_eq!(GestureKind::from_name("wave"), None);
    }

    #[test]
    fn recogniser_state_size() {
        let bytes = core::mem::size_of::<Recogniser>();
        assert!(bytes < 1024, "size_of::<Recogniser>() = {bytes} bytes");
        // Only the list of ids down grows with the touch capacity: a u16 per
        // touch, give or take the alignment of the struct.
        let per_ten = core::mem::size_of::<Recogniser<{ MAX_TRACKS + 10 }>>() - bytes;
        assert!(
            per_ten <= 10 * core::mem::size_of::<u16>() + core::mem::align_of::<Recogniser>(),
            "ten more touches cost {per_ten} bytes"
        );
    }
}
