//! The binary message format for robot controllers: touch events, gesture
//! events and a heartbeat, with a CRC, framed by COBS on byte streams.
//!
//! The layout is documented byte by byte in `docs/protocol.md`; in short,
//! every message is
//!
//! ```text
//! +---------+------+-------------+----------+-----------+---------+---------+
//! | version | kind | payload_len | sequence | timestamp | payload | CRC-16  |
//! |   u8    |  u8  |     u16     |   u32    |  u64 (us) | n bytes |   u16   |
//! +---------+------+-------------+----------+-----------+---------+---------+
//! ```
//!
//! all little-endian, the CRC being CRC-16/IBM-3740 (a.k.a. CCITT-FALSE:
//! poly 0x1021, init 0xFFFF, not reflected, no final xor) over every byte
//! before it. Positions are fixed point: display coordinates in 1/16 pixel
//! (`i32`), surface coordinates in 1/100 mm (`i32`).
//!
//! The code follows smoltcp's `wire` module: a [`Packet`] wraps a buffer and
//! gives field accessors; [`Packet::new_checked`] validates the length so that
//! no accessor can go out of bounds afterwards; [`Repr`] is the parsed,
//! high-level form, with [`Repr::parse`], [`Repr::emit`] and
//! [`Repr::buffer_len`]. Nothing here allocates or panics: accessors on a
//! buffer that was not checked read zeros instead of indexing out of bounds,
//! and every fallible step returns a [`WireError`].
//!
//! ```
//! use omnisurf_core::wire::{Packet, Repr, Message, Heartbeat, Health};
//! let repr = Repr { seq: 7, t_us: 1_000_000, message: Message::Heartbeat(Heartbeat {
//!     frame: 30, sensor: 0, health: Health::Ok, fps_centi: 3000, calibration_id: 0xCAFE,
//!     frames_dropped: 0, points_dropped: 0, events_dropped: 0, sink_dropped: 0,
//!     touches: 0, interval_ms: 100 }) };
//! let mut buf = [0u8; 64];
//! let mut packet = Packet::new_unchecked(&mut buf[..repr.buffer_len()]);
//! repr.emit(&mut packet);
//! let packet = Packet::new_checked(&buf[..repr.buffer_len()]).unwrap();
//! assert_eq!(Repr::parse(&packet), Ok(repr));
//! ```

pub mod can;
pub mod cobs;

use crate::event::{Phase, TouchEvent};

/// The protocol version this code writes and reads.
pub const VERSION: u8 = 1;
/// Bytes in the header.
pub const HEADER_LEN: usize = 16;
/// Bytes in the CRC trailer.
pub const CRC_LEN: usize = 2;
/// Bytes in a touch payload.
pub const TOUCH_LEN: usize = 28;
/// Bytes in a gesture payload.
pub const GESTURE_LEN: usize = 28;
/// Bytes in a heartbeat payload.
pub const HEARTBEAT_LEN: usize = 32;
/// The longest message, header and CRC included.
pub const MAX_MESSAGE_LEN: usize = HEADER_LEN + HEARTBEAT_LEN + CRC_LEN;
/// The longest COBS frame, delimiter included.
pub const MAX_FRAME_LEN: usize = cobs::max_encoded_len(MAX_MESSAGE_LEN) + 1;

/// The CRC of a message: CRC-16/IBM-3740 (CCITT-FALSE).
pub const CRC16: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// Why a buffer is not a valid message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum WireError {
    /// Shorter than a header and CRC, or than its `payload_len` says.
    Truncated,
    /// Longer than its `payload_len` says.
    TrailingBytes,
    /// A version this code does not read.
    BadVersion(u8),
    /// A message kind this code does not know.
    UnknownKind(u8),
    /// `payload_len` is not the length of that kind's payload.
    BadLength,
    /// The CRC does not match.
    BadCrc,
    /// A field holds a value outside its range (e.g. phase 7).
    BadField,
    /// The output buffer is too small.
    BufferTooSmall,
    /// COBS framing is broken.
    Cobs(cobs::CobsError),
}

impl core::fmt::Display for WireError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Truncated => f.write_str("truncated message"),
            Self::TrailingBytes => f.write_str("bytes after the CRC"),
            Self::BadVersion(v) => write!(f, "unsupported version {v}"),
            Self::UnknownKind(k) => write!(f, "unknown message kind {k}"),
            Self::BadLength => f.write_str("payload length does not match the kind"),
            Self::BadCrc => f.write_str("bad CRC"),
            Self::BadField => f.write_str("field out of range"),
            Self::BufferTooSmall => f.write_str("buffer too small"),
            Self::Cobs(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for WireError {}

impl From<cobs::CobsError> for WireError {
    fn from(e: cobs::CobsError) -> Self {
        Self::Cobs(e)
    }
}

/// Message kinds (header byte 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Kind {
    /// A touch event.
    Touch = 1,
    /// A gesture event.
    Gesture = 2,
    /// A heartbeat / status message.
    Heartbeat = 3,
}

impl Kind {
    /// The kind for a header byte.
    pub const fn from_u8(b: u8) -> Option<Self> {
        match b {
            1 => Some(Self::Touch),
            2 => Some(Self::Gesture),
            3 => Some(Self::Heartbeat),
            _ => None,
        }
    }

    /// The payload length of this kind.
    pub const fn payload_len(self) -> usize {
        match self {
            Self::Touch => TOUCH_LEN,
            Self::Gesture => GESTURE_LEN,
            Self::Heartbeat => HEARTBEAT_LEN,
        }
    }
}

/// A phase as its wire value.
pub const fn phase_to_u8(p: Phase) -> u8 {
    match p {
        Phase::Start => 0,
        Phase::Move => 1,
        Phase::End => 2,
        Phase::Cancel => 3,
    }
}

/// The phase for a wire value.
pub const fn phase_from_u8(b: u8) -> Option<Phase> {
    match b {
        0 => Some(Phase::Start),
        1 => Some(Phase::Move),
        2 => Some(Phase::End),
        3 => Some(Phase::Cancel),
        _ => None,
    }
}

/// Health of a depth source, as a heartbeat reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Health {
    /// Frames are arriving.
    Ok = 0,
    /// The source was lost (device gone, or no frame for too long).
    Lost = 1,
    /// The source ended (a recording's end).
    Ended = 2,
}

impl Health {
    /// The health for a wire value.
    pub const fn from_u8(b: u8) -> Option<Self> {
        match b {
            0 => Some(Self::Ok),
            1 => Some(Self::Lost),
            2 => Some(Self::Ended),
            _ => None,
        }
    }

    /// The lower-case name used in logs and JSONL.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Lost => "lost",
            Self::Ended => "ended",
        }
    }
}

// ---- fixed point -------------------------------------------------------

/// Display pixels per unit of the wire's display coordinates (1/16 px).
pub const PX_SCALE: f32 = 16.0;
/// Millimetres per unit of the wire's surface coordinates (1/100 mm).
pub const MM_SCALE: f32 = 100.0;

/// `x * scale` rounded to the nearest `i32`, saturating; NaN becomes 0.
pub fn to_fixed_i32(x: f32, scale: f32) -> i32 {
    let v = libm::roundf(x * scale);
    if v.is_nan() {
        0
    } else if v >= i32::MAX as f32 {
        i32::MAX
    } else if v <= i32::MIN as f32 {
        i32::MIN
    } else {
        v as i32
    }
}

/// `x * scale` rounded to the nearest `i16`, saturating; NaN becomes 0.
pub fn to_fixed_i16(x: f32, scale: f32) -> i16 {
    let v = to_fixed_i32(x, scale);
    v.clamp(i32::from(i16::MIN), i32::from(i16::MAX)) as i16
}

// ---- byte access that cannot panic ------------------------------------

pub(crate) fn rd<const N: usize>(buf: &[u8], at: usize) -> [u8; N] {
    let mut out = [0u8; N];
    if let Some(s) = buf.get(at..at + N) {
        out.copy_from_slice(s);
    }
    out
}

pub(crate) fn wr(buf: &mut [u8], at: usize, bytes: &[u8]) {
    if let Some(s) = buf.get_mut(at..at + bytes.len()) {
        s.copy_from_slice(bytes);
    }
}

fn rd_u8(buf: &[u8], at: usize) -> u8 {
    buf.get(at).copied().unwrap_or(0)
}
fn rd_u16(buf: &[u8], at: usize) -> u16 {
    u16::from_le_bytes(rd(buf, at))
}
fn rd_u32(buf: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(rd(buf, at))
}
fn rd_i32(buf: &[u8], at: usize) -> i32 {
    i32::from_le_bytes(rd(buf, at))
}
fn rd_u64(buf: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(rd(buf, at))
}

/// Byte offsets of the header fields.
mod field {
    pub const VERSION: usize = 0;
    pub const KIND: usize = 1;
    pub const PAYLOAD_LEN: usize = 2;
    pub const SEQ: usize = 4;
    pub const TIMESTAMP: usize = 8;
}

// ---- Packet -----------------------------------------------------------

/// A message in a buffer, read and written in place.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Packet<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> Packet<T> {
    /// Wraps a buffer without checking it. Accessors then never panic, but
    /// read zeros where the buffer is short.
    pub const fn new_unchecked(buffer: T) -> Self {
        Self { buffer }
    }

    /// Wraps a buffer, checking that it holds a header, the payload that the
    /// header announces, and the CRC — and nothing more.
    pub fn new_checked(buffer: T) -> Result<Self, WireError> {
        let p = Self::new_unchecked(buffer);
        p.check_len()?;
        Ok(p)
    }

    /// Checks the buffer's length against the header.
    pub fn check_len(&self) -> Result<(), WireError> {
        let len = self.buffer.as_ref().len();
        if len < HEADER_LEN + CRC_LEN {
            return Err(WireError::Truncated);
        }
        let want = HEADER_LEN + usize::from(self.payload_len()) + CRC_LEN;
        if len < want {
            Err(WireError::Truncated)
        } else if len > want {
            Err(WireError::TrailingBytes)
        } else {
            Ok(())
        }
    }

    /// Returns the buffer.
    pub fn into_inner(self) -> T {
        self.buffer
    }

    /// Protocol version.
    pub fn version(&self) -> u8 {
        rd_u8(self.buffer.as_ref(), field::VERSION)
    }
    /// Message kind (raw).
    pub fn kind(&self) -> u8 {
        rd_u8(self.buffer.as_ref(), field::KIND)
    }
    /// Payload length in bytes.
    pub fn payload_len(&self) -> u16 {
        rd_u16(self.buffer.as_ref(), field::PAYLOAD_LEN)
    }
    /// Sequence counter: one per message sent on this link, wrapping.
    pub fn seq(&self) -> u32 {
        rd_u32(self.buffer.as_ref(), field::SEQ)
    }
    /// Timestamp, microseconds from the start of the source.
    pub fn timestamp(&self) -> u64 {
        rd_u64(self.buffer.as_ref(), field::TIMESTAMP)
    }
    /// The payload (empty if the buffer is short).
    pub fn payload(&self) -> &[u8] {
        let b = self.buffer.as_ref();
        b.get(HEADER_LEN..HEADER_LEN + usize::from(self.payload_len()))
            .unwrap_or(&[])
    }
    fn crc_at(&self) -> usize {
        HEADER_LEN + usize::from(self.payload_len())
    }
    /// The CRC stored in the message.
    pub fn crc(&self) -> u16 {
        rd_u16(self.buffer.as_ref(), self.crc_at())
    }
    /// The CRC of the bytes before the CRC field.
    pub fn compute_crc(&self) -> u16 {
        let b = self.buffer.as_ref();
        CRC16.checksum(b.get(..self.crc_at()).unwrap_or(b))
    }
    /// Whether the stored CRC matches.
    pub fn verify_crc(&self) -> bool {
        self.crc() == self.compute_crc()
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> Packet<T> {
    /// Sets the version.
    pub fn set_version(&mut self, v: u8) {
        wr(self.buffer.as_mut(), field::VERSION, &[v]);
    }
    /// Sets the kind.
    pub fn set_kind(&mut self, k: u8) {
        wr(self.buffer.as_mut(), field::KIND, &[k]);
    }
    /// Sets the payload length.
    pub fn set_payload_len(&mut self, n: u16) {
        wr(self.buffer.as_mut(), field::PAYLOAD_LEN, &n.to_le_bytes());
    }
    /// Sets the sequence counter.
    pub fn set_seq(&mut self, s: u32) {
        wr(self.buffer.as_mut(), field::SEQ, &s.to_le_bytes());
    }
    /// Sets the timestamp.
    pub fn set_timestamp(&mut self, t: u64) {
        wr(self.buffer.as_mut(), field::TIMESTAMP, &t.to_le_bytes());
    }
    /// The payload, writable (empty if the buffer is short).
    pub fn payload_mut(&mut self) -> &mut [u8] {
        let n = usize::from(self.payload_len());
        self.buffer
            .as_mut()
            .get_mut(HEADER_LEN..HEADER_LEN + n)
            .unwrap_or(&mut [])
    }
    /// Computes and stores the CRC.
    pub fn fill_crc(&mut self) {
        let c = self.compute_crc();
        let at = self.crc_at();
        wr(self.buffer.as_mut(), at, &c.to_le_bytes());
    }
}

// ---- Repr -------------------------------------------------------------

/// A touch event as the wire carries it (fixed point).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Touch {
    /// Frame index that produced the event.
    pub frame: u32,
    /// Touch identifier.
    pub id: u16,
    /// Sensor.
    pub sensor: u8,
    /// Phase.
    pub phase: Phase,
    /// Display u, 1/16 px.
    pub u: i32,
    /// Display v, 1/16 px.
    pub v: i32,
    /// Surface x, 1/100 mm.
    pub x: i32,
    /// Surface y, 1/100 mm.
    pub y: i32,
    /// Fingertip height above the surface, 1/100 mm.
    pub height: i16,
    /// Touches down after this event's frame.
    pub fingers: u8,
}

impl Touch {
    /// The wire form of an event, rounding to the fixed-point units and
    /// saturating; `fingers` is the number of touches down.
    pub fn from_event(e: &TouchEvent, fingers: u16) -> Self {
        Self {
            frame: e.frame,
            id: e.id,
            sensor: e.sensor,
            phase: e.phase,
            u: to_fixed_i32(e.u, PX_SCALE),
            v: to_fixed_i32(e.v, PX_SCALE),
            x: to_fixed_i32(e.x_mm, MM_SCALE),
            y: to_fixed_i32(e.y_mm, MM_SCALE),
            height: to_fixed_i16(e.height_mm, MM_SCALE),
            fingers: u8::try_from(fingers).unwrap_or(u8::MAX),
        }
    }

    /// Display u in pixels.
    pub fn u_px(&self) -> f32 {
        self.u as f32 / PX_SCALE
    }
    /// Display v in pixels.
    pub fn v_px(&self) -> f32 {
        self.v as f32 / PX_SCALE
    }
    /// Surface x in mm.
    pub fn x_mm(&self) -> f32 {
        self.x as f32 / MM_SCALE
    }
    /// Surface y in mm.
    pub fn y_mm(&self) -> f32 {
        self.y as f32 / MM_SCALE
    }
    /// Height in mm.
    pub fn height_mm(&self) -> f32 {
        f32::from(self.height) / MM_SCALE
    }
}

/// A gesture event. The gesture kinds and command codes are defined by the
/// gesture recogniser (a later issue); the layout is fixed now.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Gesture {
    /// Frame index that produced the event.
    pub frame: u32,
    /// Gesture identifier (unique while the gesture lasts).
    pub id: u16,
    /// Gesture kind (tap, hold, swipe… as the recogniser defines).
    pub gesture: u8,
    /// Number of fingers in the gesture.
    pub fingers: u8,
    /// Command code bound to the gesture.
    pub command: u16,
    /// Sensor.
    pub sensor: u8,
    /// Display u of the gesture's centroid, 1/16 px.
    pub u: i32,
    /// Display v, 1/16 px.
    pub v: i32,
    /// Surface x, 1/100 mm.
    pub x: i32,
    /// Surface y, 1/100 mm.
    pub y: i32,
}

impl Gesture {
    /// The wire form of a recogniser's gesture event: its kind by
    /// [`crate::gesture::GestureKind`] order, the identifier and the command
    /// code it is bound to (0 for none), the display position rounded to the
    /// fixed-point unit. Gesture events carry no surface position: x, y are 0.
    pub fn from_event(g: &crate::gesture::GestureEvent, id: u16, command: u16) -> Self {
        Self {
            frame: g.frame,
            id,
            gesture: g.kind() as u8,
            fingers: g.fingers.count,
            command,
            sensor: g.sensor,
            u: to_fixed_i32(g.u, PX_SCALE),
            v: to_fixed_i32(g.v, PX_SCALE),
            x: 0,
            y: 0,
        }
    }
}

/// A heartbeat: sent at a fixed interval (10 Hz by default) whether or not
/// anything touches, so that "nobody is touching" and "the sensor is dead"
/// look different.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Heartbeat {
    /// Index of the last frame.
    pub frame: u32,
    /// Sensor.
    pub sensor: u8,
    /// Source health.
    pub health: Health,
    /// Frames per second × 100.
    pub fps_centi: u16,
    /// Calibration identifier.
    pub calibration_id: u32,
    /// Frames dropped as bad so far (saturating).
    pub frames_dropped: u32,
    /// Zone points dropped for capacity so far (saturating).
    pub points_dropped: u32,
    /// Events dropped for capacity so far (saturating).
    pub events_dropped: u32,
    /// Messages dropped by this link's sink queue so far (saturating).
    pub sink_dropped: u32,
    /// Touches down now.
    pub touches: u16,
    /// The heartbeat interval in ms; a receiver calls the link stale when no
    /// heartbeat came for more than twice this.
    pub interval_ms: u16,
}

/// A message body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Message {
    /// A touch event.
    Touch(Touch),
    /// A gesture event.
    Gesture(Gesture),
    /// A heartbeat.
    Heartbeat(Heartbeat),
}

impl Message {
    /// The kind of this message.
    pub const fn kind(&self) -> Kind {
        match self {
            Self::Touch(_) => Kind::Touch,
            Self::Gesture(_) => Kind::Gesture,
            Self::Heartbeat(_) => Kind::Heartbeat,
        }
    }
}

/// A whole message, parsed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Repr {
    /// Sequence counter.
    pub seq: u32,
    /// Timestamp, µs.
    pub t_us: u64,
    /// Body.
    pub message: Message,
}

impl Repr {
    /// Parses a checked packet: version, CRC, kind, length and field ranges.
    pub fn parse<T: AsRef<[u8]>>(packet: &Packet<T>) -> Result<Self, WireError> {
        packet.check_len()?;
        if packet.version() != VERSION {
            return Err(WireError::BadVersion(packet.version()));
        }
        if !packet.verify_crc() {
            return Err(WireError::BadCrc);
        }
        let kind = Kind::from_u8(packet.kind()).ok_or(WireError::UnknownKind(packet.kind()))?;
        if usize::from(packet.payload_len()) != kind.payload_len() {
            return Err(WireError::BadLength);
        }
        let p = packet.payload();
        let message = match kind {
            Kind::Touch => Message::Touch(Touch {
                frame: rd_u32(p, 0),
                id: rd_u16(p, 4),
                sensor: rd_u8(p, 6),
                phase: phase_from_u8(rd_u8(p, 7)).ok_or(WireError::BadField)?,
                u: rd_i32(p, 8),
                v: rd_i32(p, 12),
                x: rd_i32(p, 16),
                y: rd_i32(p, 20),
                height: i16::from_le_bytes(rd(p, 24)),
                fingers: rd_u8(p, 26),
            }),
            Kind::Gesture => Message::Gesture(Gesture {
                frame: rd_u32(p, 0),
                id: rd_u16(p, 4),
                gesture: rd_u8(p, 6),
                fingers: rd_u8(p, 7),
                command: rd_u16(p, 8),
                sensor: rd_u8(p, 10),
                u: rd_i32(p, 12),
                v: rd_i32(p, 16),
                x: rd_i32(p, 20),
                y: rd_i32(p, 24),
            }),
            Kind::Heartbeat => Message::Heartbeat(Heartbeat {
                frame: rd_u32(p, 0),
                sensor: rd_u8(p, 4),
                health: Health::from_u8(rd_u8(p, 5)).ok_or(WireError::BadField)?,
                fps_centi: rd_u16(p, 6),
                calibration_id: rd_u32(p, 8),
                frames_dropped: rd_u32(p, 12),
                points_dropped: rd_u32(p, 16),
                events_dropped: rd_u32(p, 20),
                sink_dropped: rd_u32(p, 24),
                touches: rd_u16(p, 28),
                interval_ms: rd_u16(p, 30),
            }),
        };
        Ok(Self {
            seq: packet.seq(),
            t_us: packet.timestamp(),
            message,
        })
    }

    /// Parses a message from bytes (header to CRC).
    pub fn parse_bytes(bytes: &[u8]) -> Result<Self, WireError> {
        Self::parse(&Packet::new_checked(bytes)?)
    }

    /// Bytes that [`Repr::emit`] writes.
    pub const fn buffer_len(&self) -> usize {
        HEADER_LEN + self.message.kind().payload_len() + CRC_LEN
    }

    /// Writes the message, CRC included, into a packet whose buffer is at
    /// least [`Repr::buffer_len`] bytes (a shorter buffer gets a truncated,
    /// invalid message, never a panic). Reserved bytes are written as zero.
    pub fn emit<T: AsRef<[u8]> + AsMut<[u8]>>(&self, packet: &mut Packet<T>) {
        let kind = self.message.kind();
        packet.set_version(VERSION);
        packet.set_kind(kind as u8);
        packet.set_payload_len(kind.payload_len() as u16);
        packet.set_seq(self.seq);
        packet.set_timestamp(self.t_us);
        let p = packet.payload_mut();
        p.fill(0);
        match &self.message {
            Message::Touch(t) => {
                wr(p, 0, &t.frame.to_le_bytes());
                wr(p, 4, &t.id.to_le_bytes());
                wr(p, 6, &[t.sensor, phase_to_u8(t.phase)]);
                wr(p, 8, &t.u.to_le_bytes());
                wr(p, 12, &t.v.to_le_bytes());
                wr(p, 16, &t.x.to_le_bytes());
                wr(p, 20, &t.y.to_le_bytes());
                wr(p, 24, &t.height.to_le_bytes());
                wr(p, 26, &[t.fingers]);
            }
            Message::Gesture(g) => {
                wr(p, 0, &g.frame.to_le_bytes());
                wr(p, 4, &g.id.to_le_bytes());
                wr(p, 6, &[g.gesture, g.fingers]);
                wr(p, 8, &g.command.to_le_bytes());
                wr(p, 10, &[g.sensor]);
                wr(p, 12, &g.u.to_le_bytes());
                wr(p, 16, &g.v.to_le_bytes());
                wr(p, 20, &g.x.to_le_bytes());
                wr(p, 24, &g.y.to_le_bytes());
            }
            Message::Heartbeat(h) => {
                wr(p, 0, &h.frame.to_le_bytes());
                wr(p, 4, &[h.sensor, h.health as u8]);
                wr(p, 6, &h.fps_centi.to_le_bytes());
                wr(p, 8, &h.calibration_id.to_le_bytes());
                wr(p, 12, &h.frames_dropped.to_le_bytes());
                wr(p, 16, &h.points_dropped.to_le_bytes());
                wr(p, 20, &h.events_dropped.to_le_bytes());
                wr(p, 24, &h.sink_dropped.to_le_bytes());
                wr(p, 28, &h.touches.to_le_bytes());
                wr(p, 30, &h.interval_ms.to_le_bytes());
            }
        }
        packet.fill_crc();
    }

    /// Emits into `buf`, returning the message's bytes.
    pub fn emit_into<'a>(&self, buf: &'a mut [u8]) -> Result<&'a [u8], WireError> {
        let n = self.buffer_len();
        let b = buf.get_mut(..n).ok_or(WireError::BufferTooSmall)?;
        self.emit(&mut Packet::new_unchecked(&mut *b));
        Ok(b)
    }
}

/// Emits `repr` and COBS-encodes it into `out`, followed by the `0x00`
/// delimiter; returns the frame's length. `out` of [`MAX_FRAME_LEN`] bytes
/// always suffices.
pub fn encode_frame(repr: &Repr, out: &mut [u8]) -> Result<usize, WireError> {
    let mut raw = [0u8; MAX_MESSAGE_LEN];
    let msg = repr.emit_into(&mut raw)?;
    let n = cobs::encode(msg, out)?;
    *out.get_mut(n).ok_or(WireError::BufferTooSmall)? = 0;
    Ok(n + 1)
}

/// Decodes one COBS frame (with or without its trailing delimiter) and
/// parses the message in it.
pub fn decode_frame(frame: &[u8]) -> Result<Repr, WireError> {
    let frame = match frame.split_last() {
        Some((0, rest)) => rest,
        _ => frame,
    };
    let mut raw = [0u8; MAX_MESSAGE_LEN];
    let n = cobs::decode(frame, &mut raw).map_err(|e| match e {
        cobs::CobsError::BufferTooSmall => WireError::TrailingBytes,
        e => WireError::Cobs(e),
    })?;
    Repr::parse_bytes(raw.get(..n).unwrap_or(&[]))
}

// ---- receiver-side checking ------------------------------------------

/// What a [`StreamChecker`] noticed about one message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqCheck {
    /// The first message seen.
    First,
    /// The next sequence number, as expected.
    InOrder,
    /// `n` messages are missing before this one.
    Gap(u32),
    /// The same sequence number as the previous message.
    Repeated,
    /// A sequence number from the past (reordering or a restarted sender).
    Backwards,
}

/// Receiver-side checks on a message stream: sequence gaps and repeats, and
/// heartbeat staleness (by message timestamps, so it also works on captures).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StreamChecker {
    last_seq: Option<u32>,
    last_heartbeat_us: Option<u64>,
    interval_ms: u16,
}

impl StreamChecker {
    /// A checker that has seen nothing.
    pub const fn new() -> Self {
        Self {
            last_seq: None,
            last_heartbeat_us: None,
            interval_ms: 0,
        }
    }

    /// Checks one message's sequence number and remembers it.
    pub fn check(&mut self, repr: &Repr) -> SeqCheck {
        let result = match self.last_seq {
            None => SeqCheck::First,
            Some(last) => {
                let d = repr.seq.wrapping_sub(last);
                if d == 1 {
                    SeqCheck::InOrder
                } else if d == 0 {
                    SeqCheck::Repeated
                } else if d < 0x8000_0000 {
                    SeqCheck::Gap(d - 1)
                } else {
                    SeqCheck::Backwards
                }
            }
        };
        self.last_seq = Some(repr.seq);
        if let Message::Heartbeat(h) = &repr.message {
            self.last_heartbeat_us = Some(repr.t_us);
            self.interval_ms = h.interval_ms;
        }
        result
    }

    /// Whether, at time `now_us`, the last heartbeat is older than twice its
    /// announced interval. Before the first heartbeat it is never stale.
    pub fn heartbeat_stale(&self, now_us: u64) -> bool {
        match self.last_heartbeat_us {
            None => false,
            Some(t) => {
                let limit = 2 * u64::from(self.interval_ms.max(1)) * 1000;
                now_us.saturating_sub(t) > limit
            }
        }
    }

    /// Time of the last heartbeat seen.
    pub fn last_heartbeat_us(&self) -> Option<u64> {
        self.last_heartbeat_us
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used, clippy::panic)]
mod tests;
