//! Touch events to Linux multitouch protocol type B reports, apart from the
//! device (so it can be tested without a kernel).
//!
//! Each omnisurf touch (sensor and id) holds one slot from its `start` to its `end`; the
//! slot gets a fresh tracking id at `start` and `-1` at `end`. A `cancel`
//! marks the contact `MT_TOOL_PALM` in the frame's report and lifts it in a
//! second report right after, which is how the kernel's documentation and
//! libinput/Android tell "this touch was not meant" from a release. The
//! single-touch axes (`BTN_TOUCH`, `ABS_X`, `ABS_Y`) follow the oldest finger
//! down, as the kernel's own pointer emulation does.
//!
//! Only values that change are written, and a slot is selected only when a
//! value of it follows: the kernel's input core drops repeated values and
//! sends slot changes lazily, so what this module writes is exactly what a
//! reader of the evdev node receives.

use std::fmt;

use evdev::{AbsoluteAxisCode as Abs, EventType, KeyCode};
use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_sinks::Output;

/// `MT_TOOL_FINGER` (linux/input.h).
pub const MT_TOOL_FINGER: i32 = 0;
/// `MT_TOOL_PALM`: a contact to be cancelled.
pub const MT_TOOL_PALM: i32 = 2;
/// `MT_TOOL_MAX`: the tool-type axis' maximum.
pub const MT_TOOL_MAX: i32 = 0x0f;
/// The tracking-id axis' maximum; ids wrap after it.
pub const MAX_TRACKING_ID: i32 = 0xffff;

/// One input event (type, code, value), as written to uinput and read from
/// evdev; `SYN_REPORT` is left out (every report ends with one).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ev {
    /// Event type (`EV_ABS`, `EV_KEY`).
    pub kind: u16,
    /// Event code.
    pub code: u16,
    /// Value.
    pub value: i32,
}

impl Ev {
    /// An absolute-axis event.
    pub const fn abs(axis: Abs, value: i32) -> Self {
        Self {
            kind: EventType::ABSOLUTE.0,
            code: axis.0,
            value,
        }
    }
    /// A key event.
    pub const fn key(key: KeyCode, value: i32) -> Self {
        Self {
            kind: EventType::KEY.0,
            code: key.0,
            value,
        }
    }
}

impl fmt::Display for Ev {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match EventType(self.kind) {
            EventType::ABSOLUTE => write!(f, "{:?} {}", Abs(self.code), self.value),
            EventType::KEY => write!(f, "{:?} {}", KeyCode(self.code), self.value),
            t => write!(f, "{t:?} {} {}", self.code, self.value),
        }
    }
}

/// One slot: the kernel's cached values of it, and who holds it.
#[derive(Debug, Clone, Copy)]
struct Slot {
    /// The (sensor, touch id) holding it.
    touch: Option<(u8, u16)>,
    /// Cancelled in this frame: lifted in the frame's second report.
    closing: bool,
    /// When its touch started (for the single-touch pointer).
    since: u64,
    tracking: i32,
    x: i32,
    y: i32,
    tool: i32,
}

impl Slot {
    const FREE: Self = Self {
        touch: None,
        closing: false,
        since: 0,
        tracking: -1,
        x: 0,
        y: 0,
        tool: MT_TOOL_FINGER,
    };
    fn value(&mut self, axis: Abs) -> Option<&mut i32> {
        match axis {
            Abs::ABS_MT_TRACKING_ID => Some(&mut self.tracking),
            Abs::ABS_MT_POSITION_X => Some(&mut self.x),
            Abs::ABS_MT_POSITION_Y => Some(&mut self.y),
            Abs::ABS_MT_TOOL_TYPE => Some(&mut self.tool),
            _ => None,
        }
    }
}

/// The touchscreen's state as the kernel holds it, and the report being
/// built for the current frame.
#[derive(Debug, Clone)]
pub struct MtState {
    width: u32,
    height: u32,
    slots: Vec<Slot>,
    current: usize,
    next_tracking: i32,
    starts: u64,
    report: Vec<Ev>,
    btn_touch: bool,
    abs_x: i32,
    abs_y: i32,
}

impl MtState {
    /// A screen of `width` × `height` pixels with `slots` contacts (at least one).
    pub fn new(width: u32, height: u32, slots: u16) -> Self {
        Self {
            width: width.max(1),
            height: height.max(1),
            slots: vec![Slot::FREE; usize::from(slots.max(1))],
            current: 0,
            next_tracking: 0,
            starts: 0,
            report: Vec::new(),
            btn_touch: false,
            abs_x: 0,
            abs_y: 0,
        }
    }

    /// Takes one output. Returns whether a touch event found (or got) a slot
    /// (`None` for other outputs), and at a frame's end the reports to
    /// write, each to be followed by `SYN_REPORT`. A heartbeat also ends a
    /// frame left open: the touches that the end of a source cancels come
    /// with no frame end after them, only the last heartbeat.
    pub fn handle(&mut self, out: &Output) -> (Option<bool>, Vec<Vec<Ev>>) {
        match out {
            Output::Touch { event, .. } => (Some(self.touch(event)), Vec::new()),
            Output::FrameEnd { .. } => (None, self.finish_frame()),
            Output::Heartbeat { .. } if self.frame_open() => (None, self.finish_frame()),
            Output::Gesture { .. } | Output::Heartbeat { .. } => (None, Vec::new()),
        }
    }

    /// Whether touch events since the last frame end wait to be written.
    fn frame_open(&self) -> bool {
        !self.report.is_empty() || self.slots.iter().any(|s| s.closing)
    }

    /// Adds one touch event to the frame's report; false when it has no slot
    /// (all slots taken at its start).
    pub fn touch(&mut self, e: &TouchEvent) -> bool {
        let x = to_pixel(e.u, self.width);
        let y = to_pixel(e.v, self.height);
        let held = self
            .slots
            .iter()
            .position(|s| s.touch == Some((e.sensor, e.id)) && !s.closing);
        let slot = match (e.phase, held) {
            (_, Some(i)) => i,
            (Phase::Start, None) => {
                let Some(i) = self
                    .slots
                    .iter()
                    .position(|s| s.touch.is_none() && !s.closing)
                else {
                    return false;
                };
                let tracking = self.next_tracking;
                self.next_tracking = if tracking >= MAX_TRACKING_ID {
                    0
                } else {
                    tracking + 1
                };
                self.starts += 1;
                if let Some(s) = self.slots.get_mut(i) {
                    s.touch = Some((e.sensor, e.id));
                    s.since = self.starts;
                }
                self.put(i, Abs::ABS_MT_TRACKING_ID, tracking);
                self.put(i, Abs::ABS_MT_TOOL_TYPE, MT_TOOL_FINGER);
                i
            }
            (_, None) => return false,
        };
        self.put(slot, Abs::ABS_MT_POSITION_X, x);
        self.put(slot, Abs::ABS_MT_POSITION_Y, y);
        match e.phase {
            Phase::Start | Phase::Move => {}
            Phase::End => {
                self.put(slot, Abs::ABS_MT_TRACKING_ID, -1);
                if let Some(s) = self.slots.get_mut(slot) {
                    s.touch = None;
                }
            }
            Phase::Cancel => {
                self.put(slot, Abs::ABS_MT_TOOL_TYPE, MT_TOOL_PALM);
                if let Some(s) = self.slots.get_mut(slot) {
                    s.closing = true;
                }
            }
        }
        true
    }

    /// Ends the frame: the single-touch axes, then the reports (the frame's,
    /// and one lifting cancelled contacts), empty ones left out.
    pub fn finish_frame(&mut self) -> Vec<Vec<Ev>> {
        let oldest = self
            .slots
            .iter()
            .filter(|s| s.touch.is_some() && !s.closing)
            .min_by_key(|s| s.since)
            .map(|s| (s.x, s.y));
        if self.btn_touch != oldest.is_some() {
            self.btn_touch = oldest.is_some();
            self.report
                .push(Ev::key(KeyCode::BTN_TOUCH, i32::from(self.btn_touch)));
        }
        if let Some((x, y)) = oldest {
            if x != self.abs_x {
                self.abs_x = x;
                self.report.push(Ev::abs(Abs::ABS_X, x));
            }
            if y != self.abs_y {
                self.abs_y = y;
                self.report.push(Ev::abs(Abs::ABS_Y, y));
            }
        }
        let mut reports = Vec::new();
        if !self.report.is_empty() {
            reports.push(std::mem::take(&mut self.report));
        }
        for i in 0..self.slots.len() {
            if self.slots.get(i).is_some_and(|s| s.closing) {
                self.put(i, Abs::ABS_MT_TRACKING_ID, -1);
                if let Some(s) = self.slots.get_mut(i) {
                    *s = Slot {
                        touch: None,
                        closing: false,
                        ..*s
                    };
                }
            }
        }
        if !self.report.is_empty() {
            reports.push(std::mem::take(&mut self.report));
        }
        reports
    }

    /// Writes `axis = value` for `slot` if it changes the kernel's value,
    /// selecting the slot first if another one is current.
    fn put(&mut self, slot: usize, axis: Abs, value: i32) {
        let Some(cached) = self.slots.get_mut(slot).and_then(|s| s.value(axis)) else {
            return;
        };
        if *cached == value {
            return;
        }
        *cached = value;
        if slot != self.current {
            self.current = slot;
            self.report.push(Ev::abs(
                Abs::ABS_MT_SLOT,
                i32::try_from(slot).unwrap_or(i32::MAX),
            ));
        }
        self.report.push(Ev::abs(axis, value));
    }
}

/// A display coordinate as a pixel on an axis of `size` pixels (NaN to 0).
fn to_pixel(c: f32, size: u32) -> i32 {
    let max = i32::try_from(size.saturating_sub(1)).unwrap_or(i32::MAX);
    if c.is_finite() {
        (c.round() as i32).clamp(0, max)
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    const ABS_X: Abs = Abs::ABS_X;
    const ABS_Y: Abs = Abs::ABS_Y;
    const ABS_MT_SLOT: Abs = Abs::ABS_MT_SLOT;
    const ABS_MT_TRACKING_ID: Abs = Abs::ABS_MT_TRACKING_ID;
    const ABS_MT_POSITION_X: Abs = Abs::ABS_MT_POSITION_X;
    const ABS_MT_POSITION_Y: Abs = Abs::ABS_MT_POSITION_Y;
    const ABS_MT_TOOL_TYPE: Abs = Abs::ABS_MT_TOOL_TYPE;

    fn ev(frame: u32, id: u16, phase: Phase, u: f32, v: f32) -> Output {
        Output::Touch {
            event: TouchEvent {
                frame,
                t_us: u64::from(frame) * 33_333,
                sensor: 0,
                id,
                phase,
                u,
                v,
                x_mm: 0.0,
                y_mm: 0.0,
                height_mm: 0.0,
            },
            fingers: 0,
        }
    }

    fn end(frame: u32) -> Output {
        Output::FrameEnd { frame, t_us: 0 }
    }

    fn play(state: &mut MtState, outs: &[Output]) -> Vec<Vec<Ev>> {
        outs.iter().flat_map(|o| state.handle(o).1).collect()
    }

    #[test]
    fn two_fingers_and_a_cancel_in_protocol_b() {
        let mut s = MtState::new(1024, 768, 10);
        let reports = play(
            &mut s,
            &[
                ev(0, 5, Phase::Start, 100.2, 200.7),
                end(0),
                ev(1, 5, Phase::Move, 110.0, 200.6),
                ev(1, 9, Phase::Start, 500.0, 300.0),
                end(1),
                ev(2, 5, Phase::End, 110.0, 200.6),
                ev(2, 9, Phase::Move, 510.0, 305.0),
                end(2),
                ev(3, 9, Phase::Cancel, 510.0, 305.0),
                end(3),
                ev(4, 3, Phase::Start, 2000.0, -4.0),
                end(4),
            ],
        );
        let a = Ev::abs;
        assert_eq!(
            reports,
            vec![
                vec![
                    a(ABS_MT_TRACKING_ID, 0),
                    a(ABS_MT_POSITION_X, 100),
                    a(ABS_MT_POSITION_Y, 201),
                    Ev::key(KeyCode::BTN_TOUCH, 1),
                    a(ABS_X, 100),
                    a(ABS_Y, 201),
                ],
                vec![
                    a(ABS_MT_POSITION_X, 110),
                    a(ABS_MT_SLOT, 1),
                    a(ABS_MT_TRACKING_ID, 1),
                    a(ABS_MT_POSITION_X, 500),
                    a(ABS_MT_POSITION_Y, 300),
                    a(ABS_X, 110),
                ],
                vec![
                    a(ABS_MT_SLOT, 0),
                    a(ABS_MT_TRACKING_ID, -1),
                    a(ABS_MT_SLOT, 1),
                    a(ABS_MT_POSITION_X, 510),
                    a(ABS_MT_POSITION_Y, 305),
                    a(ABS_X, 510),
                    a(ABS_Y, 305),
                ],
                vec![
                    a(ABS_MT_TOOL_TYPE, MT_TOOL_PALM),
                    Ev::key(KeyCode::BTN_TOUCH, 0)
                ],
                vec![a(ABS_MT_TRACKING_ID, -1)],
                // The freed slot 0 again, clamped to the screen.
                vec![
                    a(ABS_MT_SLOT, 0),
                    a(ABS_MT_TRACKING_ID, 2),
                    a(ABS_MT_POSITION_X, 1023),
                    a(ABS_MT_POSITION_Y, 0),
                    Ev::key(KeyCode::BTN_TOUCH, 1),
                    a(ABS_X, 1023),
                    a(ABS_Y, 0),
                ],
            ]
        );
    }

    #[test]
    fn a_palm_slot_is_a_finger_again_and_full_slots_refuse() {
        let mut s = MtState::new(100, 100, 1);
        play(
            &mut s,
            &[
                ev(0, 1, Phase::Start, 1.0, 1.0),
                ev(0, 1, Phase::Cancel, 1.0, 1.0),
                end(0),
            ],
        );
        let (_, r) = s.handle(&ev(1, 2, Phase::Start, 1.0, 1.0));
        assert!(r.is_empty());
        assert_eq!(s.handle(&ev(1, 3, Phase::Start, 5.0, 5.0)).0, Some(false));
        assert_eq!(s.handle(&ev(1, 3, Phase::Move, 5.0, 5.0)).0, Some(false));
        let r = s.finish_frame();
        assert_eq!(
            r,
            vec![vec![
                Ev::abs(ABS_MT_TRACKING_ID, 1),
                Ev::abs(ABS_MT_TOOL_TYPE, MT_TOOL_FINGER),
                Ev::key(KeyCode::BTN_TOUCH, 1),
                Ev::abs(ABS_X, 1),
                Ev::abs(ABS_Y, 1),
            ]]
        );
        assert!(
            s.finish_frame().is_empty(),
            "a frame without change writes nothing"
        );
    }

    #[test]
    fn the_last_heartbeat_ends_a_frame_left_open() {
        use omnisurf_core::wire::{Health, Heartbeat};
        let mut s = MtState::new(100, 100, 2);
        play(&mut s, &[ev(0, 1, Phase::Start, 1.0, 2.0), end(0)]);
        assert!(s.handle(&ev(0, 1, Phase::Cancel, 1.0, 2.0)).1.is_empty());
        let hb = Output::Heartbeat {
            t_us: 0,
            heartbeat: Heartbeat {
                frame: 0,
                sensor: 0,
                health: Health::Ended,
                fps_centi: 0,
                calibration_id: 0,
                frames_dropped: 0,
                points_dropped: 0,
                events_dropped: 0,
                sink_dropped: 0,
                touches: 0,
                interval_ms: 100,
            },
        };
        assert_eq!(
            s.handle(&hb).1,
            vec![
                vec![
                    Ev::abs(ABS_MT_TOOL_TYPE, MT_TOOL_PALM),
                    Ev::key(KeyCode::BTN_TOUCH, 0)
                ],
                vec![Ev::abs(ABS_MT_TRACKING_ID, -1)],
            ]
        );
        assert!(s.handle(&hb).1.is_empty());
    }

    #[test]
    fn tracking_ids_wrap_and_bad_coordinates_are_clamped() {
        let mut s = MtState::new(640, 480, 2);
        s.next_tracking = MAX_TRACKING_ID;
        play(
            &mut s,
            &[ev(0, 1, Phase::Start, f32::NAN, f32::INFINITY), end(0)],
        );
        assert_eq!(s.next_tracking, 0);
        assert_eq!(to_pixel(-3.0, 640), 0);
        assert_eq!(to_pixel(639.6, 640), 639);
        assert_eq!(to_pixel(1e30, 640), 639);
    }
}
