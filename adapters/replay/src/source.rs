//! [`ReplaySource`]: a [`DepthSource`] over a recording or a fakenect dump.

use omnisurf_camera::CameraInfo;
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::io::{DepthSource, FrameInfo, SourceError};

use crate::error::{ReplayError, ReplayErrorKind};
use crate::fakenect::Fakenect;
use crate::recording::Recording;

/// Either kind of stored depth source.
#[derive(Debug, Clone)]
pub enum Reader {
    /// A recording directory.
    Recording(Recording),
    /// A libfreenect fakenect dump.
    Fakenect(Fakenect),
}

impl From<Recording> for Reader {
    fn from(r: Recording) -> Self {
        Self::Recording(r)
    }
}

impl From<Fakenect> for Reader {
    fn from(f: Fakenect) -> Self {
        Self::Fakenect(f)
    }
}

impl Reader {
    /// The camera of the source.
    pub fn camera(&self) -> &CameraInfo {
        match self {
            Self::Recording(r) => r.camera(),
            Self::Fakenect(f) => f.camera(),
        }
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        match self {
            Self::Recording(r) => r.len(),
            Self::Fakenect(f) => f.len(),
        }
    }

    /// Whether there are no frames (never, for an opened source).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Capture time of frame `index`, µs from the start.
    pub fn t_us(&self, index: usize) -> u64 {
        match self {
            Self::Recording(r) => r.t_us(index),
            Self::Fakenect(f) => f.t_us(index),
        }
    }

    /// Decodes frame `index` into `buf` (resized to width x height).
    pub fn read_frame(&self, index: usize, buf: &mut Vec<u16>) -> Result<(), ReplayError> {
        match self {
            Self::Recording(r) => r.read_frame(index, buf),
            Self::Fakenect(f) => f.read_frame(index, buf),
        }
    }
}

/// Yields the frames of a [`Reader`] in order, as a [`DepthSource`].
///
/// A frame that cannot be decoded is, by default, skipped: it is counted in
/// [`skipped`](Self::skipped), its error is kept in
/// [`last_error`](Self::last_error), and the next frame is tried, so one
/// damaged file does not end a long replay. `FrameInfo::index` stays the
/// frame's position in the source, so the indices of the frames returned
/// jump over a skipped one.
///
/// In strict mode the first bad frame ends the run instead: that call
/// returns the error (as `SourceError::BadFrame` from
/// [`next_frame`](DepthSource::next_frame), or in full from
/// [`try_next`](Self::try_next)), and every later call returns the end.
///
/// The decoded pixels live in one buffer reused for every frame.
pub struct ReplaySource {
    reader: Reader,
    strict: bool,
    next: usize,
    stopped: bool,
    pixels: Vec<u16>,
    skipped: u32,
    last_error: Option<ReplayError>,
}

impl ReplaySource {
    /// A source starting at the first frame of `reader`.
    pub fn new(reader: impl Into<Reader>, strict: bool) -> Self {
        let reader = reader.into();
        let pixels = Vec::with_capacity(reader.camera().pixel_count());
        Self {
            reader,
            strict,
            next: 0,
            stopped: false,
            pixels,
            skipped: 0,
            last_error: None,
        }
    }

    /// The camera of the source.
    pub fn camera(&self) -> &CameraInfo {
        self.reader.camera()
    }

    /// The underlying reader (for `len`, frame paths, truth...).
    pub fn reader(&self) -> &Reader {
        &self.reader
    }

    /// How many bad frames were skipped so far (always 0 in strict mode).
    pub fn skipped(&self) -> u32 {
        self.skipped
    }

    /// The error of the most recent bad frame, skipped or not.
    pub fn last_error(&self) -> Option<&ReplayError> {
        self.last_error.as_ref()
    }

    /// The next frame, with the full error on failure.
    ///
    /// `None` at the end. `Some(Err(e))` only in strict mode, for the bad
    /// frame that ends the run; without strict mode bad frames are skipped
    /// as described on the type and only show in `skipped`/`last_error`.
    pub fn try_next(&mut self) -> Option<Result<(DepthFrame<'_>, FrameInfo), &ReplayError>> {
        let index = match self.advance() {
            Step::Frame(index) => index,
            Step::End => return None,
            Step::Failed => return self.last_error.as_ref().map(Err),
        };
        let info = FrameInfo {
            index: u32::try_from(index).unwrap_or(u32::MAX),
            t_us: self.reader.t_us(index),
        };
        let frame = self.reader.camera().frame(&self.pixels);
        match frame {
            Ok(frame) => Some(Ok((frame, info))),
            // Cannot happen for a camera that `open` validated; reported
            // rather than unwrapped all the same.
            Err(e) => {
                self.stopped = true;
                let path = match &self.reader {
                    Reader::Recording(r) => r.frame_path(index),
                    Reader::Fakenect(f) => f.frame_path(index),
                };
                let path = path.map(ToOwned::to_owned).unwrap_or_default();
                self.last_error = Some(ReplayError::new(path, ReplayErrorKind::Frame(e)));
                self.last_error.as_ref().map(Err)
            }
        }
    }

    /// Decodes the next good frame into `pixels`.
    fn advance(&mut self) -> Step {
        while !self.stopped && self.next < self.reader.len() {
            let index = self.next;
            self.next += 1;
            match self.reader.read_frame(index, &mut self.pixels) {
                Ok(()) => return Step::Frame(index),
                Err(e) => {
                    self.last_error = Some(e);
                    if self.strict {
                        self.stopped = true;
                        return Step::Failed;
                    }
                    self.skipped = self.skipped.saturating_add(1);
                }
            }
        }
        Step::End
    }
}

impl std::fmt::Debug for ReplaySource {
    /// Leaves out the pixel buffer.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReplaySource")
            .field("reader", &self.reader)
            .field("strict", &self.strict)
            .field("next", &self.next)
            .field("stopped", &self.stopped)
            .field("skipped", &self.skipped)
            .field("last_error", &self.last_error)
            .finish_non_exhaustive()
    }
}

enum Step {
    Frame(usize),
    Failed,
    End,
}

impl DepthSource for ReplaySource {
    /// See [`ReplaySource`]: `SourceError::End` at the end, a bad frame as
    /// [`ReplayError::to_source_error`] in strict mode.
    fn next_frame(&mut self) -> Result<(DepthFrame<'_>, FrameInfo), SourceError> {
        match self.try_next() {
            None => Err(SourceError::End),
            Some(Ok(frame)) => Ok(frame),
            Some(Err(e)) => Err(e.to_source_error()),
        }
    }
}
