//! [`OpenNi2Source`]: an OpenNI2 device or `.oni` recording as a
//! [`DepthSource`].

use std::path::Path;

use omnisurf_camera::CameraInfo;
use omnisurf_core::frame::{DepthFrame, FrameError};
use omnisurf_core::io::{DepthSource, FrameInfo, SourceError};

use crate::error::OpenNi2Error;
use crate::ffi::{property, Device, Recorder, Runtime, Stream, VideoMode, Wait};
use crate::format::{self, ModeRequest, NOMINAL_FOV_RAD};

/// Reads for one frame: a device that hands out only the frame before for
/// this long has stalled.
const MAX_REPEATS: usize = 8;

/// How to open a device.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OpenOptions {
    /// Depth mode wanted; the device's current one when empty.
    pub mode: ModeRequest,
    /// The camera's intrinsics and unit from a file instead of the device's
    /// field of view (for a calibrated camera).
    pub camera: Option<CameraInfo>,
    /// A live device that gives no frame for this long is lost.
    pub timeout_ms: u16,
}

impl OpenOptions {
    /// Defaults: current mode, field of view from the device, 2 s timeout.
    pub fn new() -> Self {
        Self {
            timeout_ms: 2000,
            ..Self::default()
        }
    }
}

/// Whether the intrinsics came from the device's reported field of view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntrinsicsFrom {
    /// `ONI_STREAM_PROPERTY_HORIZONTAL_FOV` / `VERTICAL_FOV`.
    DeviceFov,
    /// The device reports none: [`NOMINAL_FOV_RAD`] was assumed.
    NominalFov,
    /// Given in [`OpenOptions::camera`].
    CameraFile,
}

// Field order matters: the stream and recorder must be dropped before the
// device they belong to.
struct Open {
    recorder: Option<Recorder>,
    stream: Stream,
    _device: Device,
}

/// Frames of an OpenNI2 depth stream.
///
/// A live device that stops delivering frames (unplugged) gives
/// `SourceError::Lost`; [`reopen`](Self::reopen) opens it again by the same
/// URI. A recording plays once, as fast as it is read, and ends with
/// `SourceError::End`. A frame whose size or buffer does not match the
/// stream's mode is dropped (`SourceError::BadFrame`) and counted.
pub struct OpenNi2Source {
    uri: String,
    options: OpenOptions,
    open: Option<Open>,
    camera: CameraInfo,
    intrinsics_from: IntrinsicsFrom,
    mode: VideoMode,
    /// Frames in a recording (`None` for a live device).
    length: Option<u32>,
    pixels: Vec<u16>,
    delivered: u32,
    bad_frames: u32,
    /// Device timestamp of the first frame since (re)opening, and the
    /// `t_us` it maps to, so that time keeps increasing across a reopen.
    time_origin: Option<(u64, u64)>,
    last_t_us: u64,
    /// Device timestamp and frame counter of the last frame read since
    /// (re)opening: the runtime hands a busy reader the same frame twice.
    last_read: Option<(u64, i32)>,
    repeats: u32,
}

impl OpenNi2Source {
    /// Opens `uri`: a device URI from [`devices`](crate::devices), `Dummy`
    /// (the runtime's test device), or the path of an `.oni` recording.
    pub fn open(uri: &str, options: OpenOptions) -> Result<Self, OpenNi2Error> {
        let (open, mode, length) = open_stream(uri, &options)?;
        let (camera, intrinsics_from) = camera_of(uri, &options, &open.stream, mode)?;
        Ok(Self {
            uri: uri.to_owned(),
            options,
            open: Some(open),
            camera,
            intrinsics_from,
            mode,
            length,
            pixels: Vec::new(),
            delivered: 0,
            bad_frames: 0,
            time_origin: None,
            last_t_us: 0,
            last_read: None,
            repeats: 0,
        })
    }

    /// Opens the device again after it was lost, with the same options.
    /// Frame indices and times carry on from where they were.
    pub fn reopen(&mut self) -> Result<(), OpenNi2Error> {
        self.open = None;
        let (open, mode, length) = open_stream(&self.uri, &self.options)?;
        self.open = Some(open);
        self.mode = mode;
        self.length = length;
        self.time_origin = None;
        self.last_read = None;
        Ok(())
    }

    /// How long a live device may go without a frame before it is lost.
    pub fn set_timeout_ms(&mut self, timeout_ms: u16) {
        self.options.timeout_ms = timeout_ms;
    }

    /// Whether the device is open (not lost).
    pub fn is_open(&self) -> bool {
        self.open.is_some()
    }

    /// The URI it was opened with.
    pub fn uri(&self) -> &str {
        &self.uri
    }

    /// Intrinsics and depth unit of the stream.
    pub fn camera(&self) -> &CameraInfo {
        &self.camera
    }

    /// Where the intrinsics came from.
    pub fn intrinsics_from(&self) -> IntrinsicsFrom {
        self.intrinsics_from
    }

    /// The stream's video mode.
    pub fn mode(&self) -> VideoMode {
        self.mode
    }

    /// Frames in the recording, `None` for a live device.
    pub fn len(&self) -> Option<u32> {
        self.length
    }

    /// Whether this is a recording without frames.
    pub fn is_empty(&self) -> bool {
        self.length == Some(0)
    }

    /// Damaged frames dropped so far.
    pub fn bad_frames(&self) -> u32 {
        self.bad_frames
    }

    /// Frames the runtime handed out again, skipped so far (on a busy
    /// machine it does: the pipeline must not see one frame twice).
    pub fn repeats(&self) -> u32 {
        self.repeats
    }

    /// Starts recording the stream to an `.oni` file with OpenNI2's own
    /// recorder; it is finished by [`stop_recording`](Self::stop_recording),
    /// a reopen, or dropping the source.
    pub fn start_recording(&mut self, path: &Path) -> Result<(), OpenNi2Error> {
        let open = self
            .open
            .as_mut()
            .ok_or_else(|| OpenNi2Error::NotOpen(self.uri.clone()))?;
        open.recorder = None;
        open.recorder = Some(open.stream.record(path)?);
        // OpenNI2's recorder starts on its own thread and drops frames that
        // arrive before it has: give it that moment, so that a recording
        // played into it (frames made as they are read) loses none.
        std::thread::sleep(std::time::Duration::from_millis(100));
        Ok(())
    }

    /// Finishes the recording started by [`start_recording`](Self::start_recording).
    pub fn stop_recording(&mut self) {
        if let Some(open) = self.open.as_mut() {
            open.recorder = None;
        }
    }

    fn read(&mut self) -> Result<FrameInfo, SourceError> {
        if self.length.is_some_and(|n| self.delivered >= n) {
            return Err(SourceError::End);
        }
        let Some(open) = self.open.as_ref() else {
            return Err(if self.length.is_some() {
                SourceError::End
            } else {
                SourceError::Lost
            });
        };
        // A frame handed out again is skipped; one handed out over and over
        // is a stalled device.
        let mut read = None;
        for _ in 0..MAX_REPEATS {
            let ready = open.stream.wait(i32::from(self.options.timeout_ms));
            if !matches!(ready, Ok(Wait::Ready)) {
                break;
            }
            let Ok((header, copied)) = open.stream.read_into(&mut self.pixels) else {
                self.open = None;
                return Err(SourceError::Lost);
            };
            if self.last_read == Some((header.timestamp, header.frame_index)) {
                self.repeats = self.repeats.saturating_add(1);
                continue;
            }
            self.last_read = Some((header.timestamp, header.frame_index));
            read = Some((header, copied));
            break;
        }
        let Some((header, copied)) = read else {
            // A recording that stalls has ended early; a device that stalls is gone.
            self.open = None;
            return Err(if self.length.is_some() {
                SourceError::End
            } else {
                SourceError::Lost
            });
        };
        let (w, h) = (self.mode.resolution_x, self.mode.resolution_y);
        let expected = usize::try_from(w).unwrap_or(0) * usize::try_from(h).unwrap_or(0);
        let damage = if header.width != w || header.height != h {
            Some(FrameError::WrongSize)
        } else if copied < expected || header.data_size < expected * 2 {
            Some(FrameError::TooShort)
        } else {
            None
        };
        if let Some(e) = damage {
            self.bad_frames = self.bad_frames.saturating_add(1);
            return Err(SourceError::BadFrame(e));
        }
        let (device_origin, t_origin) = *self
            .time_origin
            .get_or_insert((header.timestamp, self.next_t_us()));
        let t_us = t_origin.saturating_add(header.timestamp.saturating_sub(device_origin));
        let info = FrameInfo {
            index: self.delivered,
            t_us,
        };
        self.delivered = self.delivered.saturating_add(1);
        self.last_t_us = t_us;
        Ok(info)
    }

    /// Time of a first frame after (re)opening: one frame period after the
    /// last one delivered.
    fn next_t_us(&self) -> u64 {
        if self.delivered == 0 {
            return 0;
        }
        let fps = u64::try_from(self.mode.fps).unwrap_or(30).max(1);
        self.last_t_us.saturating_add(1_000_000 / fps)
    }
}

impl DepthSource for OpenNi2Source {
    fn next_frame(&mut self) -> Result<(DepthFrame<'_>, FrameInfo), SourceError> {
        let info = self.read()?;
        let frame = self
            .camera
            .frame(&self.pixels)
            .map_err(SourceError::BadFrame)?;
        Ok((frame, info))
    }
}

impl std::fmt::Debug for OpenNi2Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpenNi2Source")
            .field("uri", &self.uri)
            .field("open", &self.open.is_some())
            .field("mode", &self.mode)
            .field("camera", &self.camera)
            .field("delivered", &self.delivered)
            .field("bad_frames", &self.bad_frames)
            .field("repeats", &self.repeats)
            .finish_non_exhaustive()
    }
}

fn is_recording(uri: &str) -> bool {
    Path::new(uri)
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("oni"))
}

/// Opens the device and its depth stream in the wanted mode, and starts it.
fn open_stream(
    uri: &str,
    options: &OpenOptions,
) -> Result<(Open, VideoMode, Option<u32>), OpenNi2Error> {
    let runtime = Runtime::get()?;
    let device = runtime.open_device(uri)?;
    let modes = device
        .depth_modes()
        .ok_or_else(|| OpenNi2Error::NoDepthSensor(uri.to_owned()))?;
    let recording = is_recording(uri);
    if recording {
        // Manual playback: a frame each time one is read, no repeat (speed 0
        // drops frames; see notes/test-rigs.md).
        device.set_float(property::PLAYBACK_SPEED, -1.0)?;
        device.set_int(property::PLAYBACK_REPEAT_ENABLED, 0)?;
    }
    let mut stream = device.create_depth_stream()?;
    if !options.mode.is_any() {
        let mode = options
            .mode
            .pick(&modes)
            .ok_or_else(|| OpenNi2Error::NoSuchMode {
                uri: uri.to_owned(),
                wanted: options.mode.to_string(),
                available: format::describe(&modes),
            })?;
        stream.set_video_mode(mode)?;
    }
    let mode = stream.video_mode()?;
    if format::depth_unit_mm(mode.pixel_format).is_none() {
        return Err(OpenNi2Error::UnsupportedFormat {
            uri: uri.to_owned(),
            format: mode.pixel_format,
        });
    }
    let length = if recording {
        let n = stream.int_property(property::NUMBER_OF_FRAMES).unwrap_or(0);
        Some(u32::try_from(n).unwrap_or(0))
    } else {
        None
    };
    stream.start()?;
    Ok((
        Open {
            recorder: None,
            stream,
            _device: device,
        },
        mode,
        length,
    ))
}

/// The camera of a stream: from the options' camera file, else from the
/// stream's field of view (or the nominal one when it reports none).
fn camera_of(
    uri: &str,
    options: &OpenOptions,
    stream: &Stream,
    mode: VideoMode,
) -> Result<(CameraInfo, IntrinsicsFrom), OpenNi2Error> {
    let unit = format::depth_unit_mm(mode.pixel_format).unwrap_or(1.0);
    let size = (
        u16::try_from(mode.resolution_x).unwrap_or(0),
        u16::try_from(mode.resolution_y).unwrap_or(0),
    );
    if let Some(camera) = &options.camera {
        let i = &camera.intrinsics;
        if (i.width, i.height) != size {
            return Err(OpenNi2Error::NoSuchMode {
                uri: uri.to_owned(),
                wanted: format!("{}x{} (the camera file's size)", i.width, i.height),
                available: format::describe(&[mode]),
            });
        }
        return Ok((camera.clone(), IntrinsicsFrom::CameraFile));
    }
    let fov = stream
        .float_property(property::HORIZONTAL_FOV)
        .zip(stream.float_property(property::VERTICAL_FOV))
        .filter(|&(h, v)| format::intrinsics_from_fov(size.0, size.1, h, v).is_some());
    let (from, (h, v)) = match fov {
        Some(fov) => (IntrinsicsFrom::DeviceFov, fov),
        None => (IntrinsicsFrom::NominalFov, NOMINAL_FOV_RAD),
    };
    let intrinsics = format::intrinsics_from_fov(size.0, size.1, h, v).ok_or_else(|| {
        OpenNi2Error::NoSuchMode {
            uri: uri.to_owned(),
            wanted: "a non-empty image".into(),
            available: format::describe(&[mode]),
        }
    })?;
    Ok((
        CameraInfo {
            intrinsics,
            depth_unit_mm: unit,
            name: Some(format!("openni2:{uri}")),
        },
        from,
    ))
}
