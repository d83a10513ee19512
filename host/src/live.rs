//! Live sources (OpenNI2 devices and `.oni` files, V4L2 cameras) behind the
//! run loop's [`Frames`]: frames come in the order the device gives them,
//! whatever index is asked for; a recording's end ends the run; a lost
//! device is reopened on the next read, its frames meanwhile dropped.
//! Each source is compiled in by its cargo feature.

use omnisurf_core::io::{DepthSource, FrameInfo, SourceError};
use omnisurf_replay::CameraInfo;

use crate::cli::SourceSpec;
use crate::frames::Frames;

/// A live [`DepthSource`] the host can reopen.
pub trait LiveSource: DepthSource {
    /// Intrinsics and depth unit.
    fn camera(&self) -> &CameraInfo;
    /// Frames in a recording; `None` for a device.
    fn length(&self) -> Option<usize>;
    /// Opens the device again after it was lost.
    fn reopen(&mut self) -> Result<(), String>;
}

/// A [`LiveSource`] read in order as [`Frames`].
pub struct LiveFrames {
    source: Box<dyn LiveSource>,
    camera: CameraInfo,
    ended: bool,
    lost: bool,
    reopened: u32,
}

impl LiveFrames {
    /// Wraps an open source.
    pub fn new(source: Box<dyn LiveSource>) -> Self {
        Self {
            camera: source.camera().clone(),
            source,
            ended: false,
            lost: false,
            reopened: 0,
        }
    }

    /// How many times the device was reopened after being lost.
    pub fn reopened(&self) -> u32 {
        self.reopened
    }
}

impl Frames for LiveFrames {
    fn camera(&self) -> &CameraInfo {
        &self.camera
    }
    /// A recording's length; a device goes on until the program is stopped.
    fn len(&self) -> usize {
        self.source.length().unwrap_or(usize::MAX)
    }
    fn ended(&self) -> bool {
        self.ended
    }
    fn read(&mut self, _index: usize, buf: &mut Vec<u16>) -> Result<FrameInfo, String> {
        if self.lost {
            if let Err(e) = self.source.reopen() {
                // Not back yet: wait a little rather than spin.
                std::thread::sleep(std::time::Duration::from_millis(250));
                return Err(format!("source lost, not back yet: {e}"));
            }
            self.lost = false;
            self.reopened = self.reopened.saturating_add(1);
        }
        match self.source.next_frame() {
            Ok((frame, info)) => {
                buf.clear();
                for v in 0..frame.height() {
                    buf.extend_from_slice(frame.row(v).unwrap_or(&[]));
                }
                Ok(info)
            }
            Err(SourceError::End) => {
                self.ended = true;
                Err("end of source".into())
            }
            Err(SourceError::Lost) => {
                self.lost = true;
                Err("source lost".into())
            }
            Err(e) => Err(e.to_string()),
        }
    }
}

/// Opens a `v4l2:` or `openni2:` source, or says which feature it needs.
pub fn open(spec: &SourceSpec) -> Result<LiveFrames, String> {
    match spec {
        #[cfg(feature = "openni2")]
        SourceSpec::OpenNi2(uri) => {
            let source = omnisurf_openni2::OpenNi2Source::open(
                uri,
                omnisurf_openni2::OpenOptions::new(),
            )
            .map_err(|e| e.to_string())?;
            if source.intrinsics_from() == omnisurf_openni2::IntrinsicsFrom::NominalFov {
                eprintln!(
                    "omnisurf: openni2:{uri} reports no field of view; assuming 58 x 45 degrees"
                );
            }
            Ok(LiveFrames::new(Box::new(source)))
        }
        #[cfg(not(feature = "openni2"))]
        SourceSpec::OpenNi2(_) => Err(not_built("openni2", "OpenNI2")),
        #[cfg(not(feature = "v4l2"))]
        SourceSpec::V4l2(_) => Err(not_built("v4l2", "V4L2")),
        other => Err(format!("{other:?} is not a live source")),
    }
}

#[allow(dead_code)]
fn not_built(feature: &str, what: &str) -> String {
    format!(
        "this omnisurf was built without {what} sources: rebuild with \
         `cargo build --release -p omnisurf --features {feature}` (see README, Live sources)"
    )
}

#[cfg(feature = "openni2")]
impl LiveSource for omnisurf_openni2::OpenNi2Source {
    fn camera(&self) -> &CameraInfo {
        omnisurf_openni2::OpenNi2Source::camera(self)
    }
    fn length(&self) -> Option<usize> {
        self.len().map(|n| n as usize)
    }
    fn reopen(&mut self) -> Result<(), String> {
        omnisurf_openni2::OpenNi2Source::reopen(self).map_err(|e| e.to_string())
    }
}
