//! The traits that depth sources and event sinks implement, here so that
//! firmware can implement them as well as the std adapters.
//!
//! ```
//! use omnisurf_core::frame::{DepthFrame, FrameError};
//! use omnisurf_core::io::{DepthSource, SourceError};
//!
//! /// A source that hands out one line buffer filled by DMA.
//! struct LineBuffer { pixels: [u16; 8], index: u32 }
//!
//! impl DepthSource for LineBuffer {
//!     fn next_frame(&mut self) -> Result<(DepthFrame<'_>, FrameInfo), SourceError> {
//!         self.index += 1;
//!         let frame = DepthFrame::new_checked(&self.pixels, 8, 1, 8, 1.0)
//!             .map_err(SourceError::BadFrame)?;
//!         Ok((frame, FrameInfo { index: self.index - 1, t_us: u64::from(self.index) * 33_333 }))
//!     }
//! }
//! # use omnisurf_core::io::FrameInfo;
//! ```

use crate::event::TouchEvent;
use crate::frame::{DepthFrame, FrameError};

/// Where a frame sits in its source.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FrameInfo {
    /// 0-based index of the frame in the source.
    pub index: u32,
    /// Capture time, microseconds from the start of the source.
    pub t_us: u64,
}

/// Why a source gave no frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SourceError {
    /// The source has no more frames (a recording's end).
    End,
    /// This frame was damaged and dropped; the next may be fine.
    BadFrame(FrameError),
    /// The device went away; touches that are down must be cancelled.
    Lost,
}

impl core::fmt::Display for SourceError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::End => f.write_str("end of source"),
            Self::BadFrame(e) => write!(f, "bad frame: {e}"),
            Self::Lost => f.write_str("source lost"),
        }
    }
}

impl core::error::Error for SourceError {}

/// Something that yields depth frames, one at a time.
pub trait DepthSource {
    /// The next frame, borrowed from the source until the next call.
    fn next_frame(&mut self) -> Result<(DepthFrame<'_>, FrameInfo), SourceError>;
}

/// Something that takes touch events. It must not block the frame loop:
/// a sink that cannot keep up drops and counts.
pub trait EventSink {
    /// Why an event could not be taken.
    type Error;
    /// Hands one event to the sink.
    fn send(&mut self, event: &TouchEvent) -> Result<(), Self::Error>;
}
