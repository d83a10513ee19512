//! Depth sources as the run loop reads them: one frame after another, each
//! source in a thread of its own. A recording is read as fast as it can be;
//! a live camera (or a recording paced as one, `--realtime`) delivers frames
//! at the pace of the world, and may stall or go away.

use std::ops::RangeInclusive;
use std::str::FromStr;
use std::time::{Duration, Instant};

use omnisurf_camera::CameraInfo;
use omnisurf_core::io::FrameInfo;

use omnisurf_core::frame::FrameError;

use crate::{Frames, ReadError, ReopenError};

/// What a source gave.
#[derive(Debug)]
pub enum Next {
    /// A frame, in the buffer.
    Frame(FrameInfo),
    /// A frame that could not be read (why); the next may be fine.
    Bad(BadFrame),
    /// The device went away (why). Asking again tries to reopen it.
    Lost(LostSource),
    /// No more frames.
    End,
}

impl Next {
    /// Whether the source has no more frames.
    pub fn is_end(&self) -> bool {
        matches!(self, Self::End)
    }
}

/// Why a frame could not be read; the next may be fine.
#[derive(Debug)]
#[non_exhaustive]
pub enum BadFrame {
    /// A stored frame could not be read (the error names the file and
    /// what is wrong with it).
    Read(ReadError),
    /// The device gave a damaged frame (its size or its buffer is wrong).
    Damaged(FrameError),
}

impl std::fmt::Display for BadFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Read(e) => write!(f, "{e}"),
            Self::Damaged(e) => write!(f, "bad frame: {e}"),
        }
    }
}

impl std::error::Error for BadFrame {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Read(e) => Some(e),
            Self::Damaged(e) => Some(e),
        }
    }
}

/// Why a source went away.
#[derive(Debug)]
#[non_exhaustive]
pub enum LostSource {
    /// The device stopped giving frames.
    Stopped,
    /// It is still gone: opening it again failed (the driver's error).
    NotBack(ReopenError),
    /// A fault was injected (`--fault lost:A[-B]`) at this frame.
    Injected {
        /// The frame's index.
        index: u32,
    },
}

impl std::fmt::Display for LostSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Stopped => f.write_str("the device stopped giving frames"),
            Self::NotBack(e) => write!(f, "not back yet: {e}"),
            Self::Injected { index } => write!(f, "fault injected at frame {index}"),
        }
    }
}

impl std::error::Error for LostSource {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::NotBack(e) => Some(e),
            Self::Stopped | Self::Injected { .. } => None,
        }
    }
}

/// A source of depth frames, read in order.
pub trait FrameStream: Send {
    /// The camera.
    fn camera(&self) -> &CameraInfo;
    /// The next frame, into `buf` (resized to the frame).
    fn next(&mut self, buf: &mut Vec<u16>) -> Next;
    /// Whether frames come at the pace of the world rather than as fast as
    /// they can be read (then the run loop watches for stalls by the clock).
    fn live(&self) -> bool {
        false
    }
}

/// A recording (or simulation) read front to back.
pub struct Sequential<F> {
    frames: F,
    index: usize,
}

impl<F: Frames + Send> Sequential<F> {
    /// Reads `frames` from the first.
    pub fn new(frames: F) -> Self {
        Self { frames, index: 0 }
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

impl<F: Frames + Send> FrameStream for Sequential<F> {
    fn camera(&self) -> &CameraInfo {
        self.frames.camera()
    }

    fn next(&mut self, buf: &mut Vec<u16>) -> Next {
        if self.index >= self.frames.len() {
            return Next::End;
        }
        let i = self.index;
        self.index += 1;
        match self.frames.read(i, buf) {
            Ok(info) => Next::Frame(info),
            Err(e) => Next::Bad(BadFrame::Read(e)),
        }
    }
}

/// A source delivered at its own frame times, as a camera would: each frame
/// is held back until its time stamp is due by the clock.
pub struct Paced<S> {
    inner: S,
    start: Option<(Instant, u64)>,
}

impl<S: FrameStream> Paced<S> {
    /// `inner`, paced.
    pub fn new(inner: S) -> Self {
        Self { inner, start: None }
    }
}

impl<S: FrameStream> FrameStream for Paced<S> {
    fn camera(&self) -> &CameraInfo {
        self.inner.camera()
    }

    fn next(&mut self, buf: &mut Vec<u16>) -> Next {
        let next = self.inner.next(buf);
        if let Next::Frame(info) = &next {
            let (t0, us0) = *self.start.get_or_insert((Instant::now(), info.t_us));
            let due = t0 + Duration::from_micros(info.t_us.saturating_sub(us0));
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        next
    }

    fn live(&self) -> bool {
        true
    }
}

/// A fault injected into a source, by the index of the frames it affects
/// (`--fault KIND:FIRST[-LAST]`), to see what a robot controller sees when a
/// camera misbehaves.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Fault {
    /// `lost`: the device is gone for these frames (they are reported as
    /// lost), then comes back.
    Lost(RangeInclusive<u32>),
    /// `stall`: these frames never arrive (a paced source is silent for them).
    Stall(RangeInclusive<u32>),
    /// `short`: these frames arrive with half their pixels.
    Short(RangeInclusive<u32>),
    /// `back`: these frames' time stamps jump one second back.
    Back(RangeInclusive<u32>),
}

/// A `--fault` that does not parse (the message names the accepted forms).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FaultError {
    /// The text found.
    pub text: String,
    /// Why a frame index did not parse, when that was the fault.
    pub index: Option<std::num::ParseIntError>,
}

impl std::fmt::Display for FaultError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "fault `{}`: expected lost:A[-B], stall:A[-B], short:A[-B] or back:A[-B] (frame indices)",
            self.text
        )
    }
}

impl std::error::Error for FaultError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.index.as_ref().map(|e| e as _)
    }
}

impl FromStr for Fault {
    type Err = FaultError;

    fn from_str(s: &str) -> Result<Self, FaultError> {
        let bad = |index| FaultError {
            text: s.into(),
            index,
        };
        let usage = || bad(None);
        let (kind, span) = s.split_once(':').ok_or_else(usage)?;
        let (a, b) = span.split_once('-').unwrap_or((span, span));
        let (a, b): (u32, u32) = (
            a.trim().parse().map_err(|e| bad(Some(e)))?,
            b.trim().parse().map_err(|e| bad(Some(e)))?,
        );
        if b < a {
            return Err(usage());
        }
        Ok(match kind {
            "lost" => Self::Lost(a..=b),
            "stall" => Self::Stall(a..=b),
            "short" => Self::Short(a..=b),
            "back" => Self::Back(a..=b),
            _ => return Err(usage()),
        })
    }
}

/// A source with faults injected. Wrap it around a paced source, so that
/// lost frames are reported at the camera's pace and stalled ones are silence.
pub struct Faulty<S> {
    inner: S,
    faults: Vec<Fault>,
}

impl<S: FrameStream> Faulty<S> {
    /// `inner` with `faults`.
    pub fn new(inner: S, faults: Vec<Fault>) -> Self {
        Self { inner, faults }
    }
}

impl<S: FrameStream> FrameStream for Faulty<S> {
    fn camera(&self) -> &CameraInfo {
        self.inner.camera()
    }

    fn next(&mut self, buf: &mut Vec<u16>) -> Next {
        loop {
            let next = self.inner.next(buf);
            let Next::Frame(mut info) = next else {
                return next;
            };
            let mut lost = false;
            let mut stalled = false;
            for fault in &self.faults {
                match fault {
                    Fault::Lost(r) => lost |= r.contains(&info.index),
                    Fault::Stall(r) => stalled |= r.contains(&info.index),
                    Fault::Short(r) if r.contains(&info.index) => buf.truncate(buf.len() / 2),
                    Fault::Back(r) if r.contains(&info.index) => {
                        info.t_us = info.t_us.saturating_sub(1_000_000);
                    }
                    Fault::Short(_) | Fault::Back(_) => {}
                }
            }
            if lost {
                return Next::Lost(LostSource::Injected { index: info.index });
            }
            if !stalled {
                return Next::Frame(info);
            }
        }
    }

    fn live(&self) -> bool {
        self.inner.live()
    }
}
