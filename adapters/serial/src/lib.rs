//! The serial sink: omnisurf wire messages (see `docs/protocol.md`),
//! COBS-framed with a `0x00` delimiter, written to a serial port.
//!
//! The port is opened by the sink's worker thread, never by the frame loop.
//! When it disappears (a USB adapter unplugged, a pty closed) the worker
//! drops the port, loses — and counts — the messages it is given while the
//! port is away, and tries to reopen it every [`SerialConfig::retry`]. A
//! write that times out (a reader too slow for the line) loses that message;
//! the next frame starts with an extra delimiter so the receiver resyncs at
//! once.
//!
//! ```no_run
//! use omnisurf_serial::{SerialConfig, spawn};
//! let sink = spawn(SerialConfig::from_spec("/dev/ttyUSB0@115200").unwrap()).unwrap();
//! # drop(sink);
//! ```

pub mod decode;

use std::io::Write;
use std::time::{Duration, Instant};

use omnisurf_core::wire::{self, Message, Repr, Touch};
use omnisurf_sinks::{
    split_rate, Context, Delivery, Link, Output, RateError, Sink, DEFAULT_CAPACITY,
};

/// Where and how to write.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SerialConfig {
    /// Device path.
    pub path: String,
    /// Baud rate.
    pub baud: u32,
    /// Write timeout; a write that takes longer loses its message.
    pub write_timeout: Duration,
    /// Time between reopen attempts while the port is away.
    pub retry: Duration,
    /// Queue capacity, in messages.
    pub capacity: usize,
}

impl SerialConfig {
    /// A configuration with the defaults (115200 baud, 100 ms write timeout,
    /// 200 ms retry, 256 messages).
    pub fn new(path: &str, baud: u32) -> Self {
        Self {
            path: path.to_owned(),
            baud,
            write_timeout: Duration::from_millis(100),
            retry: Duration::from_millis(200),
            capacity: DEFAULT_CAPACITY,
        }
    }

    /// Parses the part of `--sink serial:PATH[@BAUD]` after `serial:`.
    pub fn from_spec(spec: &str) -> Result<Self, SerialSpecError> {
        let (path, baud) = split_rate(spec, 115_200).map_err(SerialSpecError::Rate)?;
        if path.is_empty() {
            return Err(SerialSpecError::NoPath(spec.to_owned()));
        }
        Ok(Self::new(path, baud))
    }
}

/// A `--sink serial:...` that does not parse.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum SerialSpecError {
    /// `PATH[@BAUD]` has a baud rate that is not a number.
    Rate(RateError),
    /// No device path before the `@`; the whole spec.
    NoPath(String),
}

impl std::fmt::Display for SerialSpecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Rate(e) => write!(f, "{e}"),
            Self::NoPath(spec) => write!(f, "no device path in {spec:?}"),
        }
    }
}

impl std::error::Error for SerialSpecError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Rate(e) => Some(e),
            Self::NoPath(_) => None,
        }
    }
}

/// Opens a serial port (or pty) for writing: raw, 8N1, no flow control.
pub fn open_port(
    path: &str,
    baud: u32,
    timeout: Duration,
) -> serialport::Result<Box<dyn serialport::SerialPort>> {
    serialport::new(path, baud)
        .timeout(timeout)
        .data_bits(serialport::DataBits::Eight)
        .parity(serialport::Parity::None)
        .stop_bits(serialport::StopBits::One)
        .flow_control(serialport::FlowControl::None)
        .open()
}

/// The wire message for an output, if it has one.
pub fn repr_of(out: &Output, ctx: &Context) -> Option<Repr> {
    let (t_us, message) = match out {
        Output::Touch { event, fingers } => (
            event.t_us,
            Message::Touch(Touch::from_event(event, *fingers)),
        ),
        Output::Gesture { t_us, gesture } => (*t_us, Message::Gesture(*gesture)),
        Output::Heartbeat { t_us, heartbeat } => {
            let mut h = *heartbeat;
            h.sink_dropped = u32::try_from(ctx.dropped).unwrap_or(u32::MAX);
            (*t_us, Message::Heartbeat(h))
        }
        Output::FrameEnd { .. } => return None,
    };
    Some(Repr {
        seq: ctx.seq,
        t_us,
        message,
    })
}

/// Something a [`SerialLink`] writes bytes to, reopened when it fails.
pub struct Reopening {
    path: String,
    baud: u32,
    timeout: Duration,
    retry: Duration,
    port: Option<Box<dyn serialport::SerialPort>>,
    next_try: Instant,
    /// Set after a failed write: the next frame starts with a delimiter.
    pub resync: bool,
    /// Times the port was (re)opened.
    pub opens: u64,
    /// Sent right after each (re)open (an adapter's init sequence).
    pub on_open: Vec<u8>,
}

impl Reopening {
    /// A port that will be opened at the first use.
    pub fn new(path: &str, baud: u32, timeout: Duration, retry: Duration) -> Self {
        Self {
            path: path.to_owned(),
            baud,
            timeout,
            retry,
            port: None,
            next_try: Instant::now(),
            resync: false,
            opens: 0,
            on_open: Vec::new(),
        }
    }

    /// The port, opening it if it is closed and a retry is due.
    pub fn port(&mut self) -> Option<&mut Box<dyn serialport::SerialPort>> {
        if self.port.is_none() && Instant::now() >= self.next_try {
            match open_port(&self.path, self.baud, self.timeout) {
                Ok(mut p) => {
                    let _ = p.clear(serialport::ClearBuffer::Input);
                    if !self.on_open.is_empty() {
                        let _ = p.write_all(&self.on_open);
                    }
                    self.port = Some(p);
                    self.opens += 1;
                }
                Err(_) => self.next_try = Instant::now() + self.retry,
            }
        }
        self.port.as_mut()
    }

    /// Whether the port is open.
    pub fn is_open(&self) -> bool {
        self.port.is_some()
    }

    /// Writes all of `bytes`. A timeout keeps the port; any other error
    /// closes it (to be reopened later).
    pub fn write(&mut self, bytes: &[u8]) -> bool {
        let resync = self.resync;
        let Some(p) = self.port() else {
            return false;
        };
        let r = if resync {
            p.write_all(&[0]).and_then(|()| p.write_all(bytes))
        } else {
            p.write_all(bytes)
        };
        match r {
            Ok(()) => {
                self.resync = false;
                true
            }
            Err(e) => {
                self.resync = true;
                if e.kind() != std::io::ErrorKind::TimedOut {
                    self.port = None;
                    self.next_try = Instant::now() + self.retry;
                }
                false
            }
        }
    }

    /// Drops the port (after a read error, say).
    pub fn close(&mut self) {
        self.port = None;
        self.next_try = Instant::now() + self.retry;
    }
}

/// The serial link: wire frames to a [`Reopening`] port.
pub struct SerialLink {
    port: Reopening,
    frame: [u8; wire::MAX_FRAME_LEN],
}

impl SerialLink {
    /// A link for `cfg`; the port is opened on the worker thread.
    pub fn new(cfg: &SerialConfig) -> Self {
        Self {
            port: Reopening::new(&cfg.path, cfg.baud, cfg.write_timeout, cfg.retry),
            frame: [0; wire::MAX_FRAME_LEN],
        }
    }
}

impl Link for SerialLink {
    fn deliver(&mut self, out: &Output, ctx: &Context) -> Delivery {
        let Some(repr) = repr_of(out, ctx) else {
            return Delivery::Ignored;
        };
        let Ok(n) = wire::encode_frame(&repr, &mut self.frame) else {
            return Delivery::Lost;
        };
        let bytes = self.frame.get(..n).unwrap_or(&[]);
        if self.port.write(bytes) {
            Delivery::Sent
        } else {
            Delivery::Lost
        }
    }

    fn idle(&mut self) {
        let _ = self.port.port();
    }

    fn is_up(&self) -> bool {
        self.port.is_open()
    }
}

/// Starts a serial sink.
pub fn spawn(cfg: SerialConfig) -> std::io::Result<Sink> {
    let name = format!("serial:{}@{}", cfg.path, cfg.baud);
    Sink::spawn(&name, SerialLink::new(&cfg), cfg.capacity)
}
