//! Live sources (OpenNI2 devices and `.oni` files, V4L2 cameras) as the run
//! loop's [`FrameStream`]s: frames in the order the device gives them; a
//! damaged frame is `Bad`; a device that goes away is `Lost`, and asking
//! again tries to reopen it; a recording's end is `End`. Each source is
//! compiled in by its cargo feature.

use omnisurf_core::io::{DepthSource, SourceError};
use omnisurf_replay::CameraInfo;

use crate::cli::SourceSpec;
use crate::stream::{FrameStream, Next};

/// A live [`DepthSource`] the host can reopen.
pub trait LiveSource: DepthSource + Send {
    /// Intrinsics and depth unit.
    fn camera(&self) -> &CameraInfo;
    /// Frames in a recording; `None` for a device.
    fn length(&self) -> Option<usize>;
    /// Opens the device again after it was lost.
    fn reopen(&mut self) -> Result<(), String>;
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
                return Next::Lost(format!("not back yet: {e}"));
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
                Next::Lost("the device stopped giving frames".into())
            }
            Err(e) => Next::Bad(e.to_string()),
        }
    }

    /// A device delivers at the pace of the world; a recording as fast as
    /// it is read.
    fn live(&self) -> bool {
        self.source.length().is_none()
    }
}

/// Opens a `v4l2:` or `openni2:` source, or says which feature it needs.
pub fn open(spec: &SourceSpec) -> Result<LiveStream, String> {
    match spec {
        #[cfg(feature = "openni2")]
        SourceSpec::OpenNi2(uri) => {
            let source =
                omnisurf_openni2::OpenNi2Source::open(uri, omnisurf_openni2::OpenOptions::new())
                    .map_err(|e| e.to_string())?;
            if source.intrinsics_from() == omnisurf_openni2::IntrinsicsFrom::NominalFov {
                eprintln!(
                    "omnisurf: openni2:{uri} reports no field of view; assuming 58 x 45 degrees"
                );
            }
            Ok(LiveStream::new(Box::new(source)))
        }
        #[cfg(not(feature = "openni2"))]
        SourceSpec::OpenNi2(_) => Err(not_built("openni2", "OpenNI2")),
        #[cfg(feature = "v4l2")]
        SourceSpec::V4l2(spec) => {
            let spec = spec.display().to_string();
            let options = omnisurf_v4l2::V4l2Options::from_spec(&spec)?;
            let source = omnisurf_v4l2::V4l2Source::open(options).map_err(|e| e.to_string())?;
            if source.intrinsics_from() == omnisurf_v4l2::IntrinsicsFrom::NominalFov {
                let (h, v) = omnisurf_v4l2::NOMINAL_FOV_DEG;
                eprintln!(
                    "omnisurf: v4l2:{spec}: no camera file or fov= given; assuming {h} x {v} degrees"
                );
            }
            Ok(LiveStream::new(Box::new(source)))
        }
        #[cfg(not(feature = "v4l2"))]
        SourceSpec::V4l2(_) => Err(not_built("v4l2", "V4L2")),
        other => Err(format!("{other:?} is not a live source")),
    }
}

#[cfg_attr(all(feature = "openni2", feature = "v4l2"), allow(dead_code))]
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

#[cfg(feature = "v4l2")]
impl LiveSource for omnisurf_v4l2::V4l2Source {
    fn camera(&self) -> &CameraInfo {
        omnisurf_v4l2::V4l2Source::camera(self)
    }
    fn length(&self) -> Option<usize> {
        None
    }
    fn reopen(&mut self) -> Result<(), String> {
        omnisurf_v4l2::V4l2Source::reopen(self).map_err(|e| e.to_string())
    }
}

/// `omnisurf devices`: the live sources this build can see, and how to
/// read each; the kinds left out of the build say which feature adds them.
pub fn devices_report() -> String {
    let mut out = String::new();
    #[cfg(feature = "v4l2")]
    {
        out.push_str("V4L2 nodes:\n");
        let nodes = omnisurf_v4l2::nodes();
        if nodes.is_empty() {
            out.push_str("  none\n");
        }
        for n in nodes {
            let formats: Vec<String> = n
                .formats
                .iter()
                .map(|f| {
                    let sizes: Vec<String> =
                        f.sizes.iter().map(|(w, h)| format!("{w}x{h}")).collect();
                    format!(
                        "{} [{}]",
                        omnisurf_v4l2::fourcc_text(f.fourcc).trim(),
                        sizes.join(" ")
                    )
                })
                .collect();
            let verdict = if n.depth_capable {
                format!("depth: --source v4l2:{}", n.path)
            } else {
                "no 16-bit depth format".to_owned()
            };
            out.push_str(&format!(
                "  {} {} ({}): {verdict}\n    {}\n",
                n.path,
                n.card,
                n.driver,
                formats.join(", ")
            ));
        }
    }
    #[cfg(not(feature = "v4l2"))]
    out.push_str("V4L2: not in this build (--features v4l2)\n");
    #[cfg(feature = "openni2")]
    {
        out.push_str("OpenNI2 devices:\n");
        match omnisurf_openni2::devices() {
            Ok(devices) if devices.is_empty() => {
                out.push_str("  none (the runtime's Dummy device is openni2:Dummy)\n")
            }
            Ok(devices) => {
                for d in devices {
                    out.push_str(&format!(
                        "  {} {} ({:04x}:{:04x}): --source openni2:{}\n",
                        d.vendor, d.name, d.usb_vendor_id, d.usb_product_id, d.uri
                    ));
                }
            }
            Err(e) => out.push_str(&format!("  {e}\n")),
        }
    }
    #[cfg(not(feature = "openni2"))]
    out.push_str("OpenNI2: not in this build (--features openni2)\n");
    #[cfg(feature = "usb")]
    {
        out.push_str("USB depth cameras:\n");
        match omnisurf_usb::context().and_then(|c| omnisurf_usb::list(&c)) {
            Ok(devices) => {
                let known: Vec<_> = devices.iter().filter(|d| d.known().is_some()).collect();
                if known.is_empty() {
                    out.push_str(&format!(
                        "  none known among {} USB devices\n",
                        devices.len()
                    ));
                }
                for d in known {
                    out.push_str(&format!("  {d}\n"));
                }
            }
            Err(e) => out.push_str(&format!("  USB unavailable: {e}\n")),
        }
    }
    #[cfg(not(feature = "usb"))]
    out.push_str("USB: not in this build (--features usb)\n");
    out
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
        fn reopen(&mut self) -> Result<(), String> {
            if self.refusals > 0 {
                self.refusals -= 1;
                return Err("not back".into());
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
        assert!(matches!(stream.next(&mut buf), Next::Lost(e) if e.contains("not back")));
        // Back: the damaged frame is bad on its own, then frames again.
        assert!(matches!(stream.next(&mut buf), Next::Bad(e) if e.contains("bad frame")));
        assert_eq!(stream.reopened(), 1);
        assert!(matches!(stream.next(&mut buf), Next::Frame(i) if i.index == 1));
        assert_eq!(buf, [800; 4]);
        assert_eq!(stream.next(&mut buf), Next::End);
    }
}
