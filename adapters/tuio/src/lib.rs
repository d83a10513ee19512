//! TUIO 1.1 cursor profile (`/tuio/2Dcur`) over UDP.
//!
//! At each [`Output::FrameEnd`] the sink sends one OSC bundle:
//! `/tuio/2Dcur source omnisurf@HOST`, `/tuio/2Dcur alive s...` with the
//! session ids of every touch down, `/tuio/2Dcur set s x y X Y m` for each
//! touch that started or moved in the frame, and `/tuio/2Dcur fseq f` with
//! the frame index. Positions are normalised to the display (`u / width`,
//! `v / height`, clamped to 0..1); `X Y` are velocities in display widths
//! and heights per second, `m` the acceleration in the same units per
//! second². Session ids count up from 1 over the sink's life, so a touch id
//! that the tracker reuses gets a fresh session id. OSC encoding is done by
//! the `rosc` crate.

use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};

use omnisurf_core::event::Phase;
use omnisurf_sinks::{Context, Delivery, Link, Output, Sink, DEFAULT_CAPACITY};
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};

/// The default TUIO destination.
pub const DEFAULT_ADDR: &str = "127.0.0.1:3333";

/// The TUIO address of the cursor profile.
pub const PROFILE: &str = "/tuio/2Dcur";

/// Where to send and how to normalise.
#[derive(Debug, Clone, PartialEq)]
pub struct TuioConfig {
    /// Destination.
    pub addr: SocketAddr,
    /// Display width in pixels (u is divided by it).
    pub width: f32,
    /// Display height in pixels.
    pub height: f32,
    /// The `source` name (TUIO 1.1), e.g. `omnisurf@host`.
    pub source: String,
    /// Queue capacity.
    pub capacity: usize,
}

impl TuioConfig {
    /// Parses the part of `--sink tuio:HOST:PORT` after `tuio:` (empty means
    /// 127.0.0.1:3333); `width` × `height` is the display size.
    pub fn from_spec(spec: &str, width: f32, height: f32) -> Result<Self, TuioSpecError> {
        let spec = if spec.is_empty() { DEFAULT_ADDR } else { spec };
        let addr = spec
            .to_socket_addrs()
            .map_err(|error| TuioSpecError::Resolve {
                spec: spec.to_owned(),
                error,
            })?
            .next()
            .ok_or_else(|| TuioSpecError::NoAddress(spec.to_owned()))?;
        if !(width > 0.0 && height > 0.0) {
            return Err(TuioSpecError::DisplaySize { width, height });
        }
        Ok(Self {
            addr,
            width,
            height,
            source: "omnisurf@localhost".to_owned(),
            capacity: DEFAULT_CAPACITY,
        })
    }
}

/// A `--sink tuio:...` that does not parse, or a display it cannot
/// normalise to.
#[derive(Debug)]
#[non_exhaustive]
pub enum TuioSpecError {
    /// `HOST:PORT` does not resolve; displays as `tuio:<spec>: <why>`.
    Resolve {
        /// `HOST:PORT` as given (or the default).
        spec: String,
        /// Why.
        error: std::io::Error,
    },
    /// `HOST:PORT` resolves to no address at all.
    NoAddress(String),
    /// The display size is not positive (positions are divided by it).
    DisplaySize {
        /// Width, pixels.
        width: f32,
        /// Height, pixels.
        height: f32,
    },
}

impl std::fmt::Display for TuioSpecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Resolve { spec, error } => write!(f, "tuio:{spec}: {error}"),
            Self::NoAddress(spec) => write!(f, "tuio:{spec}: no address"),
            Self::DisplaySize { width, height } => {
                write!(f, "tuio: display size {width}x{height} is not positive")
            }
        }
    }
}

impl std::error::Error for TuioSpecError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Resolve { error, .. } => Some(error),
            Self::NoAddress(_) | Self::DisplaySize { .. } => None,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Cursor {
    id: u16,
    session: i32,
    x: f32,
    y: f32,
    vx: f32,
    vy: f32,
    accel: f32,
    t_us: u64,
    dirty: bool,
}

/// The cursor state and bundle builder, apart from the socket (so it can be
/// tested without one).
#[derive(Debug, Clone)]
pub struct TuioState {
    width: f32,
    height: f32,
    source: String,
    cursors: Vec<Cursor>,
    next_session: i32,
    /// fseq of the last bundle.
    last_fseq: Option<u32>,
}

impl TuioState {
    /// No cursors.
    pub fn new(width: f32, height: f32, source: &str) -> Self {
        Self {
            width,
            height,
            source: source.to_owned(),
            cursors: Vec::new(),
            next_session: 1,
            last_fseq: None,
        }
    }

    /// Takes one output; returns the encoded bundle at a frame's end.
    pub fn handle(&mut self, out: &Output) -> Option<Vec<u8>> {
        match out {
            Output::Touch { event: e, .. } => {
                let x = (e.u / self.width).clamp(0.0, 1.0);
                let y = (e.v / self.height).clamp(0.0, 1.0);
                let x = if x.is_nan() { 0.0 } else { x };
                let y = if y.is_nan() { 0.0 } else { y };
                match e.phase {
                    Phase::End | Phase::Cancel => self.cursors.retain(|c| c.id != e.id),
                    Phase::Start | Phase::Move => {
                        if let Some(c) = self.cursors.iter_mut().find(|c| c.id == e.id) {
                            let dt = e.t_us.saturating_sub(c.t_us) as f32 / 1e6;
                            if dt > 0.0 {
                                let (vx, vy) = ((x - c.x) / dt, (y - c.y) / dt);
                                c.accel = ((vx - c.vx).hypot(vy - c.vy)) / dt;
                                c.vx = vx;
                                c.vy = vy;
                            }
                            c.x = x;
                            c.y = y;
                            c.t_us = e.t_us;
                            c.dirty = true;
                        } else {
                            let session = self.next_session;
                            self.next_session = self.next_session.wrapping_add(1).max(1);
                            self.cursors.push(Cursor {
                                id: e.id,
                                session,
                                x,
                                y,
                                vx: 0.0,
                                vy: 0.0,
                                accel: 0.0,
                                t_us: e.t_us,
                                dirty: true,
                            });
                        }
                    }
                }
                None
            }
            Output::FrameEnd { frame, .. } => Some(self.bundle(*frame)),
            Output::Gesture { .. } | Output::Heartbeat { .. } => None,
        }
    }

    fn bundle(&mut self, frame: u32) -> Vec<u8> {
        // The frame index, but never repeated: TUIO clients ignore a bundle
        // whose fseq is not newer, and the cancels at a source's loss come
        // after its last frame's bundle.
        let fseq = self
            .last_fseq
            .map_or(frame, |last| frame.max(last.saturating_add(1)));
        self.last_fseq = Some(fseq);
        let msg = |args: Vec<OscType>| {
            OscPacket::Message(OscMessage {
                addr: PROFILE.to_owned(),
                args,
            })
        };
        let mut content = vec![
            msg(vec!["source".into(), self.source.clone().into()]),
            msg(std::iter::once(OscType::from("alive"))
                .chain(self.cursors.iter().map(|c| OscType::Int(c.session)))
                .collect()),
        ];
        for c in self.cursors.iter_mut().filter(|c| c.dirty) {
            content.push(msg(vec![
                "set".into(),
                OscType::Int(c.session),
                OscType::Float(c.x),
                OscType::Float(c.y),
                OscType::Float(c.vx),
                OscType::Float(c.vy),
                OscType::Float(c.accel),
            ]));
            c.dirty = false;
        }
        content.push(msg(vec![
            "fseq".into(),
            OscType::Int(i32::try_from(fseq).unwrap_or(i32::MAX)),
        ]));
        let bundle = OscPacket::Bundle(OscBundle {
            timetag: OscTime {
                seconds: 0,
                fractional: 1,
            },
            content,
        });
        rosc::encoder::encode(&bundle).unwrap_or_default()
    }
}

/// The UDP link.
pub struct TuioLink {
    state: TuioState,
    socket: Option<UdpSocket>,
    addr: SocketAddr,
}

impl TuioLink {
    /// A link for `cfg`.
    pub fn new(cfg: &TuioConfig) -> Self {
        let bind = if cfg.addr.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        };
        Self {
            state: TuioState::new(cfg.width, cfg.height, &cfg.source),
            socket: UdpSocket::bind(bind).ok(),
            addr: cfg.addr,
        }
    }
}

impl Link for TuioLink {
    fn deliver(&mut self, out: &Output, _ctx: &Context) -> Delivery {
        let Some(bytes) = self.state.handle(out) else {
            return Delivery::Ignored;
        };
        match &self.socket {
            Some(s) if !bytes.is_empty() && s.send_to(&bytes, self.addr).is_ok() => Delivery::Sent,
            _ => Delivery::Lost,
        }
    }

    fn is_up(&self) -> bool {
        self.socket.is_some()
    }
}

/// Starts a TUIO sink.
pub fn spawn(cfg: TuioConfig) -> std::io::Result<Sink> {
    let name = format!("tuio:{}", cfg.addr);
    Sink::spawn(&name, TuioLink::new(&cfg), cfg.capacity)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;
    use omnisurf_core::event::TouchEvent;

    fn ev(id: u16, phase: Phase, u: f32, t_us: u64) -> Output {
        Output::Touch {
            event: TouchEvent {
                frame: 0,
                t_us,
                sensor: 0,
                id,
                phase,
                u,
                v: 240.0,
                x_mm: 0.0,
                y_mm: 0.0,
                height_mm: 0.0,
            },
            fingers: 1,
        }
    }

    fn messages(bytes: &[u8]) -> Vec<OscMessage> {
        match rosc::decoder::decode_udp(bytes).unwrap().1 {
            OscPacket::Bundle(b) => b
                .content
                .into_iter()
                .map(|p| match p {
                    OscPacket::Message(m) => m,
                    OscPacket::Bundle(_) => panic!("nested bundle"),
                })
                .collect(),
            OscPacket::Message(_) => panic!("not a bundle"),
        }
    }

    #[test]
    fn bundle_has_alive_set_fseq() {
        let mut s = TuioState::new(640.0, 480.0, "omnisurf@test");
        assert!(s.handle(&ev(3, Phase::Start, 320.0, 0)).is_none());
        let b = s.handle(&Output::FrameEnd { frame: 5, t_us: 0 }).unwrap();
        let m = messages(&b);
        assert_eq!(m.len(), 4);
        assert_eq!(m[1].args, vec![OscType::from("alive"), OscType::Int(1)]);
        assert_eq!(
            m[2].args[..4],
            [
                OscType::from("set"),
                OscType::Int(1),
                OscType::Float(0.5),
                OscType::Float(0.5)
            ]
        );
        assert_eq!(m[3].args, vec![OscType::from("fseq"), OscType::Int(5)]);
        s.handle(&ev(3, Phase::Move, 384.0, 100_000));
        let m = messages(&s.handle(&Output::FrameEnd { frame: 6, t_us: 0 }).unwrap());
        let OscType::Float(vx) = m[2].args[4] else {
            panic!("X is not a float")
        };
        assert!((vx - 1.0).abs() < 1e-4, "{vx}"); // 0.1 width in 0.1 s
        s.handle(&ev(3, Phase::End, 384.0, 200_000));
        let m = messages(&s.handle(&Output::FrameEnd { frame: 7, t_us: 0 }).unwrap());
        assert_eq!(m.len(), 3);
        assert_eq!(m[1].args, vec![OscType::from("alive")]);
        // A reused touch id is a new session.
        s.handle(&ev(3, Phase::Start, 0.0, 300_000));
        let m = messages(&s.handle(&Output::FrameEnd { frame: 8, t_us: 0 }).unwrap());
        // A second bundle for the same frame (cancels after a source's last
        // frame) still has a newer fseq.
        let again = messages(&s.handle(&Output::FrameEnd { frame: 8, t_us: 0 }).unwrap());
        assert_eq!(
            again.last().unwrap().args,
            vec![OscType::from("fseq"), OscType::Int(9)]
        );
        assert_eq!(m[1].args, vec![OscType::from("alive"), OscType::Int(2)]);
    }
}
