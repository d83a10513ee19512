//! V4L2 depth cameras as an [`omnisurf_core::io::DepthSource`]: a node
//! streaming `Z16 ` (UVC depth: Intel RealSense D4xx/L5xx, Orbbec) or
//! `Y16 ` (the same little-endian 16-bit layout; the kernel's vivid
//! offers it), through a bounded number of memory-mapped buffers.
//!
//! V4L2 does not carry a depth camera's intrinsics or depth unit: they
//! come from a camera file or the command line ([`V4l2Options`]).
//!
//! Building this crate runs bindgen (the `v4l` crate): it needs `clang`
//! and `libclang-dev`.
#![deny(clippy::indexing_slicing)] // no index that could panic: get() and checked lengths

mod list;
mod source;
mod spec;

pub use list::{nodes, FormatInfo, NodeInfo};
pub use source::{
    fourcc_text, unpack_rows, IntrinsicsFrom, Negotiated, V4l2Error, V4l2Source, NOMINAL_FOV_DEG,
};
pub use spec::{DepthFormat, V4l2Options, V4l2SpecError, MAX_BUFFERS};

/// Read in order by the run loop, and reopened when a V4L2 camera goes away.
impl omnisurf_frames::LiveSource for V4l2Source {
    fn camera(&self) -> &omnisurf_camera::CameraInfo {
        V4l2Source::camera(self)
    }
    fn length(&self) -> Option<usize> {
        None
    }
    fn reopen(&mut self) -> Result<(), omnisurf_frames::ReopenError> {
        V4l2Source::reopen(self).map_err(omnisurf_frames::ReopenError::device)
    }
}
