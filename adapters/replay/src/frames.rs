//! Both kinds of recording as [`omnisurf_frames::Frames`], read by index.

use omnisurf_camera::CameraInfo;
use omnisurf_core::io::FrameInfo;
use omnisurf_frames::{Frames, ReadError};

use crate::fakenect::Fakenect;
use crate::recording::Recording;

impl Frames for Recording {
    fn camera(&self) -> &CameraInfo {
        Recording::camera(self)
    }
    fn len(&self) -> usize {
        Recording::len(self)
    }
    fn read(&mut self, index: usize, buf: &mut Vec<u16>) -> Result<FrameInfo, ReadError> {
        self.read_frame(index, buf).map_err(ReadError::store)?;
        Ok(FrameInfo {
            index: index as u32,
            t_us: self.t_us(index),
        })
    }
}

impl Frames for Fakenect {
    fn camera(&self) -> &CameraInfo {
        Fakenect::camera(self)
    }
    fn len(&self) -> usize {
        Fakenect::len(self)
    }
    fn read(&mut self, index: usize, buf: &mut Vec<u16>) -> Result<FrameInfo, ReadError> {
        self.read_frame(index, buf).map_err(ReadError::store)?;
        Ok(FrameInfo {
            index: index as u32,
            t_us: self.t_us(index),
        })
    }
}
