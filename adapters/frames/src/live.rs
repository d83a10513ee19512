//! Live sources read in order: frames in the order the device gives them;
//! a damaged frame is `Bad`; a device that goes away is `Lost`, and asking
//! again tries to reopen it; a recording's end is `End`.

use omnisurf_camera::CameraInfo;
use omnisurf_core::io::{DepthSource, SourceError};

use crate::stream::{BadFrame, FrameStream, LostSource, Next};

/// A live [`DepthSource`] the host can reopen.
pub trait LiveSource: DepthSource + Send {
    /// Intrinsics and depth unit.
    fn camera(&self) -> &CameraInfo;
    /// Frames in a recording; `None` for a device.
    fn length(&self) -> Option<usize>;
    /// Opens the device again after it was lost.
    fn reopen(&mut self) -> Result<(), ReopenError>;
}

/// Why a lost [`LiveSource`] could not be opened again.
#[derive(Debug)]
#[non_exhaustive]
pub enum ReopenError {
    /// The device's driver refused (its own error, which says why).
    Device(Box<dyn std::error::Error + Send + Sync>),
}

impl ReopenError {
    /// The driver's own error.
    pub fn device(e: impl std::error::Error + Send + Sync + 'static) -> Self {
        Self::Device(Box::new(e))
    }
}

impl std::fmt::Display for ReopenError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Device(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for ReopenError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Device(e) => Some(e.as_ref()),
        }
    }
}

/// A [`LiveSource`] read in order as a [`FrameStream`].
pub struct LiveStream {
    source: Box<dyn LiveSource>,
    camera: CameraInfo,
    lost: bool,
    reopened: u32,
}

impl LiveStream {
    /// Wraps an open source.
    pub fn new(source: Box<dyn LiveSource>) -> Self {
        Self {
            camera: source.camera().clone(),
            source,
            lost: false,
            reopened: 0,
        }
    }

    /// How many times the device was reopened after being lost.
    pub fn reopened(&self) -> u32 {
        self.reopened
    }
}

impl FrameStream for LiveStream {
    fn camera(&self) -> &CameraInfo {
        &self.camera
    }

    fn next(&mut self, buf: &mut Vec<u16>) -> Next {
        if self.lost {
            if let Err(e) = self.source.reopen() {
                // Not back yet: wait a little rather than spin.
                std::thread::sleep(std::time::Duration::from_millis(250));
                return Next::Lost(LostSource::NotBack(e));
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
                Next::Frame(info)
            }
            Err(SourceError::End) => Next::End,
            Err(SourceError::Lost) => {
                self.lost = true;
                Next::Lost(LostSource::Stopped)
            }
            Err(SourceError::BadFrame(e)) => Next::Bad(BadFrame::Damaged(e)),
        }
    }

    /// A device delivers at the pace of the world; a recording as fast as
    /// it is read.
    fn live(&self) -> bool {
        self.source.length().is_none()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use omnisurf_core::camera::Intrinsics;
    use omnisurf_core::frame::{DepthFrame, FrameError};
    use omnisurf_core::io::FrameInfo;
    use std::collections::VecDeque;

    /// A source that plays a script of results, and whose reopen fails
    /// `refusals` times before it succeeds.
    struct Scripted {
        camera: CameraInfo,
        script: VecDeque<Result<u16, SourceError>>,
        pixels: Vec<u16>,
        refusals: u32,
        index: u32,
    }

    impl DepthSource for Scripted {
        fn next_frame(&mut self) -> Result<(DepthFrame<'_>, FrameInfo), SourceError> {
            let depth = self.script.pop_front().unwrap_or(Err(SourceError::End))?;
            self.pixels = vec![depth; 4];
            let info = FrameInfo {
                index: self.index,
                t_us: u64::from(self.index) * 33_333,
            };
            self.index += 1;
            let frame = DepthFrame::new_checked(&self.pixels, 2, 2, 2, 1.0)
                .map_err(SourceError::BadFrame)?;
            Ok((frame, info))
        }
    }

    impl LiveSource for Scripted {
        fn camera(&self) -> &CameraInfo {
            &self.camera
        }
        fn length(&self) -> Option<usize> {
            None
        }
        fn reopen(&mut self) -> Result<(), ReopenError> {
            if self.refusals > 0 {
                self.refusals -= 1;
                return Err(ReopenError::Device("not back".into()));
            }
            Ok(())
        }
    }

    #[test]
    fn lost_sources_are_reopened_and_ends_end() {
        let source = Scripted {
            camera: CameraInfo {
                intrinsics: Intrinsics::pinhole(2, 2, 1.0, 1.0, 0.5, 0.5),
                depth_unit_mm: 1.0,
                name: None,
            },
            script: VecDeque::from([
                Ok(700),
                Err(SourceError::Lost),
                Err(SourceError::BadFrame(FrameError::TooShort)),
                Ok(800),
            ]),
            pixels: Vec::new(),
            refusals: 1,
            index: 0,
        };
        let mut stream = LiveStream::new(Box::new(source));
        assert!(stream.live(), "a device delivers at its own pace");
        let mut buf = Vec::new();
        assert!(matches!(stream.next(&mut buf), Next::Frame(i) if i.index == 0));
        assert_eq!(buf, [700; 4]);
        assert!(matches!(stream.next(&mut buf), Next::Lost(_)));
        // Not back on the first try: still lost, and it says why.
        assert!(
            matches!(stream.next(&mut buf), Next::Lost(e) if e.to_string().contains("not back"))
        );
        // Back: the damaged frame is bad on its own, then frames again.
        assert!(
            matches!(stream.next(&mut buf), Next::Bad(e) if e.to_string().contains("bad frame"))
        );
        assert_eq!(stream.reopened(), 1);
        assert!(matches!(stream.next(&mut buf), Next::Frame(i) if i.index == 1));
        assert_eq!(buf, [800; 4]);
        assert!(stream.next(&mut buf).is_end());
    }
}
