//! The CAN mapping of the wire messages: classic CAN frames with 8 data
//! bytes, one frame per event, in the style of AUTOSAR E2E profile 1.
//!
//! Every frame ends with a 4-bit alive counter (bits 48..52, one counter
//! per message, incremented modulo 16 for each frame of that message) and a
//! CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xor-out 0xFF) in byte 7, computed
//! over the 29- or 11-bit identifier as a little-endian `u32` (the "data
//! id", so a frame on the wrong identifier fails) followed by data bytes
//! 0..7. A [`Checker`] on the receiving side uses both to detect lost,
//! repeated and corrupted frames.
//!
//! Identifiers are `base + offset` ([`CanKind`]); the base is 11-bit by
//! default (0x300) or 29-bit. Signals are little-endian (Intel) bit fields
//! of the 8 data bytes read as one `u64`; [`SIGNALS`] lists them all, and
//! `docs/omnisurf.dbc` describes the same (a test keeps both in agreement).

use super::{Gesture, Health, Heartbeat, Touch, MM_SCALE, PX_SCALE};
use crate::event::{Phase, TouchEvent};

/// The frame check: CRC-8/SAE-J1850.
pub const CRC8: crc::Crc<u8> = crc::Crc::<u8>::new(&crc::CRC_8_SAE_J1850);

/// The default 11-bit base identifier.
pub const DEFAULT_BASE_ID: u32 = 0x300;

/// A CAN identifier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CanId {
    /// An 11-bit identifier.
    Standard(u16),
    /// A 29-bit identifier.
    Extended(u32),
}

impl CanId {
    /// The identifier's number.
    pub const fn raw(self) -> u32 {
        match self {
            Self::Standard(id) => id as u32,
            Self::Extended(id) => id,
        }
    }
    /// Whether this is a 29-bit identifier.
    pub const fn is_extended(self) -> bool {
        matches!(self, Self::Extended(_))
    }
    /// A standard identifier, if `id` fits 11 bits.
    pub const fn standard(id: u16) -> Option<Self> {
        if id <= 0x7FF {
            Some(Self::Standard(id))
        } else {
            None
        }
    }
    /// An extended identifier, if `id` fits 29 bits.
    pub const fn extended(id: u32) -> Option<Self> {
        if id <= 0x1FFF_FFFF {
            Some(Self::Extended(id))
        } else {
            None
        }
    }
}

/// A classic CAN data frame with 8 data bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    /// Identifier.
    pub id: CanId,
    /// Data bytes.
    pub data: [u8; 8],
}

/// Why a CAN frame is not one of ours, or a configuration is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CanError {
    /// The base identifier leaves no room for all messages in 11/29 bits.
    BadBaseId,
    /// The identifier is not one of our messages.
    UnknownId,
    /// The frame does not have 8 data bytes.
    BadLength,
    /// The CRC in byte 7 does not match.
    BadCrc,
    /// A field holds a value outside its range.
    BadField,
}

impl core::fmt::Display for CanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::BadBaseId => "base identifier leaves no room for every message",
            Self::UnknownId => "identifier is not an omnisurf message",
            Self::BadLength => "frame does not have 8 data bytes",
            Self::BadCrc => "bad CRC-8",
            Self::BadField => "field out of range",
        })
    }
}

impl core::error::Error for CanError {}

/// Our messages, by identifier offset from the base.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum CanKind {
    /// Heartbeat: health, touches down, fps, calibration id.
    Heartbeat = 0,
    /// A touch event in display coordinates.
    Touch = 1,
    /// The same touch event in surface coordinates (optional).
    TouchSurface = 2,
    /// Drop counters (sent with each heartbeat).
    Drops = 3,
    /// A gesture event.
    Gesture = 4,
}

/// Number of CAN messages.
pub const CAN_KINDS: usize = 5;

impl CanKind {
    /// All messages in offset order.
    pub const ALL: [Self; CAN_KINDS] = [
        Self::Heartbeat,
        Self::Touch,
        Self::TouchSurface,
        Self::Drops,
        Self::Gesture,
    ];
    /// The kind at an identifier offset.
    pub const fn from_offset(o: u32) -> Option<Self> {
        match o {
            0 => Some(Self::Heartbeat),
            1 => Some(Self::Touch),
            2 => Some(Self::TouchSurface),
            3 => Some(Self::Drops),
            4 => Some(Self::Gesture),
            _ => None,
        }
    }
    /// The message name in the DBC file.
    pub const fn dbc_name(self) -> &'static str {
        match self {
            Self::Heartbeat => "OmniHeartbeat",
            Self::Touch => "OmniTouch",
            Self::TouchSurface => "OmniTouchSurface",
            Self::Drops => "OmniDrops",
            Self::Gesture => "OmniGesture",
        }
    }
}

/// Which identifiers the messages use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CanConfig {
    base: u32,
    extended: bool,
}

impl Default for CanConfig {
    fn default() -> Self {
        Self {
            base: DEFAULT_BASE_ID,
            extended: false,
        }
    }
}

impl CanConfig {
    /// A configuration with base identifier `base`, 29-bit if `extended`.
    pub const fn new_checked(base: u32, extended: bool) -> Result<Self, CanError> {
        let max = if extended { 0x1FFF_FFFF } else { 0x7FF };
        if base > max - (CAN_KINDS as u32 - 1) {
            return Err(CanError::BadBaseId);
        }
        Ok(Self { base, extended })
    }
    /// The base identifier.
    pub const fn base(&self) -> u32 {
        self.base
    }
    /// Whether identifiers are 29-bit.
    pub const fn extended(&self) -> bool {
        self.extended
    }
    /// The identifier of a message.
    pub const fn id(&self, kind: CanKind) -> CanId {
        let raw = self.base + kind as u32;
        if self.extended {
            CanId::Extended(raw)
        } else {
            CanId::Standard(raw as u16)
        }
    }
    /// The message an identifier belongs to.
    pub fn kind_of(&self, id: CanId) -> Option<CanKind> {
        if id.is_extended() != self.extended {
            return None;
        }
        CanKind::from_offset(id.raw().checked_sub(self.base)?)
    }
}

// ---- signals ------------------------------------------------------------

/// One signal: a little-endian bit field of the 8 data bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Signal {
    /// The message it belongs to.
    pub message: CanKind,
    /// Its name in the DBC file.
    pub name: &'static str,
    /// First bit (Intel numbering: bit `i` is bit `i % 8` of byte `i / 8`).
    pub start: u8,
    /// Length in bits.
    pub len: u8,
    /// Two's complement.
    pub signed: bool,
    /// Physical value = raw × factor + offset.
    pub factor: f32,
    /// Physical offset.
    pub offset: f32,
    /// Unit, as in the DBC file.
    pub unit: &'static str,
}

const fn sig(
    message: CanKind,
    name: &'static str,
    start: u8,
    len: u8,
    signed: bool,
    factor: f32,
    unit: &'static str,
) -> Signal {
    Signal {
        message,
        name,
        start,
        len,
        signed,
        factor,
        offset: 0.0,
        unit,
    }
}

use CanKind as K;

/// Signals of `OmniHeartbeat`.
pub mod heartbeat {
    use super::*;
    /// Source health: 0 ok, 1 lost, 2 ended.
    pub const HEALTH: Signal = sig(K::Heartbeat, "Health", 0, 2, false, 1.0, "");
    /// Sensor index (low 2 bits).
    pub const SENSOR: Signal = sig(K::Heartbeat, "HbSensor", 2, 2, false, 1.0, "");
    /// Touches down (saturating at 15).
    pub const TOUCHES: Signal = sig(K::Heartbeat, "TouchesDown", 4, 4, false, 1.0, "");
    /// Frames per second.
    pub const FPS: Signal = sig(K::Heartbeat, "Fps", 8, 16, false, 0.01, "Hz");
    /// Low 16 bits of the calibration id.
    pub const CALIB: Signal = sig(K::Heartbeat, "CalibrationId", 24, 16, false, 1.0, "");
    /// Heartbeat interval, 10 ms units.
    pub const INTERVAL: Signal = sig(K::Heartbeat, "HbInterval", 40, 8, false, 10.0, "ms");
    /// Alive counter.
    pub const ALIVE: Signal = sig(K::Heartbeat, "HbAlive", 48, 4, false, 1.0, "");
    /// CRC-8.
    pub const CRC: Signal = sig(K::Heartbeat, "HbCrc", 56, 8, false, 1.0, "");
}

/// Signals of `OmniTouch`.
pub mod touch {
    use super::*;
    /// Touch id (low 8 bits).
    pub const ID: Signal = sig(K::Touch, "TouchId", 0, 8, false, 1.0, "");
    /// Phase: 0 start, 1 move, 2 end, 3 cancel.
    pub const PHASE: Signal = sig(K::Touch, "Phase", 8, 2, false, 1.0, "");
    /// Touches down (saturating at 7).
    pub const FINGERS: Signal = sig(K::Touch, "Fingers", 10, 3, false, 1.0, "");
    /// Sensor index (low 3 bits).
    pub const SENSOR: Signal = sig(K::Touch, "TouchSensor", 13, 3, false, 1.0, "");
    /// Display u.
    pub const U: Signal = sig(K::Touch, "U", 16, 16, false, 0.125, "px");
    /// Display v.
    pub const V: Signal = sig(K::Touch, "V", 32, 16, false, 0.125, "px");
    /// Alive counter.
    pub const ALIVE: Signal = sig(K::Touch, "TouchAlive", 48, 4, false, 1.0, "");
    /// CRC-8.
    pub const CRC: Signal = sig(K::Touch, "TouchCrc", 56, 8, false, 1.0, "");
}

/// Signals of `OmniTouchSurface`.
pub mod surface {
    use super::*;
    /// Touch id (low 8 bits).
    pub const ID: Signal = sig(K::TouchSurface, "SurfTouchId", 0, 8, false, 1.0, "");
    /// Surface x.
    pub const X: Signal = sig(K::TouchSurface, "X", 8, 16, true, 0.1, "mm");
    /// Surface y.
    pub const Y: Signal = sig(K::TouchSurface, "Y", 24, 16, true, 0.1, "mm");
    /// Height above the surface.
    pub const HEIGHT: Signal = sig(K::TouchSurface, "Height", 40, 8, true, 0.5, "mm");
    /// Alive counter.
    pub const ALIVE: Signal = sig(K::TouchSurface, "SurfAlive", 48, 4, false, 1.0, "");
    /// CRC-8.
    pub const CRC: Signal = sig(K::TouchSurface, "SurfCrc", 56, 8, false, 1.0, "");
}

/// Signals of `OmniDrops` (low bits of running totals: take differences
/// modulo 2^len).
pub mod drops {
    use super::*;
    /// Frames dropped as bad.
    pub const FRAMES: Signal = sig(K::Drops, "FramesDropped", 0, 12, false, 1.0, "");
    /// Zone points dropped for capacity.
    pub const POINTS: Signal = sig(K::Drops, "PointsDropped", 12, 16, false, 1.0, "");
    /// Events dropped for capacity.
    pub const EVENTS: Signal = sig(K::Drops, "EventsDropped", 28, 12, false, 1.0, "");
    /// Messages dropped by the sink queue.
    pub const SINK: Signal = sig(K::Drops, "SinkDropped", 40, 8, false, 1.0, "");
    /// Alive counter.
    pub const ALIVE: Signal = sig(K::Drops, "DropsAlive", 48, 4, false, 1.0, "");
    /// CRC-8.
    pub const CRC: Signal = sig(K::Drops, "DropsCrc", 56, 8, false, 1.0, "");
}

/// Signals of `OmniGesture`.
pub mod gesture {
    use super::*;
    /// Gesture kind.
    pub const KIND: Signal = sig(K::Gesture, "GestureKind", 0, 8, false, 1.0, "");
    /// Fingers in the gesture (saturating at 15).
    pub const FINGERS: Signal = sig(K::Gesture, "GestureFingers", 8, 4, false, 1.0, "");
    /// Sensor index (low 4 bits).
    pub const SENSOR: Signal = sig(K::Gesture, "GestureSensor", 12, 4, false, 1.0, "");
    /// Command code.
    pub const COMMAND: Signal = sig(K::Gesture, "Command", 16, 16, false, 1.0, "");
    /// Gesture id (low 8 bits).
    pub const ID: Signal = sig(K::Gesture, "GestureId", 32, 8, false, 1.0, "");
    /// Alive counter.
    pub const ALIVE: Signal = sig(K::Gesture, "GestureAlive", 48, 4, false, 1.0, "");
    /// CRC-8.
    pub const CRC: Signal = sig(K::Gesture, "GestureCrc", 56, 8, false, 1.0, "");
}

/// Every signal of every message.
pub const SIGNALS: [Signal; 35] = [
    heartbeat::HEALTH,
    heartbeat::SENSOR,
    heartbeat::TOUCHES,
    heartbeat::FPS,
    heartbeat::CALIB,
    heartbeat::INTERVAL,
    heartbeat::ALIVE,
    heartbeat::CRC,
    touch::ID,
    touch::PHASE,
    touch::FINGERS,
    touch::SENSOR,
    touch::U,
    touch::V,
    touch::ALIVE,
    touch::CRC,
    surface::ID,
    surface::X,
    surface::Y,
    surface::HEIGHT,
    surface::ALIVE,
    surface::CRC,
    drops::FRAMES,
    drops::POINTS,
    drops::EVENTS,
    drops::SINK,
    drops::ALIVE,
    drops::CRC,
    gesture::KIND,
    gesture::FINGERS,
    gesture::SENSOR,
    gesture::COMMAND,
    gesture::ID,
    gesture::ALIVE,
    gesture::CRC,
];

impl Signal {
    fn mask(&self) -> u64 {
        if self.len >= 64 {
            u64::MAX
        } else {
            (1u64 << self.len) - 1
        }
    }
    /// The raw (unsigned) bits of this signal in a frame's data.
    pub fn get(&self, data: &[u8; 8]) -> u64 {
        (u64::from_le_bytes(*data) >> self.start) & self.mask()
    }
    /// The raw value, sign-extended if the signal is signed.
    pub fn get_signed(&self, data: &[u8; 8]) -> i64 {
        let raw = self.get(data);
        if self.signed && self.len > 0 && self.len < 64 && raw >> (self.len - 1) & 1 == 1 {
            (raw | !self.mask()) as i64
        } else {
            raw as i64
        }
    }
    /// Stores the low `len` bits of `raw`.
    pub fn set(&self, data: &mut [u8; 8], raw: u64) {
        let mut bits = u64::from_le_bytes(*data);
        bits &= !(self.mask() << self.start);
        bits |= (raw & self.mask()) << self.start;
        *data = bits.to_le_bytes();
    }
    /// The physical value of the signal.
    pub fn physical(&self, data: &[u8; 8]) -> f32 {
        self.get_signed(data) as f32 * self.factor + self.offset
    }
}

// ---- messages -------------------------------------------------------------

/// `OmniTouch`: a touch event in display coordinates (1/8 px).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanTouch {
    /// Touch id, low 8 bits.
    pub id: u8,
    /// Phase.
    pub phase: Phase,
    /// Touches down, 0..=7 (saturated).
    pub fingers: u8,
    /// Sensor, 0..=7.
    pub sensor: u8,
    /// Display u, 1/8 px.
    pub u: u16,
    /// Display v, 1/8 px.
    pub v: u16,
}

/// `OmniTouchSurface`: the same touch in surface coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanTouchSurface {
    /// Touch id, low 8 bits.
    pub id: u8,
    /// Surface x, 0.1 mm.
    pub x: i16,
    /// Surface y, 0.1 mm.
    pub y: i16,
    /// Height, 0.5 mm.
    pub height: i8,
}

/// `OmniHeartbeat`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanHeartbeat {
    /// Source health.
    pub health: Health,
    /// Sensor, 0..=3.
    pub sensor: u8,
    /// Touches down, 0..=15 (saturated).
    pub touches: u8,
    /// Frames per second × 100.
    pub fps_centi: u16,
    /// Calibration id, low 16 bits.
    pub calibration_id: u16,
    /// Heartbeat interval, 10 ms units.
    pub interval_10ms: u8,
}

/// `OmniDrops`: low bits of the running drop totals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanDrops {
    /// Frames dropped, low 12 bits.
    pub frames: u16,
    /// Points dropped, low 16 bits.
    pub points: u16,
    /// Events dropped, low 12 bits.
    pub events: u16,
    /// Sink drops, low 8 bits.
    pub sink: u8,
}

/// `OmniGesture`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanGesture {
    /// Gesture kind.
    pub gesture: u8,
    /// Fingers, 0..=15 (saturated).
    pub fingers: u8,
    /// Sensor, 0..=15.
    pub sensor: u8,
    /// Command code.
    pub command: u16,
    /// Gesture id, low 8 bits.
    pub id: u8,
}

/// One of our CAN messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CanMessage {
    /// `OmniHeartbeat`.
    Heartbeat(CanHeartbeat),
    /// `OmniTouch`.
    Touch(CanTouch),
    /// `OmniTouchSurface`.
    TouchSurface(CanTouchSurface),
    /// `OmniDrops`.
    Drops(CanDrops),
    /// `OmniGesture`.
    Gesture(CanGesture),
}

fn sat_u16(x: f32, per_unit: f32) -> u16 {
    super::to_fixed_i32(x, per_unit).clamp(0, i32::from(u16::MAX)) as u16
}

fn sat_u8(x: impl Into<u32>, max: u8) -> u8 {
    u8::try_from(x.into()).unwrap_or(u8::MAX).min(max)
}

impl CanTouch {
    /// The CAN form of an event (u, v clamped to 0..8191.875 px).
    pub fn from_event(e: &TouchEvent, fingers: u16) -> Self {
        Self {
            id: e.id as u8,
            phase: e.phase,
            fingers: sat_u8(fingers, 7),
            sensor: e.sensor & 7,
            u: sat_u16(e.u, 8.0),
            v: sat_u16(e.v, 8.0),
        }
    }
    /// From the serial wire form.
    pub fn from_wire(t: &Touch) -> Self {
        Self {
            id: t.id as u8,
            phase: t.phase,
            fingers: t.fingers.min(7),
            sensor: t.sensor & 7,
            u: (t.u / 2).clamp(0, i32::from(u16::MAX)) as u16,
            v: (t.v / 2).clamp(0, i32::from(u16::MAX)) as u16,
        }
    }
}

impl CanTouchSurface {
    /// The CAN form of an event's surface position (saturating).
    pub fn from_event(e: &TouchEvent) -> Self {
        Self {
            id: e.id as u8,
            x: super::to_fixed_i16(e.x_mm, 10.0),
            y: super::to_fixed_i16(e.y_mm, 10.0),
            height: super::to_fixed_i32(e.height_mm, 2.0).clamp(-128, 127) as i8,
        }
    }
    /// From the serial wire form.
    pub fn from_wire(t: &Touch) -> Self {
        let f = |v: i32| (v / 10).clamp(i32::from(i16::MIN), i32::from(i16::MAX)) as i16;
        Self {
            id: t.id as u8,
            x: f(t.x),
            y: f(t.y),
            height: (i32::from(t.height) / 50).clamp(-128, 127) as i8,
        }
    }
}

impl CanHeartbeat {
    /// From the serial wire form.
    pub fn from_wire(h: &Heartbeat) -> Self {
        Self {
            health: h.health,
            sensor: h.sensor & 3,
            touches: sat_u8(h.touches, 15),
            fps_centi: h.fps_centi,
            calibration_id: h.calibration_id as u16,
            interval_10ms: sat_u8(h.interval_ms / 10, u8::MAX),
        }
    }
}

impl CanDrops {
    /// From the serial wire form (low bits of each counter).
    pub fn from_wire(h: &Heartbeat) -> Self {
        Self {
            frames: (h.frames_dropped & 0xFFF) as u16,
            points: h.points_dropped as u16,
            events: (h.events_dropped & 0xFFF) as u16,
            sink: h.sink_dropped as u8,
        }
    }
}

impl CanGesture {
    /// From the serial wire form.
    pub fn from_wire(g: &Gesture) -> Self {
        Self {
            gesture: g.gesture,
            fingers: g.fingers.min(15),
            sensor: g.sensor & 15,
            command: g.command,
            id: g.id as u8,
        }
    }
}

/// Touch ids in CAN are 8 bits, px scale 1/8: conversions for display.
impl CanTouch {
    /// u in pixels.
    pub fn u_px(&self) -> f32 {
        f32::from(self.u) / 8.0
    }
    /// v in pixels.
    pub fn v_px(&self) -> f32 {
        f32::from(self.v) / 8.0
    }
}

// Keep the scales of the serial format visible here for the reader.
const _: () = assert!(PX_SCALE == 16.0 && MM_SCALE == 100.0);

/// The CRC of a frame: over the identifier (u32 LE) and data bytes 0..7.
pub fn frame_crc(id: CanId, data: &[u8; 8]) -> u8 {
    let mut d = CRC8.digest();
    d.update(&id.raw().to_le_bytes());
    d.update(data.get(..7).unwrap_or(&[]));
    d.finalize()
}

impl CanMessage {
    /// Which message this is.
    pub const fn kind(&self) -> CanKind {
        match self {
            Self::Heartbeat(_) => CanKind::Heartbeat,
            Self::Touch(_) => CanKind::Touch,
            Self::TouchSurface(_) => CanKind::TouchSurface,
            Self::Drops(_) => CanKind::Drops,
            Self::Gesture(_) => CanKind::Gesture,
        }
    }

    /// The frame for this message with alive counter `alive` (low 4 bits).
    pub fn emit(&self, cfg: &CanConfig, alive: u8) -> CanFrame {
        let mut d = [0u8; 8];
        let alive_sig = match self {
            Self::Heartbeat(h) => {
                heartbeat::HEALTH.set(&mut d, h.health as u64);
                heartbeat::SENSOR.set(&mut d, h.sensor.into());
                heartbeat::TOUCHES.set(&mut d, h.touches.into());
                heartbeat::FPS.set(&mut d, h.fps_centi.into());
                heartbeat::CALIB.set(&mut d, h.calibration_id.into());
                heartbeat::INTERVAL.set(&mut d, h.interval_10ms.into());
                heartbeat::ALIVE
            }
            Self::Touch(t) => {
                touch::ID.set(&mut d, t.id.into());
                touch::PHASE.set(&mut d, super::phase_to_u8(t.phase).into());
                touch::FINGERS.set(&mut d, t.fingers.into());
                touch::SENSOR.set(&mut d, t.sensor.into());
                touch::U.set(&mut d, t.u.into());
                touch::V.set(&mut d, t.v.into());
                touch::ALIVE
            }
            Self::TouchSurface(s) => {
                surface::ID.set(&mut d, s.id.into());
                surface::X.set(&mut d, s.x as u16 as u64);
                surface::Y.set(&mut d, s.y as u16 as u64);
                surface::HEIGHT.set(&mut d, s.height as u8 as u64);
                surface::ALIVE
            }
            Self::Drops(x) => {
                drops::FRAMES.set(&mut d, x.frames.into());
                drops::POINTS.set(&mut d, x.points.into());
                drops::EVENTS.set(&mut d, x.events.into());
                drops::SINK.set(&mut d, x.sink.into());
                drops::ALIVE
            }
            Self::Gesture(g) => {
                gesture::KIND.set(&mut d, g.gesture.into());
                gesture::FINGERS.set(&mut d, g.fingers.into());
                gesture::SENSOR.set(&mut d, g.sensor.into());
                gesture::COMMAND.set(&mut d, g.command.into());
                gesture::ID.set(&mut d, g.id.into());
                gesture::ALIVE
            }
        };
        alive_sig.set(&mut d, u64::from(alive & 0x0F));
        let id = cfg.id(self.kind());
        let crc = frame_crc(id, &d);
        d[7] = crc;
        CanFrame { id, data: d }
    }

    /// Parses a frame: identifier, CRC and field ranges. Returns the message
    /// and its alive counter.
    pub fn parse(cfg: &CanConfig, frame: &CanFrame) -> Result<(Self, u8), CanError> {
        let kind = cfg.kind_of(frame.id).ok_or(CanError::UnknownId)?;
        let d = &frame.data;
        if frame_crc(frame.id, d) != d[7] {
            return Err(CanError::BadCrc);
        }
        let g = |s: Signal| s.get(d);
        let (msg, alive) = match kind {
            CanKind::Heartbeat => (
                Self::Heartbeat(CanHeartbeat {
                    health: Health::from_u8(g(heartbeat::HEALTH) as u8)
                        .ok_or(CanError::BadField)?,
                    sensor: g(heartbeat::SENSOR) as u8,
                    touches: g(heartbeat::TOUCHES) as u8,
                    fps_centi: g(heartbeat::FPS) as u16,
                    calibration_id: g(heartbeat::CALIB) as u16,
                    interval_10ms: g(heartbeat::INTERVAL) as u8,
                }),
                g(heartbeat::ALIVE),
            ),
            CanKind::Touch => (
                Self::Touch(CanTouch {
                    id: g(touch::ID) as u8,
                    phase: super::phase_from_u8(g(touch::PHASE) as u8).ok_or(CanError::BadField)?,
                    fingers: g(touch::FINGERS) as u8,
                    sensor: g(touch::SENSOR) as u8,
                    u: g(touch::U) as u16,
                    v: g(touch::V) as u16,
                }),
                g(touch::ALIVE),
            ),
            CanKind::TouchSurface => (
                Self::TouchSurface(CanTouchSurface {
                    id: g(surface::ID) as u8,
                    x: surface::X.get_signed(d) as i16,
                    y: surface::Y.get_signed(d) as i16,
                    height: surface::HEIGHT.get_signed(d) as i8,
                }),
                g(surface::ALIVE),
            ),
            CanKind::Drops => (
                Self::Drops(CanDrops {
                    frames: g(drops::FRAMES) as u16,
                    points: g(drops::POINTS) as u16,
                    events: g(drops::EVENTS) as u16,
                    sink: g(drops::SINK) as u8,
                }),
                g(drops::ALIVE),
            ),
            CanKind::Gesture => (
                Self::Gesture(CanGesture {
                    gesture: g(gesture::KIND) as u8,
                    fingers: g(gesture::FINGERS) as u8,
                    sensor: g(gesture::SENSOR) as u8,
                    command: g(gesture::COMMAND) as u16,
                    id: g(gesture::ID) as u8,
                }),
                g(gesture::ALIVE),
            ),
        };
        Ok((msg, alive as u8))
    }
}

/// The sending side: identifiers and one alive counter per message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Encoder {
    cfg: CanConfig,
    alive: [u8; CAN_KINDS],
}

impl Encoder {
    /// An encoder whose counters start at 0.
    pub const fn new(cfg: CanConfig) -> Self {
        Self {
            cfg,
            alive: [0; CAN_KINDS],
        }
    }
    /// The configuration.
    pub const fn config(&self) -> &CanConfig {
        &self.cfg
    }
    /// The next frame for `msg`, stepping that message's alive counter.
    pub fn encode(&mut self, msg: &CanMessage) -> CanFrame {
        let slot = self.alive.get_mut(msg.kind() as usize);
        let alive = slot.as_ref().map_or(0, |a| **a);
        if let Some(a) = slot {
            *a = (*a + 1) & 0x0F;
        }
        msg.emit(&self.cfg, alive)
    }
}

/// What a [`Checker`] says about one frame's alive counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AliveCheck {
    /// The first frame of this message.
    First,
    /// The counter advanced by one.
    InOrder,
    /// The counter repeated: the same frame again (or a stuck sender).
    Repeated,
    /// `n` frames of this message are missing (modulo 16).
    Lost(u8),
}

/// The receiving side: checks CRC and alive counters, per message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Checker {
    cfg: CanConfig,
    last: [Option<u8>; CAN_KINDS],
}

impl Checker {
    /// A checker that has seen nothing.
    pub const fn new(cfg: CanConfig) -> Self {
        Self {
            cfg,
            last: [None; CAN_KINDS],
        }
    }
    /// Parses and checks one frame. A frame with a bad CRC or an unknown
    /// identifier is an error and does not move the counters.
    pub fn check(&mut self, frame: &CanFrame) -> Result<(CanMessage, AliveCheck), CanError> {
        let (msg, alive) = CanMessage::parse(&self.cfg, frame)?;
        let slot = self.last.get_mut(msg.kind() as usize);
        let verdict = match slot.as_ref().and_then(|s| **s) {
            None => AliveCheck::First,
            Some(prev) => match alive.wrapping_sub(prev) & 0x0F {
                0 => AliveCheck::Repeated,
                1 => AliveCheck::InOrder,
                d => AliveCheck::Lost(d - 1),
            },
        };
        if let Some(s) = slot {
            *s = Some(alive);
        }
        Ok((msg, verdict))
    }
}
