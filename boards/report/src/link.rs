//! What the firmware sends: the gesture recogniser's output, and every touch,
//! gesture and heartbeat encoded as a COBS wire frame and as CAN frames,
//! folded into digests (the bytes a serial port and a CAN bus would carry).

use core::fmt;

use omnisurf_core::event::TouchEvent;
use omnisurf_core::gesture::{Gesture, GestureEvent};
use omnisurf_core::wire::can::{
    CanConfig, CanDrops, CanGesture, CanHeartbeat, CanMessage, CanTouch, CanTouchSurface, Encoder,
};
use omnisurf_core::wire::{
    self, encode_frame, Health, Heartbeat, Message, Repr, Touch, MAX_FRAME_LEN,
};

use crate::report::{Digest, Hundredths};

/// A heartbeat every this many frames (10 Hz at 30 frames/s).
pub const HEARTBEAT_FRAMES: u32 = 3;
/// The heartbeat interval it announces, ms.
const HEARTBEAT_INTERVAL_MS: u16 = 100;
/// Frames per second × 100 that the heartbeat reports (the fixture's rate).
const FPS_CENTI: u16 = 3000;

/// The heartbeat after a frame.
pub fn heartbeat(
    frame: u32,
    health: Health,
    points_dropped: u64,
    events_dropped: u64,
    touches: u16,
) -> Heartbeat {
    let sat = |v: u64| u32::try_from(v).unwrap_or(u32::MAX);
    Heartbeat {
        frame,
        sensor: 0,
        health,
        fps_centi: FPS_CENTI,
        calibration_id: 0,
        frames_dropped: 0,
        points_dropped: sat(points_dropped),
        events_dropped: sat(events_dropped),
        sink_dropped: 0,
        touches,
        interval_ms: HEARTBEAT_INTERVAL_MS,
    }
}

/// The encoders' state and the digests of everything encoded.
pub struct Link {
    seq: u32,
    gesture_id: u16,
    can: Encoder,
    pub gestures: u32,
    pub gesture_digest: Digest,
    pub wire_frames: u32,
    pub wire_bytes: u32,
    pub wire_digest: Digest,
    pub can_frames: u32,
    pub can_digest: Digest,
    pub heartbeats: u32,
}

impl Default for Link {
    fn default() -> Self {
        Self::new()
    }
}

impl Link {
    pub fn new() -> Self {
        Self {
            seq: 0,
            gesture_id: 0,
            can: Encoder::new(CanConfig::default()),
            gestures: 0,
            gesture_digest: Digest::new(),
            wire_frames: 0,
            wire_bytes: 0,
            wire_digest: Digest::new(),
            can_frames: 0,
            can_digest: Digest::new(),
            heartbeats: 0,
        }
    }

    fn wire(&mut self, t_us: u64, message: Message) -> Result<(), &'static str> {
        let repr = Repr {
            seq: self.seq,
            t_us,
            message,
        };
        self.seq = self.seq.wrapping_add(1);
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&repr, &mut buf).map_err(|_| "a wire frame did not encode")?;
        self.wire_digest.bytes(buf.get(..n).unwrap_or(&[]));
        self.wire_frames += 1;
        self.wire_bytes += n as u32;
        Ok(())
    }

    fn can(&mut self, msg: &CanMessage) {
        let f = self.can.encode(msg);
        self.can_digest.bytes(&f.id.raw().to_le_bytes());
        self.can_digest.bytes(&f.data);
        self.can_frames += 1;
    }

    /// A touch event: one wire frame, OmniTouch and OmniTouchSurface.
    pub fn touch(&mut self, e: &TouchEvent, fingers: u16) -> Result<(), &'static str> {
        self.wire(e.t_us, Message::Touch(Touch::from_event(e, fingers)))?;
        self.can(&CanMessage::Touch(CanTouch::from_event(e, fingers)));
        self.can(&CanMessage::TouchSurface(CanTouchSurface::from_event(e)));
        Ok(())
    }

    /// A gesture event: digested, one wire frame, OmniGesture.
    pub fn gesture(&mut self, g: &GestureEvent) -> Result<(), &'static str> {
        digest_gesture(&mut self.gesture_digest, g);
        self.gestures += 1;
        let w = wire::Gesture::from_event(g, self.gesture_id, 0);
        self.gesture_id = self.gesture_id.wrapping_add(1);
        self.wire(g.t_us, Message::Gesture(w))?;
        self.can(&CanMessage::Gesture(CanGesture::from_wire(&w)));
        Ok(())
    }

    /// A heartbeat: one wire frame, OmniHeartbeat and OmniDrops.
    pub fn heartbeat(&mut self, t_us: u64, h: &Heartbeat) -> Result<(), &'static str> {
        self.wire(t_us, Message::Heartbeat(*h))?;
        self.can(&CanMessage::Heartbeat(CanHeartbeat::from_wire(h)));
        self.can(&CanMessage::Drops(CanDrops::from_wire(h)));
        self.heartbeats += 1;
        Ok(())
    }
}

/// A gesture's parameters as numbers: integers, and floats by their bits.
fn params(g: &Gesture) -> ([u64; 2], [f32; 5]) {
    match *g {
        Gesture::Tap | Gesture::DoubleTap => ([0, 0], [0.0; 5]),
        Gesture::LongPress { held_us } | Gesture::Touch { held_us } => ([held_us, 0], [0.0; 5]),
        Gesture::Drag {
            start,
            end,
            length_px,
            duration_us,
        } => (
            [duration_us, 0],
            [start[0], start[1], end[0], end[1], length_px],
        ),
        Gesture::Swipe {
            direction,
            distance_px,
            speed_px_s,
        } => (
            [direction as u64, 0],
            [distance_px, speed_px_s, 0.0, 0.0, 0.0],
        ),
        Gesture::Pinch { scale } => ([0, 0], [scale, 0.0, 0.0, 0.0, 0.0]),
        Gesture::Rotate { angle_deg } => ([0, 0], [angle_deg, 0.0, 0.0, 0.0, 0.0]),
        Gesture::Pan { du, dv } => ([0, 0], [du, dv, 0.0, 0.0, 0.0]),
    }
}

/// FNV-1a over every field of a gesture event, floats by their bits.
fn digest_gesture(d: &mut Digest, g: &GestureEvent) {
    d.bytes(&g.frame.to_le_bytes());
    d.bytes(&g.t_us.to_le_bytes());
    d.bytes(&g.start_us.to_le_bytes());
    d.bytes(&[g.sensor, g.kind() as u8, g.fingers.count]);
    for id in g.fingers.ids() {
        d.bytes(&id.to_le_bytes());
    }
    for v in [g.u, g.v] {
        d.bytes(&v.to_bits().to_le_bytes());
    }
    let (ints, floats) = params(&g.gesture);
    for i in ints {
        d.bytes(&i.to_le_bytes());
    }
    for v in floats {
        d.bytes(&v.to_bits().to_le_bytes());
    }
}

/// One gesture event, as the line the host writes too.
pub struct GestureLine<'a>(pub &'a GestureEvent);

impl fmt::Display for GestureLine<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let g = self.0;
        write!(
            f,
            "gesture frame={} t_us={} start_us={} sensor={} kind={} fingers={} ids=",
            g.frame,
            g.t_us,
            g.start_us,
            g.sensor,
            g.kind().as_str(),
            g.fingers.count
        )?;
        for (i, id) in g.fingers.ids().iter().enumerate() {
            write!(f, "{}{id}", if i == 0 { "" } else { "+" })?;
        }
        write!(f, " u={} v={}", Hundredths(g.u), Hundredths(g.v))?;
        match g.gesture {
            Gesture::Tap | Gesture::DoubleTap => Ok(()),
            Gesture::LongPress { held_us } | Gesture::Touch { held_us } => {
                write!(f, " held_us={held_us}")
            }
            Gesture::Drag {
                start,
                end,
                length_px,
                duration_us,
            } => write!(
                f,
                " start={},{} end={},{} length_px={} duration_us={duration_us}",
                Hundredths(start[0]),
                Hundredths(start[1]),
                Hundredths(end[0]),
                Hundredths(end[1]),
                Hundredths(length_px)
            ),
            Gesture::Swipe {
                direction,
                distance_px,
                speed_px_s,
            } => write!(
                f,
                " direction={} distance_px={} speed_px_s={}",
                direction.as_str(),
                Hundredths(distance_px),
                Hundredths(speed_px_s)
            ),
            Gesture::Pinch { scale } => write!(f, " scale={}", Hundredths(scale)),
            Gesture::Rotate { angle_deg } => write!(f, " angle_deg={}", Hundredths(angle_deg)),
            Gesture::Pan { du, dv } => write!(f, " du={} dv={}", Hundredths(du), Hundredths(dv)),
        }
    }
}
