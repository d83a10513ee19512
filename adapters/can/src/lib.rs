//! CAN outputs: the omnisurf CAN mapping (`omnisurf_core::wire::can`,
//! `docs/omnisurf.dbc`) written to an SLCAN (Lawicel) adapter over a serial
//! port, or to a Linux SocketCAN interface (cargo feature `socketcan`); and
//! decoders for SLCAN text and candump logs.
//!
//! Sink specs (the part of `--sink` after `can:`):
//!
//! ```text
//! slcan:PATH[@BITRATE][,OPTION...]     e.g. slcan:/dev/ttyACM0@500000
//! socketcan:IFACE[,OPTION...]          e.g. socketcan:can0
//! OPTION: base=ID (hex with 0x, or decimal)  extended  surface
//!         tty=BAUD (serial line rate, default 115200)  noinit
//! ```
//!
//! The SLCAN sink works with both sides of a line: on opening the port it
//! sends `C`, `S<n>`, `O` (what a real USB-CAN adapter needs), and it also
//! answers a host's commands (`C`, `S6`, `O`, `V`, `N`, `F`, …) with the
//! adapter's replies, so a program using an SLCAN adapter (python-can's
//! `slcan` interface) can read our frames through a pty as if from a bus.
#![deny(clippy::indexing_slicing)] // no index that could panic: get() and checked lengths

pub mod candump;
pub mod decode;
pub mod slcan;
#[cfg(feature = "socketcan")]
pub mod socket;

use std::io::Read;
use std::time::Duration;

use omnisurf_core::wire::can::{
    CanConfig, CanDrops, CanError, CanFrame, CanGesture, CanHeartbeat, CanMessage, CanTouch,
    CanTouchSurface, Encoder, DEFAULT_BASE_ID,
};
use omnisurf_serial::Reopening;
use omnisurf_sinks::{split_rate, Context, Delivery, Link, Output, Sink, DEFAULT_CAPACITY};

/// Which CAN device.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Device {
    /// An SLCAN adapter on a serial port.
    Slcan {
        /// Serial device path.
        path: String,
        /// CAN bit rate.
        bitrate: u32,
        /// Serial line rate.
        tty_baud: u32,
        /// Send `C`, `S<n>`, `O` when the port opens.
        init: bool,
    },
    /// A SocketCAN interface.
    Socket {
        /// Interface name.
        iface: String,
    },
}

/// A CAN sink's configuration.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CanSinkConfig {
    /// The device.
    pub device: Device,
    /// Identifiers.
    pub ids: CanConfig,
    /// Also send `OmniTouchSurface` after each `OmniTouch`.
    pub surface: bool,
    /// Queue capacity.
    pub capacity: usize,
}

/// A `--sink can:...` that does not parse, or a CAN sink that does not start.
#[derive(Debug)]
#[non_exhaustive]
pub enum CanSpecError {
    /// `base=` is not a number (decimal or `0x` hex).
    BadId {
        /// The text found.
        text: String,
        /// Why it did not parse.
        error: std::num::ParseIntError,
    },
    /// `tty=` is not a number.
    BadTty {
        /// The text found.
        text: String,
        /// Why it did not parse.
        error: std::num::ParseIntError,
    },
    /// An option this sink does not have.
    UnknownOption(String),
    /// `PATH[@BITRATE]` does not parse.
    Rate(omnisurf_sinks::RateError),
    /// `slcan:` with no device path; the whole spec.
    NoPath(String),
    /// A bit rate SLCAN has no command for.
    NoBitrate(u32),
    /// Neither `slcan:` nor `socketcan:`; the device part found.
    Device(String),
    /// The base identifier does not fit the identifier width.
    Ids(CanError),
    /// The sink could not start; the whole spec.
    Spawn {
        /// The spec after `can:`.
        spec: String,
        /// Why.
        error: std::io::Error,
    },
}

impl std::fmt::Display for CanSpecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::BadId { text, .. } => write!(f, "bad identifier {text:?}"),
            Self::BadTty { text, .. } => write!(f, "bad tty rate {text:?}"),
            Self::UnknownOption(opt) => write!(f, "unknown CAN option {opt:?}"),
            Self::Rate(e) => write!(f, "{e}"),
            Self::NoPath(spec) => write!(f, "no device path in {spec:?}"),
            Self::NoBitrate(bitrate) => write!(f, "SLCAN has no bit rate {bitrate}"),
            Self::Device(dev) => write!(
                f,
                "CAN sink must be slcan:PATH[@BITRATE] or socketcan:IFACE, not {dev:?}"
            ),
            Self::Ids(e) => write!(f, "{e}"),
            Self::Spawn { spec, error } => write!(f, "can:{spec}: {error}"),
        }
    }
}

impl std::error::Error for CanSpecError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::BadId { error, .. } | Self::BadTty { error, .. } => Some(error),
            Self::Ids(e) => Some(e),
            Self::Rate(e) => Some(e),
            Self::Spawn { error, .. } => Some(error),
            _ => None,
        }
    }
}

fn parse_id(s: &str) -> Result<u32, CanSpecError> {
    let r = match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(h) => u32::from_str_radix(h, 16),
        None => s.parse(),
    };
    r.map_err(|error| CanSpecError::BadId {
        text: s.into(),
        error,
    })
}

impl CanSinkConfig {
    /// Parses the part of `--sink can:...` after `can:`.
    pub fn from_spec(spec: &str) -> Result<Self, CanSpecError> {
        let mut parts = spec.split(',');
        let dev = parts.next().unwrap_or("");
        let (mut base, mut extended, mut surface, mut tty, mut init) =
            (DEFAULT_BASE_ID, false, false, 115_200u32, true);
        for opt in parts {
            match opt.split_once('=') {
                Some(("base", v)) => base = parse_id(v)?,
                Some(("tty", v)) => {
                    tty = v.parse().map_err(|error| CanSpecError::BadTty {
                        text: v.into(),
                        error,
                    })?
                }
                None if opt == "extended" => extended = true,
                None if opt == "surface" => surface = true,
                None if opt == "noinit" => init = false,
                _ => return Err(CanSpecError::UnknownOption(opt.into())),
            }
        }
        let device = if let Some(rest) = dev.strip_prefix("slcan:") {
            let (path, bitrate) = split_rate(rest, 500_000).map_err(CanSpecError::Rate)?;
            if path.is_empty() {
                return Err(CanSpecError::NoPath(spec.into()));
            }
            if slcan::bitrate_command(bitrate).is_none() {
                return Err(CanSpecError::NoBitrate(bitrate));
            }
            Device::Slcan {
                path: path.to_owned(),
                bitrate,
                tty_baud: tty,
                init,
            }
        } else if let Some(iface) = dev.strip_prefix("socketcan:") {
            Device::Socket {
                iface: iface.to_owned(),
            }
        } else {
            return Err(CanSpecError::Device(dev.into()));
        };
        let ids = CanConfig::new_checked(base, extended).map_err(CanSpecError::Ids)?;
        Ok(Self {
            device,
            ids,
            surface,
            capacity: DEFAULT_CAPACITY,
        })
    }
}

/// The CAN frames for one output (0, 1 or 2 frames).
pub fn frames_of(
    enc: &mut Encoder,
    surface: bool,
    out: &Output,
    ctx: &Context,
) -> heapless::Vec<CanFrame, 2> {
    let mut v = heapless::Vec::new();
    match out {
        Output::Touch { event, fingers } => {
            let _ = v.push(enc.encode(&CanMessage::Touch(CanTouch::from_event(event, *fingers))));
            if surface {
                let m = CanMessage::TouchSurface(CanTouchSurface::from_event(event));
                let _ = v.push(enc.encode(&m));
            }
        }
        Output::Gesture { gesture, .. } => {
            let _ = v.push(enc.encode(&CanMessage::Gesture(CanGesture::from_wire(gesture))));
        }
        Output::Heartbeat { heartbeat, .. } => {
            let mut h = *heartbeat;
            h.sink_dropped = u32::try_from(ctx.dropped).unwrap_or(u32::MAX);
            let _ = v.push(enc.encode(&CanMessage::Heartbeat(CanHeartbeat::from_wire(&h))));
            let _ = v.push(enc.encode(&CanMessage::Drops(CanDrops::from_wire(&h))));
        }
        Output::FrameEnd { .. } => {}
    }
    v
}

/// The SLCAN link.
pub struct SlcanLink {
    port: Reopening,
    enc: Encoder,
    surface: bool,
    line: String,
    inbox: Vec<u8>,
}

impl SlcanLink {
    /// A link to the SLCAN device at `path`.
    pub fn new(
        path: &str,
        tty_baud: u32,
        bitrate: u32,
        init: bool,
        ids: CanConfig,
        surface: bool,
    ) -> Self {
        let mut port = Reopening::new(
            path,
            tty_baud,
            Duration::from_millis(100),
            Duration::from_millis(200),
        );
        if init {
            let s = slcan::bitrate_command(bitrate).unwrap_or("S6");
            port.on_open = format!("C\r{s}\rO\r").into_bytes();
        }
        Self {
            port,
            enc: Encoder::new(ids),
            surface,
            line: String::with_capacity(64),
            inbox: Vec::with_capacity(64),
        }
    }

    /// Reads what the other side sent and answers its commands.
    fn serve(&mut self) {
        let mut replies = String::new();
        if let Some(p) = self.port.port() {
            let n = p.bytes_to_read().unwrap_or(0);
            if n > 0 {
                let mut buf = [0u8; 256];
                match p.read(&mut buf) {
                    Ok(k) => self.inbox.extend_from_slice(buf.get(..k).unwrap_or(&[])),
                    Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                    Err(_) => self.port.close(),
                }
            }
        }
        while let Some(pos) = self.inbox.iter().position(|&b| b == b'\r' || b == 0x07) {
            let cmd: Vec<u8> = self.inbox.drain(..=pos).collect();
            let cmd = String::from_utf8_lossy(&cmd);
            // Only a host's commands get an answer: not empty lines, frames
            // or replies (a real adapter's `\r`, `z`, bell), which would
            // start a ping-pong.
            let first = cmd.trim_matches(['\r', '\n', '\x07']).bytes().next();
            if matches!(
                first,
                Some(
                    b'C' | b'O'
                        | b'L'
                        | b'S'
                        | b's'
                        | b'Y'
                        | b'M'
                        | b'm'
                        | b'W'
                        | b'X'
                        | b'U'
                        | b'V'
                        | b'v'
                        | b'N'
                        | b'F'
                )
            ) {
                replies.push_str(slcan::answer(&cmd));
            }
        }
        if self.inbox.len() > 1024 {
            self.inbox.clear();
        }
        if !replies.is_empty() {
            let _ = self.port.write(replies.as_bytes());
        }
    }
}

impl Link for SlcanLink {
    fn deliver(&mut self, out: &Output, ctx: &Context) -> Delivery {
        self.serve();
        let frames = frames_of(&mut self.enc, self.surface, out, ctx);
        if frames.is_empty() {
            return Delivery::Ignored;
        }
        self.line.clear();
        for f in &frames {
            slcan::format(f, &mut self.line);
        }
        if self.port.write(self.line.as_bytes()) {
            Delivery::Sent
        } else {
            Delivery::Lost
        }
    }

    fn idle(&mut self) {
        self.serve();
    }

    fn is_up(&self) -> bool {
        self.port.is_open()
    }
}

/// Starts a CAN sink. A `socketcan:` device needs the `socketcan` feature.
pub fn spawn(cfg: CanSinkConfig) -> std::io::Result<Sink> {
    match &cfg.device {
        Device::Slcan {
            path,
            bitrate,
            tty_baud,
            init,
        } => {
            let name = format!("can:slcan:{path}@{bitrate}");
            let link = SlcanLink::new(path, *tty_baud, *bitrate, *init, cfg.ids, cfg.surface);
            Sink::spawn(&name, link, cfg.capacity)
        }
        #[cfg(feature = "socketcan")]
        Device::Socket { iface } => {
            let link = socket::SocketLink::new(iface, cfg.ids, cfg.surface);
            Sink::spawn(&format!("can:socketcan:{iface}"), link, cfg.capacity)
        }
        #[cfg(not(feature = "socketcan"))]
        Device::Socket { .. } => Err(std::io::Error::new(
            std::io::ErrorKind::Unsupported,
            "this build has no SocketCAN support (cargo feature `socketcan`)",
        )),
    }
}

/// Parses a spec and starts the sink.
pub fn spawn_spec(spec: &str) -> Result<Sink, CanSpecError> {
    let cfg = CanSinkConfig::from_spec(spec)?;
    spawn(cfg).map_err(|error| CanSpecError::Spawn {
        spec: spec.into(),
        error,
    })
}
