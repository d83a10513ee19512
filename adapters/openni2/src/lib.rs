//! OpenNI2 depth devices (Kinect v1, Asus Xtion, PrimeSense Carmine and
//! other OpenNI2 drivers) and `.oni` recordings, as an
//! [`omnisurf_core::io::DepthSource`].
//!
//! The OpenNI2 runtime (`libOpenNI2.so.0`, Debian's `libopenni2-0`) is
//! loaded when the first device is opened, not linked, so building this
//! crate needs nothing installed, and a machine without the runtime gets
//! an error that says what to install.
//!
//! ```no_run
//! use omnisurf_core::io::DepthSource;
//! use omnisurf_openni2::{OpenNi2Source, OpenOptions};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut source = OpenNi2Source::open("Dummy", OpenOptions::new())?;
//! let (frame, info) = source.next_frame()?;
//! println!("frame {} at {} us: {}x{}", info.index, info.t_us, frame.width(), frame.height());
//! # Ok(())
//! # }
//! ```
#![deny(clippy::indexing_slicing)] // no index that could panic: get() and checked lengths

mod error;
mod ffi;
pub mod format;
pub mod oni;
mod source;

pub use error::OpenNi2Error;
pub use ffi::{DeviceInfo, VideoMode, DEFAULT_LIBRARY};
pub use format::ModeRequest;
pub use source::{IntrinsicsFrom, OpenNi2Source, OpenOptions};

/// The OpenNI2 devices the runtime's drivers find now.
pub fn devices() -> Result<Vec<DeviceInfo>, OpenNi2Error> {
    ffi::Runtime::get()?.devices()
}

/// Read in order by the run loop, and reopened when an OpenNI2 device or `.oni` recording goes away.
impl omnisurf_frames::LiveSource for OpenNi2Source {
    fn camera(&self) -> &omnisurf_camera::CameraInfo {
        OpenNi2Source::camera(self)
    }
    fn length(&self) -> Option<usize> {
        self.len().map(|n| n as usize)
    }
    fn reopen(&mut self) -> Result<(), omnisurf_frames::ReopenError> {
        OpenNi2Source::reopen(self).map_err(omnisurf_frames::ReopenError::device)
    }
}
