//! Random access to the frames of a recording, whatever stores them: a
//! recording directory or a fakenect dump (`omnisurf-replay` implements
//! [`Frames`] for both), or a simulation in memory ([`MemoryFrames`]).
//! Calibration reads a recording twice; `run` reads it once, in order, as
//! a [`FrameStream`]; a live camera is a [`LiveSource`], reopened by its
//! [`LiveStream`] when it goes away.

mod live;
mod stream;

pub use live::{LiveSource, LiveStream, ReopenError};
pub use stream::{
    BadFrame, Fault, FaultError, Faulty, FrameStream, LostSource, Next, Paced, Sequential,
};

use omnisurf_camera::CameraInfo;
use omnisurf_core::io::FrameInfo;

/// Why a frame could not be read.
#[derive(Debug)]
pub enum ReadError {
    /// There is no frame of that index.
    NoFrame {
        /// The index asked for.
        index: usize,
    },
    /// The store could not give it (the error names the file and what is
    /// wrong with it).
    Store(Box<dyn std::error::Error + Send + Sync>),
}

impl ReadError {
    /// The store's own error.
    pub fn store(e: impl std::error::Error + Send + Sync + 'static) -> Self {
        Self::Store(Box::new(e))
    }
}

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoFrame { index } => write!(f, "frame {index} does not exist"),
            Self::Store(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for ReadError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::NoFrame { .. } => None,
            Self::Store(e) => Some(e.as_ref()),
        }
    }
}

/// Frames that can be read by index.
pub trait Frames {
    /// The camera that took them.
    fn camera(&self) -> &CameraInfo;
    /// How many there are.
    fn len(&self) -> usize;
    /// Whether there are none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Reads frame `index` into `buf`; the error names the file and what is wrong.
    fn read(&mut self, index: usize, buf: &mut Vec<u16>) -> Result<FrameInfo, ReadError>;
}

impl<F: Frames + ?Sized> Frames for &mut F {
    fn camera(&self) -> &CameraInfo {
        (**self).camera()
    }
    fn len(&self) -> usize {
        (**self).len()
    }
    fn read(&mut self, index: usize, buf: &mut Vec<u16>) -> Result<FrameInfo, ReadError> {
        (**self).read(index, buf)
    }
}

impl<F: Frames + ?Sized> Frames for Box<F> {
    fn camera(&self) -> &CameraInfo {
        (**self).camera()
    }
    fn len(&self) -> usize {
        (**self).len()
    }
    fn read(&mut self, index: usize, buf: &mut Vec<u16>) -> Result<FrameInfo, ReadError> {
        (**self).read(index, buf)
    }
}

/// Frames held in memory (a simulation, or a test's).
#[derive(Debug, Clone)]
pub struct MemoryFrames {
    /// The camera.
    pub camera: CameraInfo,
    /// Pixels of each frame, row-major without padding.
    pub frames: Vec<Vec<u16>>,
    /// Time of each frame.
    pub t_us: Vec<u64>,
}

impl Frames for MemoryFrames {
    fn camera(&self) -> &CameraInfo {
        &self.camera
    }
    fn len(&self) -> usize {
        self.frames.len()
    }
    fn read(&mut self, index: usize, buf: &mut Vec<u16>) -> Result<FrameInfo, ReadError> {
        let frame = self.frames.get(index).ok_or(ReadError::NoFrame { index })?;
        buf.clear();
        buf.extend_from_slice(frame);
        Ok(FrameInfo {
            index: index as u32,
            t_us: self
                .t_us
                .get(index)
                .copied()
                .unwrap_or(index as u64 * 33_333),
        })
    }
}
