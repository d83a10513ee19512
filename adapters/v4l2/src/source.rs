//! [`V4l2Source`]: a V4L2 node streaming 16-bit depth through memory-mapped
//! buffers, as a [`DepthSource`].

use std::io;
use std::time::Duration;

use omnisurf_camera::CameraInfo;
use omnisurf_core::camera::Intrinsics;
use omnisurf_core::frame::{DepthFrame, FrameError};
use omnisurf_core::io::{DepthSource, FrameInfo, SourceError};
use v4l::buffer::{Flags, Type};
use v4l::io::mmap::Stream;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;
use v4l::{Device, Format, FourCC};

use crate::spec::{DepthFormat, V4l2Options};

/// Field of view assumed when neither a camera file nor `fov=` is given
/// (degrees): a RealSense D4xx's depth stream, 87 x 58.
pub const NOMINAL_FOV_DEG: (f32, f32) = (87.0, 58.0);

/// Where the intrinsics came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntrinsicsFrom {
    /// A camera file.
    CameraFile,
    /// `fov=` on the command line.
    GivenFov,
    /// Neither: [`NOMINAL_FOV_DEG`] was assumed.
    NominalFov,
}

/// Why a node could not be opened.
#[derive(Debug)]
pub struct V4l2Error {
    /// The node.
    pub device: String,
    /// What went wrong.
    pub message: String,
}

impl std::fmt::Display for V4l2Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "v4l2 {}: {}", self.device, self.message)
    }
}

impl std::error::Error for V4l2Error {}

/// The node's negotiated stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Negotiated {
    /// The depth layout chosen.
    pub format: DepthFormat,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Bytes per row, as the driver lays them out.
    pub stride: u32,
    /// Frames per second (0 when the driver does not say).
    pub fps: u32,
}

struct Open {
    // Dropped before the device: unmaps and stops streaming.
    stream: Stream<'static>,
    _device: Device,
}

/// Frames of a V4L2 depth camera.
///
/// Frames carry the driver's sequence number (gaps show frames the driver
/// dropped) and capture timestamp. A node that fails or gives no frame
/// within the timeout is lost (`SourceError::Lost`); [`reopen`](Self::reopen)
/// opens it again with the same options. A buffer shorter than the image,
/// or flagged by the driver as damaged, is dropped as `BadFrame`.
pub struct V4l2Source {
    options: V4l2Options,
    open: Option<Open>,
    negotiated: Negotiated,
    camera: CameraInfo,
    intrinsics_from: IntrinsicsFrom,
    pixels: Vec<u16>,
    bad_frames: u32,
    /// First sequence number and timestamp (µs) since (re)opening, and the
    /// index and `t_us` they map to.
    origin: Option<(u32, u64, u32, u64)>,
    last: Option<FrameInfo>,
}

impl V4l2Source {
    /// Opens the node, negotiates the format and starts streaming.
    pub fn open(options: V4l2Options) -> Result<Self, V4l2Error> {
        let (open, negotiated) = open_node(&options)?;
        let (camera, intrinsics_from) = camera_for(&options, &negotiated)?;
        Ok(Self {
            options,
            open: Some(open),
            negotiated,
            camera,
            intrinsics_from,
            pixels: Vec::new(),
            bad_frames: 0,
            origin: None,
            last: None,
        })
    }

    /// Opens the node again (after it was lost); indices and time carry on.
    pub fn reopen(&mut self) -> Result<(), V4l2Error> {
        self.open = None;
        let (open, negotiated) = open_node(&self.options)?;
        if (negotiated.width, negotiated.height) != (self.negotiated.width, self.negotiated.height)
        {
            return Err(self.error(format!(
                "came back as {}x{}, was {}x{}",
                negotiated.width, negotiated.height, self.negotiated.width, self.negotiated.height
            )));
        }
        self.open = Some(open);
        self.negotiated = negotiated;
        self.origin = None;
        Ok(())
    }

    /// The stream as negotiated.
    pub fn negotiated(&self) -> Negotiated {
        self.negotiated
    }

    /// Intrinsics and depth unit.
    pub fn camera(&self) -> &CameraInfo {
        &self.camera
    }

    /// Where the intrinsics came from.
    pub fn intrinsics_from(&self) -> IntrinsicsFrom {
        self.intrinsics_from
    }

    /// Damaged frames dropped so far.
    pub fn bad_frames(&self) -> u32 {
        self.bad_frames
    }

    /// Index and time of the last frame given out.
    pub fn last_info(&self) -> Option<FrameInfo> {
        self.last
    }

    fn error(&self, message: String) -> V4l2Error {
        V4l2Error {
            device: self.options.device.display().to_string(),
            message,
        }
    }

    fn read(&mut self) -> Result<FrameInfo, SourceError> {
        let Some(open) = self.open.as_mut() else {
            return Err(SourceError::Lost);
        };
        let (bytes, meta) = match open.stream.next() {
            Ok(next) => next,
            Err(_) => {
                // ENODEV (unplugged), EIO, or no frame in time: gone.
                self.open = None;
                return Err(SourceError::Lost);
            }
        };
        let n = self.negotiated;
        let used = usize::try_from(meta.bytesused)
            .unwrap_or(0)
            .min(bytes.len());
        // A buffer the driver flags as damaged counts as short: its data is not whole.
        let damaged = meta.flags.contains(Flags::ERROR);
        let unpacked = bytes
            .get(..used)
            .filter(|_| !damaged)
            .ok_or(FrameError::TooShort)
            .and_then(|b| unpack_rows(b, n.width, n.height, n.stride, &mut self.pixels));
        if let Err(e) = unpacked {
            self.bad_frames = self.bad_frames.saturating_add(1);
            return Err(SourceError::BadFrame(e));
        }
        let t = timestamp_us(meta.timestamp.sec, meta.timestamp.usec);
        let (seq0, t0, index0, t_us0) = *self.origin.get_or_insert_with(|| {
            let (index, t_us) = match self.last {
                None => (0, 0),
                Some(last) => {
                    let period = 1_000_000 / u64::from(n.fps.max(1));
                    (
                        last.index.saturating_add(1),
                        last.t_us.saturating_add(period),
                    )
                }
            };
            (meta.sequence, t, index, t_us)
        });
        let info = FrameInfo {
            index: index0.saturating_add(meta.sequence.wrapping_sub(seq0)),
            t_us: t_us0.saturating_add(t.saturating_sub(t0)),
        };
        self.last = Some(info);
        Ok(info)
    }
}

impl DepthSource for V4l2Source {
    fn next_frame(&mut self) -> Result<(DepthFrame<'_>, FrameInfo), SourceError> {
        let info = self.read()?;
        let frame = self
            .camera
            .frame(&self.pixels)
            .map_err(SourceError::BadFrame)?;
        Ok((frame, info))
    }
}

impl std::fmt::Debug for V4l2Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("V4l2Source")
            .field("device", &self.options.device)
            .field("open", &self.open.is_some())
            .field("negotiated", &self.negotiated)
            .field("bad_frames", &self.bad_frames)
            .finish_non_exhaustive()
    }
}

fn timestamp_us(sec: i64, usec: i64) -> u64 {
    u64::try_from(sec)
        .unwrap_or(0)
        .saturating_mul(1_000_000)
        .saturating_add(u64::try_from(usec).unwrap_or(0))
}

/// Unpacks little-endian 16-bit rows `stride` bytes apart into `out`
/// (`width * height` pixels, no padding); a buffer too short for the
/// image is `TooShort`, a stride narrower than a row `StrideTooSmall`.
pub fn unpack_rows(
    bytes: &[u8],
    width: u32,
    height: u32,
    stride: u32,
    out: &mut Vec<u16>,
) -> Result<(), FrameError> {
    let (w, h, stride) = (width as usize, height as usize, stride as usize);
    if w == 0 || h == 0 {
        return Err(FrameError::Empty);
    }
    if stride < w * 2 {
        return Err(FrameError::StrideTooSmall);
    }
    if bytes.len() < stride * (h - 1) + w * 2 {
        return Err(FrameError::TooShort);
    }
    out.clear();
    for row in bytes.chunks(stride).take(h) {
        out.extend(row.chunks_exact(2).take(w).map(|p| {
            u16::from_le_bytes([
                p.first().copied().unwrap_or(0),
                p.get(1).copied().unwrap_or(0),
            ])
        }));
    }
    Ok(())
}

fn io_error(options: &V4l2Options, what: &'static str) -> impl Fn(io::Error) -> V4l2Error {
    let device = options.device.display().to_string();
    move |e| V4l2Error {
        device: device.clone(),
        message: format!("{what}: {e}"),
    }
}

/// Opens the node and sets format, size and rate; starts a stream of
/// `options.buffers` memory-mapped buffers.
fn open_node(options: &V4l2Options) -> Result<(Open, Negotiated), V4l2Error> {
    let fail = |message: String| V4l2Error {
        device: options.device.display().to_string(),
        message,
    };
    let device = Device::with_path(&options.device).map_err(io_error(options, "open"))?;
    let offered: Vec<[u8; 4]> = device
        .enum_formats()
        .map_err(io_error(options, "listing formats"))?
        .iter()
        .map(|d| d.fourcc.repr)
        .collect();
    let format = match options.format {
        Some(f) if offered.contains(&f.fourcc()) => f,
        Some(f) => {
            return Err(fail(format!(
                "does not offer {}; it offers {}",
                fourcc_text(f.fourcc()),
                formats_text(&offered)
            )))
        }
        None => [DepthFormat::Z16, DepthFormat::Y16]
            .into_iter()
            .find(|f| offered.contains(&f.fourcc()))
            .ok_or_else(|| {
                fail(format!(
                    "offers no 16-bit depth format (Z16 or Y16); it offers {}",
                    formats_text(&offered)
                ))
            })?,
    };
    let current = device
        .format()
        .map_err(io_error(options, "reading the format"))?;
    let (width, height) = options.size.unwrap_or((current.width, current.height));
    let wanted = Format::new(width, height, FourCC::new(&format.fourcc()));
    let got = device
        .set_format(&wanted)
        .map_err(io_error(options, "setting the format"))?;
    if got.fourcc.repr != format.fourcc() || (got.width, got.height) != (width, height) {
        return Err(fail(format!(
            "asked for {} {width}x{height}, the driver gave {} {}x{}",
            fourcc_text(format.fourcc()),
            fourcc_text(got.fourcc.repr),
            got.width,
            got.height
        )));
    }
    if let Some(fps) = options.fps {
        device
            .set_params(&v4l::video::capture::Parameters::with_fps(fps))
            .map_err(io_error(options, "setting the frame rate"))?;
    }
    let fps = device
        .params()
        .ok()
        .map(|p| p.interval)
        .filter(|i| i.numerator > 0)
        .map_or(0, |i| i.denominator / i.numerator);
    if let Some(want) = options.fps.filter(|&f| f != fps) {
        return Err(fail(format!("asked for {want} fps, the driver gave {fps}")));
    }
    let mut stream = Stream::with_buffers(&device, Type::VideoCapture, options.buffers)
        .map_err(io_error(options, "mapping buffers"))?;
    stream.set_timeout(Duration::from_millis(u64::from(options.timeout_ms)));
    let negotiated = Negotiated {
        format,
        width: got.width,
        height: got.height,
        stride: got.stride.max(got.width * 2),
        fps,
    };
    Ok((
        Open {
            stream,
            _device: device,
        },
        negotiated,
    ))
}

fn camera_for(
    options: &V4l2Options,
    n: &Negotiated,
) -> Result<(CameraInfo, IntrinsicsFrom), V4l2Error> {
    let fail = |message: String| V4l2Error {
        device: options.device.display().to_string(),
        message,
    };
    let size = (
        u16::try_from(n.width).unwrap_or(0),
        u16::try_from(n.height).unwrap_or(0),
    );
    if let Some(camera) = &options.camera {
        let i = &camera.intrinsics;
        if (i.width, i.height) != size {
            return Err(fail(format!(
                "the camera file is for {}x{}, the stream is {}x{}",
                i.width, i.height, n.width, n.height
            )));
        }
        let mut camera = camera.clone();
        if let Some(unit) = options.depth_unit_mm {
            camera.depth_unit_mm = unit;
        }
        return Ok((camera, IntrinsicsFrom::CameraFile));
    }
    let (from, (h, v)) = match options.fov_deg {
        Some(fov) => (IntrinsicsFrom::GivenFov, fov),
        None => (IntrinsicsFrom::NominalFov, NOMINAL_FOV_DEG),
    };
    let intrinsics =
        Intrinsics::from_fov(size.0, size.1, h.to_radians(), v.to_radians()).map_err(|e| {
            fail(format!(
                "intrinsics from a {h} x {v} degree field of view: {e}"
            ))
        })?;
    Ok((
        CameraInfo {
            intrinsics,
            depth_unit_mm: options.depth_unit_mm.unwrap_or(1.0),
            name: Some(format!("v4l2:{}", options.device.display())),
        },
        from,
    ))
}

/// A four-character code as text, e.g. `Y16 `.
pub fn fourcc_text(code: [u8; 4]) -> String {
    String::from_utf8_lossy(&code).into_owned()
}

fn formats_text(codes: &[[u8; 4]]) -> String {
    if codes.is_empty() {
        return "no capture formats".into();
    }
    codes
        .iter()
        .map(|c| fourcc_text(*c).trim().to_owned())
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn rows_unpack_little_endian_and_short_buffers_are_refused() {
        // 2x2 pixels, rows padded to 6 bytes.
        let bytes = [0x34, 0x12, 1, 0, 0xee, 0xee, 2, 0, 0xff, 0xff];
        let mut out = Vec::new();
        unpack_rows(&bytes, 2, 2, 6, &mut out).unwrap();
        assert_eq!(out, [0x1234, 1, 2, 0xffff]);
        assert_eq!(
            unpack_rows(&bytes[..9], 2, 2, 6, &mut out),
            Err(FrameError::TooShort)
        );
        assert_eq!(
            unpack_rows(&bytes, 2, 2, 3, &mut out),
            Err(FrameError::StrideTooSmall)
        );
        assert_eq!(
            unpack_rows(&bytes, 0, 2, 6, &mut out),
            Err(FrameError::Empty)
        );
    }

    #[test]
    fn timestamps_are_microseconds() {
        assert_eq!(timestamp_us(2, 500), 2_000_500);
        assert_eq!(timestamp_us(-1, 5), 5);
    }

    #[test]
    fn a_node_that_does_not_exist_is_named() {
        let err = V4l2Source::open(V4l2Options::new("/dev/nonexistent-video")).unwrap_err();
        assert!(err.to_string().contains("/dev/nonexistent-video"), "{err}");
    }
}
