//! The part of OpenNI2's C API (`OniCAPI.h`, OpenNI 2.2) that omnisurf
//! uses, loaded from `libOpenNI2.so.0` at run time so that a build of
//! omnisurf never needs OpenNI2 and a machine without it gets a message
//! saying what to install.
//!
//! This is the only module with `unsafe`: every call into the runtime goes
//! through a safe method of [`Runtime`] that checks its arguments and
//! turns the status into a `Result`.
#![allow(unsafe_code)]

use std::ffi::{c_char, c_float, c_int, c_void, CStr, CString};
use std::sync::OnceLock;

use crate::error::OpenNi2Error;

/// `ONI_API_VERSION` of OpenNI 2.2: major * 1000 + minor.
const API_VERSION: c_int = 2002;
/// `ONI_MAX_STR`.
const MAX_STR: usize = 256;

/// `ONI_STATUS_OK`.
pub const STATUS_OK: c_int = 0;
/// `ONI_STATUS_TIME_OUT`.
pub const STATUS_TIME_OUT: c_int = 102;
/// `ONI_SENSOR_DEPTH`.
pub const SENSOR_DEPTH: c_int = 3;

/// `ONI_STREAM_PROPERTY_*` and `ONI_DEVICE_PROPERTY_*` ids (`OniCProperties.h`).
pub mod property {
    use std::ffi::c_int;
    /// float, radians.
    pub const HORIZONTAL_FOV: c_int = 1;
    /// float, radians.
    pub const VERTICAL_FOV: c_int = 2;
    /// `OniVideoMode`.
    pub const VIDEO_MODE: c_int = 3;
    /// int: frames in a recording.
    pub const NUMBER_OF_FRAMES: c_int = 8;
    /// float: 1.0 real time, -1 as fast as frames are read.
    pub const PLAYBACK_SPEED: c_int = 100;
    /// OniBool.
    pub const PLAYBACK_REPEAT_ENABLED: c_int = 101;
}

/// `OniVideoMode`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct VideoMode {
    /// `OniPixelFormat`.
    pub pixel_format: c_int,
    /// Width.
    pub resolution_x: c_int,
    /// Height.
    pub resolution_y: c_int,
    /// Frames per second.
    pub fps: c_int,
}

#[repr(C)]
struct SensorInfo {
    sensor_type: c_int,
    num_supported_video_modes: c_int,
    supported_video_modes: *const VideoMode,
}

#[repr(C)]
struct DeviceInfoRaw {
    uri: [c_char; MAX_STR],
    vendor: [c_char; MAX_STR],
    name: [c_char; MAX_STR],
    usb_vendor_id: u16,
    usb_product_id: u16,
}

/// `OniFrame`.
#[repr(C)]
struct FrameRaw {
    data_size: c_int,
    data: *mut c_void,
    sensor_type: c_int,
    timestamp: u64,
    frame_index: c_int,
    width: c_int,
    height: c_int,
    video_mode: VideoMode,
    cropping_enabled: c_int,
    crop_origin_x: c_int,
    crop_origin_y: c_int,
    stride: c_int,
}

/// An OpenNI2 device as the runtime lists it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceInfo {
    /// What `Device::open` takes.
    pub uri: String,
    /// Maker.
    pub vendor: String,
    /// Model.
    pub name: String,
    /// USB vendor id (0 when not on USB).
    pub usb_vendor_id: u16,
    /// USB product id.
    pub usb_product_id: u16,
}

/// One frame's header, as the runtime filled it in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameHeader {
    /// Bytes of pixel data.
    pub data_size: usize,
    /// Device time, µs.
    pub timestamp: u64,
    /// The driver's frame counter.
    pub frame_index: i32,
    /// Width of the (possibly cropped) image.
    pub width: i32,
    /// Height.
    pub height: i32,
    /// Bytes per row.
    pub stride: i32,
    /// The stream's mode when the frame was taken.
    pub video_mode: VideoMode,
}

type DeviceHandle = *mut c_void;
type StreamHandle = *mut c_void;
type RecorderHandle = *mut c_void;

/// The entry points, resolved once.
struct Api {
    initialize: unsafe extern "C" fn(c_int) -> c_int,
    get_extended_error: unsafe extern "C" fn() -> *const c_char,
    get_device_list: unsafe extern "C" fn(*mut *mut DeviceInfoRaw, *mut c_int) -> c_int,
    release_device_list: unsafe extern "C" fn(*mut DeviceInfoRaw) -> c_int,
    device_open: unsafe extern "C" fn(*const c_char, *mut DeviceHandle) -> c_int,
    device_close: unsafe extern "C" fn(DeviceHandle) -> c_int,
    device_get_sensor_info: unsafe extern "C" fn(DeviceHandle, c_int) -> *const SensorInfo,
    device_create_stream: unsafe extern "C" fn(DeviceHandle, c_int, *mut StreamHandle) -> c_int,
    device_set_property: unsafe extern "C" fn(DeviceHandle, c_int, *const c_void, c_int) -> c_int,
    stream_destroy: unsafe extern "C" fn(StreamHandle),
    stream_start: unsafe extern "C" fn(StreamHandle) -> c_int,
    stream_stop: unsafe extern "C" fn(StreamHandle),
    stream_read_frame: unsafe extern "C" fn(StreamHandle, *mut *mut FrameRaw) -> c_int,
    stream_get_property:
        unsafe extern "C" fn(StreamHandle, c_int, *mut c_void, *mut c_int) -> c_int,
    stream_set_property: unsafe extern "C" fn(StreamHandle, c_int, *const c_void, c_int) -> c_int,
    wait_for_any_stream: unsafe extern "C" fn(*mut StreamHandle, c_int, *mut c_int, c_int) -> c_int,
    frame_release: unsafe extern "C" fn(*mut FrameRaw),
    create_recorder: unsafe extern "C" fn(*const c_char, *mut RecorderHandle) -> c_int,
    recorder_attach_stream: unsafe extern "C" fn(RecorderHandle, StreamHandle, c_int) -> c_int,
    recorder_start: unsafe extern "C" fn(RecorderHandle) -> c_int,
    recorder_stop: unsafe extern "C" fn(RecorderHandle),
    recorder_destroy: unsafe extern "C" fn(*mut RecorderHandle) -> c_int,
}

/// The loaded and initialised OpenNI2 runtime, shared by the whole process
/// (OpenNI2 keeps one context per process).
pub struct Runtime {
    api: Api,
    // Keeps the library mapped for as long as `api` may be called: forever.
    _library: libloading::Library,
}

/// Where the runtime is looked for: `OMNISURF_OPENNI2_LIB` if set, else the
/// soname Debian's `libopenni2-0` installs.
pub const DEFAULT_LIBRARY: &str = "libOpenNI2.so.0";

static RUNTIME: OnceLock<Result<Runtime, OpenNi2Error>> = OnceLock::new();

impl Runtime {
    /// The process's runtime, loaded and initialised on first use.
    pub fn get() -> Result<&'static Runtime, OpenNi2Error> {
        RUNTIME
            .get_or_init(|| {
                let path = std::env::var("OMNISURF_OPENNI2_LIB")
                    .unwrap_or_else(|_| DEFAULT_LIBRARY.to_owned());
                Self::load(&path)
            })
            .as_ref()
            .map_err(Clone::clone)
    }

    fn load(path: &str) -> Result<Self, OpenNi2Error> {
        let missing = |e: libloading::Error| OpenNi2Error::RuntimeMissing {
            library: path.to_owned(),
            reason: e.to_string(),
        };
        // SAFETY: loading OpenNI2 runs its static initialisers, which only
        // set up its own globals.
        let library = unsafe { libloading::Library::new(path) }.map_err(missing)?;
        macro_rules! sym {
            ($name:literal) => {
                // SAFETY: the symbol is declared with the signature of
                // OniCAPI.h (OpenNI 2.2) in `Api`; the pointer is copied out
                // and only used while `library` stays loaded.
                *unsafe { library.get(concat!($name, "\0").as_bytes()) }.map_err(missing)?
            };
        }
        let api = Api {
            initialize: sym!("oniInitialize"),
            get_extended_error: sym!("oniGetExtendedError"),
            get_device_list: sym!("oniGetDeviceList"),
            release_device_list: sym!("oniReleaseDeviceList"),
            device_open: sym!("oniDeviceOpen"),
            device_close: sym!("oniDeviceClose"),
            device_get_sensor_info: sym!("oniDeviceGetSensorInfo"),
            device_create_stream: sym!("oniDeviceCreateStream"),
            device_set_property: sym!("oniDeviceSetProperty"),
            stream_destroy: sym!("oniStreamDestroy"),
            stream_start: sym!("oniStreamStart"),
            stream_stop: sym!("oniStreamStop"),
            stream_read_frame: sym!("oniStreamReadFrame"),
            stream_get_property: sym!("oniStreamGetProperty"),
            stream_set_property: sym!("oniStreamSetProperty"),
            wait_for_any_stream: sym!("oniWaitForAnyStream"),
            frame_release: sym!("oniFrameRelease"),
            create_recorder: sym!("oniCreateRecorder"),
            recorder_attach_stream: sym!("oniRecorderAttachStream"),
            recorder_start: sym!("oniRecorderStart"),
            recorder_stop: sym!("oniRecorderStop"),
            recorder_destroy: sym!("oniRecorderDestroy"),
        };
        let runtime = Self {
            api,
            _library: library,
        };
        // SAFETY: plain call with an integer argument.
        let status = unsafe { (runtime.api.initialize)(API_VERSION) };
        runtime.check(status, "oniInitialize")?;
        Ok(runtime)
    }

    /// The runtime's description of its last error.
    fn last_error(&self) -> String {
        // SAFETY: returns a pointer to a NUL-terminated string owned by the
        // runtime (or null), valid until the next call on this thread.
        let p = unsafe { (self.api.get_extended_error)() };
        if p.is_null() {
            return String::new();
        }
        // SAFETY: non-null and NUL-terminated, see above.
        let s = unsafe { CStr::from_ptr(p) };
        s.to_string_lossy().trim().to_owned()
    }

    fn check(&self, status: c_int, call: &'static str) -> Result<(), OpenNi2Error> {
        if status == STATUS_OK {
            Ok(())
        } else {
            Err(OpenNi2Error::Call {
                call,
                status,
                message: self.last_error(),
            })
        }
    }

    /// Every device the runtime's drivers find (files and "Dummy" are not listed).
    pub fn devices(&self) -> Result<Vec<DeviceInfo>, OpenNi2Error> {
        let mut list: *mut DeviceInfoRaw = std::ptr::null_mut();
        let mut count: c_int = 0;
        // SAFETY: both out-pointers point to live locals.
        let status = unsafe { (self.api.get_device_list)(&mut list, &mut count) };
        self.check(status, "oniGetDeviceList")?;
        let count = usize::try_from(count).unwrap_or(0);
        let devices = if list.is_null() || count == 0 {
            Vec::new()
        } else {
            // SAFETY: the runtime returned an array of `count` entries, valid
            // until it is released below.
            let raw = unsafe { std::slice::from_raw_parts(list, count) };
            raw.iter().map(DeviceInfo::from_raw).collect()
        };
        if !list.is_null() {
            // SAFETY: the list came from oniGetDeviceList and is released once.
            unsafe { (self.api.release_device_list)(list) };
        }
        Ok(devices)
    }

    /// Opens a device by URI (a driver's URI, "Dummy", or an `.oni` path).
    pub fn open_device(&'static self, uri: &str) -> Result<Device, OpenNi2Error> {
        let c_uri = CString::new(uri).map_err(|_| OpenNi2Error::BadUri(uri.to_owned()))?;
        let mut handle: DeviceHandle = std::ptr::null_mut();
        // SAFETY: `c_uri` is NUL-terminated and outlives the call; `handle` is a live local.
        let status = unsafe { (self.api.device_open)(c_uri.as_ptr(), &mut handle) };
        self.check(status, "oniDeviceOpen")?;
        Ok(Device {
            runtime: self,
            handle,
        })
    }
}

impl DeviceInfo {
    fn from_raw(raw: &DeviceInfoRaw) -> Self {
        Self {
            uri: c_string(&raw.uri),
            vendor: c_string(&raw.vendor),
            name: c_string(&raw.name),
            usb_vendor_id: raw.usb_vendor_id,
            usb_product_id: raw.usb_product_id,
        }
    }
}

/// A fixed-size C string field, up to its first NUL.
fn c_string(field: &[c_char]) -> String {
    let bytes: Vec<u8> = field
        .iter()
        .take_while(|&&c| c != 0)
        .map(|&c| c as u8)
        .collect();
    String::from_utf8_lossy(&bytes).into_owned()
}

/// An open device; closed on drop.
pub struct Device {
    runtime: &'static Runtime,
    handle: DeviceHandle,
}

impl Device {
    /// The depth sensor's video modes, or `None` when it has no depth sensor.
    pub fn depth_modes(&self) -> Option<Vec<VideoMode>> {
        // SAFETY: `handle` is an open device.
        let info = unsafe { (self.runtime.api.device_get_sensor_info)(self.handle, SENSOR_DEPTH) };
        if info.is_null() {
            return None;
        }
        // SAFETY: non-null sensor info owned by the device, valid while it is open.
        let info = unsafe { &*info };
        let n = usize::try_from(info.num_supported_video_modes).unwrap_or(0);
        if n == 0 || info.supported_video_modes.is_null() {
            return Some(Vec::new());
        }
        // SAFETY: the runtime's array of `n` modes, valid while the device is open.
        let modes = unsafe { std::slice::from_raw_parts(info.supported_video_modes, n) };
        Some(modes.to_vec())
    }

    /// Sets a float device property (playback speed).
    pub fn set_float(&self, property: c_int, value: f32) -> Result<(), OpenNi2Error> {
        let v: c_float = value;
        // SAFETY: `v` is a live float of the size passed.
        let status = unsafe {
            (self.runtime.api.device_set_property)(
                self.handle,
                property,
                (&v as *const c_float).cast(),
                size_of::<c_float>() as c_int,
            )
        };
        self.runtime.check(status, "oniDeviceSetProperty")
    }

    /// Sets an int/bool device property (playback repeat).
    pub fn set_int(&self, property: c_int, value: i32) -> Result<(), OpenNi2Error> {
        let v: c_int = value;
        // SAFETY: `v` is a live int of the size passed.
        let status = unsafe {
            (self.runtime.api.device_set_property)(
                self.handle,
                property,
                (&v as *const c_int).cast(),
                size_of::<c_int>() as c_int,
            )
        };
        self.runtime.check(status, "oniDeviceSetProperty")
    }

    /// Creates the depth stream (not started).
    pub fn create_depth_stream(&self) -> Result<Stream, OpenNi2Error> {
        let mut handle: StreamHandle = std::ptr::null_mut();
        // SAFETY: `self.handle` is an open device; `handle` is a live local.
        let status = unsafe {
            (self.runtime.api.device_create_stream)(self.handle, SENSOR_DEPTH, &mut handle)
        };
        self.runtime.check(status, "oniDeviceCreateStream")?;
        Ok(Stream {
            runtime: self.runtime,
            handle,
            started: false,
        })
    }
}

// SAFETY (the three impls below): OpenNI2's C API may be called from any
// thread (it reads frames on its drivers' threads and its own examples
// read them in listener callbacks); a device, stream or recorder handle has
// no thread affinity. Each wrapper owns its handle alone and is used
// through `&mut`/ownership by one thread at a time, which is all `Send`
// promises; none of them is `Sync`.
unsafe impl Send for Device {}
unsafe impl Send for Stream {}
unsafe impl Send for Recorder {}

impl Drop for Device {
    fn drop(&mut self) {
        // SAFETY: the handle is open and closed exactly once; its streams are
        // fields declared after it in the owner and already dropped (see `source`).
        unsafe { (self.runtime.api.device_close)(self.handle) };
    }
}

/// A depth stream; stopped and destroyed on drop. Must be dropped before
/// the [`Device`] it came from.
pub struct Stream {
    runtime: &'static Runtime,
    handle: StreamHandle,
    started: bool,
}

/// What waiting for a frame gave.
pub enum Wait {
    /// A frame is ready to read.
    Ready,
    /// None came within the timeout.
    TimedOut,
}

impl Stream {
    /// Starts streaming.
    pub fn start(&mut self) -> Result<(), OpenNi2Error> {
        // SAFETY: `handle` is a live stream.
        let status = unsafe { (self.runtime.api.stream_start)(self.handle) };
        self.runtime.check(status, "oniStreamStart")?;
        self.started = true;
        Ok(())
    }

    /// The stream's current video mode.
    pub fn video_mode(&self) -> Result<VideoMode, OpenNi2Error> {
        let mut mode = VideoMode::default();
        self.get(property::VIDEO_MODE, &mut mode)?;
        Ok(mode)
    }

    /// Asks for another video mode (before starting).
    pub fn set_video_mode(&self, mode: VideoMode) -> Result<(), OpenNi2Error> {
        // SAFETY: `mode` is a live OniVideoMode of the size passed.
        let status = unsafe {
            (self.runtime.api.stream_set_property)(
                self.handle,
                property::VIDEO_MODE,
                (&mode as *const VideoMode).cast(),
                size_of::<VideoMode>() as c_int,
            )
        };
        self.runtime
            .check(status, "oniStreamSetProperty(video mode)")
    }

    /// A float property, or `None` when the stream does not answer it.
    pub fn float_property(&self, property: c_int) -> Option<f32> {
        let mut v: c_float = 0.0;
        self.get(property, &mut v).ok().map(|()| v)
    }

    /// An int property, or `None` when the stream does not answer it.
    pub fn int_property(&self, property: c_int) -> Option<i32> {
        let mut v: c_int = 0;
        self.get(property, &mut v).ok().map(|()| v)
    }

    fn get<T: Copy>(&self, property: c_int, out: &mut T) -> Result<(), OpenNi2Error> {
        let mut size = size_of::<T>() as c_int;
        // SAFETY: `out` is a live value of `size` bytes; every property read
        // here is a plain C value of exactly that size (OniCProperties.h).
        let status = unsafe {
            (self.runtime.api.stream_get_property)(
                self.handle,
                property,
                (out as *mut T).cast(),
                &mut size,
            )
        };
        self.runtime.check(status, "oniStreamGetProperty")?;
        if usize::try_from(size).ok() != Some(size_of::<T>()) {
            return Err(OpenNi2Error::Call {
                call: "oniStreamGetProperty",
                status: STATUS_OK,
                message: format!("property {property} has {size} bytes"),
            });
        }
        Ok(())
    }

    /// Waits up to `timeout_ms` for a frame.
    pub fn wait(&self, timeout_ms: i32) -> Result<Wait, OpenNi2Error> {
        let mut streams = [self.handle];
        let mut ready: c_int = -1;
        // SAFETY: an array of one live stream, and a live out-index.
        let status = unsafe {
            (self.runtime.api.wait_for_any_stream)(streams.as_mut_ptr(), 1, &mut ready, timeout_ms)
        };
        match status {
            STATUS_TIME_OUT => Ok(Wait::TimedOut),
            s => self
                .runtime
                .check(s, "oniWaitForAnyStream")
                .map(|()| Wait::Ready),
        }
    }

    /// Reads the next frame and copies its rows of 16-bit pixels into `out`
    /// (row-major, no padding, `width * height` pixels of the frame's own
    /// size); a frame whose buffer is shorter than its header says is
    /// copied as far as it goes, and the header tells the caller.
    pub fn read_into(&self, out: &mut Vec<u16>) -> Result<(FrameHeader, usize), OpenNi2Error> {
        let mut frame: *mut FrameRaw = std::ptr::null_mut();
        // SAFETY: `handle` is a started stream; `frame` is a live out-pointer.
        let status = unsafe { (self.runtime.api.stream_read_frame)(self.handle, &mut frame) };
        self.runtime.check(status, "oniStreamReadFrame")?;
        if frame.is_null() {
            return Err(OpenNi2Error::Call {
                call: "oniStreamReadFrame",
                status,
                message: "no frame".into(),
            });
        }
        // SAFETY: a frame the runtime handed out, valid until released below.
        let raw = unsafe { &*frame };
        let header = FrameHeader {
            data_size: usize::try_from(raw.data_size).unwrap_or(0),
            timestamp: raw.timestamp,
            frame_index: raw.frame_index,
            width: raw.width,
            height: raw.height,
            stride: raw.stride,
            video_mode: raw.video_mode,
        };
        let bytes: &[u8] = if raw.data.is_null() {
            &[]
        } else {
            // SAFETY: the frame's buffer holds `data_size` bytes while the frame lives.
            unsafe { std::slice::from_raw_parts(raw.data.cast::<u8>(), header.data_size) }
        };
        let copied = copy_rows(bytes, &header, out);
        // SAFETY: released exactly once, and `bytes` is not used after this.
        unsafe { (self.runtime.api.frame_release)(frame) };
        Ok((header, copied))
    }

    /// Records this stream to `path` through OpenNI2's own recorder, from
    /// the next frame read on.
    pub fn record(&self, path: &std::path::Path) -> Result<Recorder, OpenNi2Error> {
        let shown = path.display().to_string();
        let c_path = CString::new(shown.clone()).map_err(|_| OpenNi2Error::BadUri(shown))?;
        let mut handle: RecorderHandle = std::ptr::null_mut();
        // SAFETY: `c_path` is NUL-terminated and outlives the call; `handle` is a live local.
        let status = unsafe { (self.runtime.api.create_recorder)(c_path.as_ptr(), &mut handle) };
        self.runtime.check(status, "oniCreateRecorder")?;
        let recorder = Recorder {
            runtime: self.runtime,
            handle,
        };
        // SAFETY: both handles are live; lossless (no JPEG) recording.
        let status =
            unsafe { (self.runtime.api.recorder_attach_stream)(recorder.handle, self.handle, 0) };
        self.runtime.check(status, "oniRecorderAttachStream")?;
        // SAFETY: a live recorder with an attached stream.
        let status = unsafe { (self.runtime.api.recorder_start)(recorder.handle) };
        self.runtime.check(status, "oniRecorderStart")?;
        Ok(recorder)
    }
}

/// Copies the 16-bit rows of a frame buffer (rows `stride` bytes apart) into
/// `out`; returns how many pixels came from the buffer (short when the
/// buffer is).
fn copy_rows(bytes: &[u8], header: &FrameHeader, out: &mut Vec<u16>) -> usize {
    let width = usize::try_from(header.width).unwrap_or(0);
    let height = usize::try_from(header.height).unwrap_or(0);
    let stride = usize::try_from(header.stride)
        .ok()
        .filter(|&s| s >= width * 2)
        .unwrap_or(width * 2);
    out.clear();
    out.reserve(width * height);
    for row in bytes.chunks(stride.max(1)).take(height) {
        out.extend(row.chunks_exact(2).take(width).map(|p| {
            u16::from_le_bytes([
                p.first().copied().unwrap_or(0),
                p.get(1).copied().unwrap_or(0),
            ])
        }));
    }
    out.len()
}

impl Drop for Stream {
    fn drop(&mut self) {
        // SAFETY: the handle is live and destroyed exactly once, after being stopped.
        unsafe {
            if self.started {
                (self.runtime.api.stream_stop)(self.handle);
            }
            (self.runtime.api.stream_destroy)(self.handle);
        }
    }
}

/// A running OpenNI2 recorder; the file is finished when it is dropped.
pub struct Recorder {
    runtime: &'static Runtime,
    handle: RecorderHandle,
}

impl Drop for Recorder {
    fn drop(&mut self) {
        // SAFETY: the recorder is live and destroyed exactly once; destroy
        // waits for its writer thread, so the file is complete afterwards.
        unsafe {
            (self.runtime.api.recorder_stop)(self.handle);
            (self.runtime.api.recorder_destroy)(&mut self.handle);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_runtime_says_what_to_install() {
        let err = Runtime::load("/nonexistent/libOpenNI2.so.0").err();
        let text = err.map(|e| e.to_string()).unwrap_or_default();
        assert!(text.contains("apt-get install libopenni2-0"), "{text}");
        assert!(text.contains("/nonexistent/libOpenNI2.so.0"), "{text}");
    }

    #[test]
    fn rows_are_copied_without_padding_and_short_buffers_show() {
        let header = FrameHeader {
            data_size: 12,
            timestamp: 0,
            frame_index: 1,
            width: 2,
            height: 2,
            stride: 6,
            video_mode: VideoMode::default(),
        };
        let bytes = [1, 0, 2, 0, 0xff, 0xff, 3, 0, 4, 1, 0xff, 0xff];
        let mut out = Vec::new();
        assert_eq!(copy_rows(&bytes, &header, &mut out), 4);
        assert_eq!(out, [1, 2, 3, 0x104]);
        assert_eq!(
            copy_rows(bytes.get(..8).unwrap_or(&[]), &header, &mut out),
            3
        );
    }
}
