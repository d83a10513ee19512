//! The camera a depth stream comes from: [`CameraInfo`], its intrinsics and
//! depth unit. Recordings, live cameras and the simulator all describe their
//! frames with it; the `camera.toml` file that stores one is
//! `omnisurf-replay`'s.

use omnisurf_core::camera::Intrinsics;
use omnisurf_core::frame::{DepthFrame, FrameError};

/// The camera a recording was made with.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraInfo {
    /// Pinhole intrinsics (and distortion) of the depth image.
    pub intrinsics: Intrinsics,
    /// Millimetres per depth count in the frames.
    pub depth_unit_mm: f32,
    /// A free-form name of the camera, if one was given.
    pub name: Option<String>,
}

impl CameraInfo {
    /// A frame of this camera over `pixels`: rows packed, no padding.
    pub fn frame<'a>(&self, pixels: &'a [u16]) -> Result<DepthFrame<'a>, FrameError> {
        let i = &self.intrinsics;
        DepthFrame::new_checked(
            pixels,
            i.width,
            i.height,
            usize::from(i.width),
            self.depth_unit_mm,
        )
    }

    /// Number of pixels in one frame.
    pub fn pixel_count(&self) -> usize {
        usize::from(self.intrinsics.width) * usize::from(self.intrinsics.height)
    }
}
