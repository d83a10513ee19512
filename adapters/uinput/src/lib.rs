//! omnisurf touches as a Linux touchscreen, so the surface drives ordinary
//! desktop applications: a uinput device with `INPUT_PROP_DIRECT`, the
//! multitouch protocol type B (slots, tracking ids, `ABS_MT_POSITION_X/Y`
//! in display pixels) and `BTN_TOUCH` with `ABS_X/ABS_Y` for single-touch
//! programs, one `SYN_REPORT` per camera frame (see [`mt`]).
//!
//! Sink spec (the part of `--sink` after `uinput`): empty or `:NAME`, the
//! device's name (default [`DEFAULT_NAME`]). The display size comes from
//! the command line (`--display WxH`). Needs `/dev/uinput` (the `uinput`
//! module) and write access to it. The device is made through the `evdev`
//! crate's uinput support; this crate has no `unsafe`.
#![forbid(unsafe_code)]
#![deny(clippy::indexing_slicing)] // no index that could panic: get() and checked lengths

pub mod mt;

use std::io;
use std::path::PathBuf;

use evdev::uinput::VirtualDevice;
use evdev::{
    AbsInfo, AbsoluteAxisCode as Abs, AttributeSet, BusType, InputEvent, InputId, KeyCode,
    PropType, UinputAbsSetup,
};
use omnisurf_sinks::{Context, Delivery, Link, Output, Sink, DEFAULT_CAPACITY};

use crate::mt::{Ev, MtState, MAX_TRACKING_ID, MT_TOOL_MAX};

/// The device name when the spec gives none.
pub const DEFAULT_NAME: &str = "omnisurf touchscreen";
/// Contacts the device has (`ABS_MT_SLOT` 0..=9).
pub const DEFAULT_SLOTS: u16 = 10;
/// The kernel's limit on a uinput device name, with its terminating NUL.
const MAX_NAME_BYTES: usize = 79;

/// A touchscreen sink's configuration.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UinputConfig {
    /// Device name, as `evtest` and desktop settings show it.
    pub name: String,
    /// Display width, pixels (`ABS_MT_POSITION_X` is 0..width-1).
    pub width: u32,
    /// Display height, pixels.
    pub height: u32,
    /// Contacts (slots).
    pub slots: u16,
    /// Queue capacity.
    pub capacity: usize,
}

impl UinputConfig {
    /// Parses the part of `--sink uinput[:NAME]` after `uinput:` (empty for
    /// the default name) for a display of `width` × `height` pixels.
    pub fn from_spec(name: &str, width: u32, height: u32) -> Result<Self, UinputSpecError> {
        let name = if name.is_empty() { DEFAULT_NAME } else { name };
        if name.len() >= MAX_NAME_BYTES || name.contains('\0') {
            return Err(UinputSpecError::Name(name.to_owned()));
        }
        if width == 0 || height == 0 || i32::try_from(width.max(height)).is_err() {
            return Err(UinputSpecError::DisplaySize { width, height });
        }
        Ok(Self {
            name: name.to_owned(),
            width,
            height,
            slots: DEFAULT_SLOTS,
            capacity: DEFAULT_CAPACITY,
        })
    }
}

/// A `--sink uinput[:NAME]` the kernel would refuse.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum UinputSpecError {
    /// The name is too long for the kernel, or has a NUL in it.
    Name(String),
    /// The display size is zero, or too big for the axes' `i32`.
    DisplaySize {
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
    },
}

impl std::fmt::Display for UinputSpecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Name(name) => write!(
                f,
                "uinput:{name}: a device name is at most {} bytes, without NUL",
                MAX_NAME_BYTES - 1
            ),
            Self::DisplaySize { width, height } => {
                write!(f, "uinput: display size {width}x{height} is not a screen")
            }
        }
    }
}

impl std::error::Error for UinputSpecError {}

/// The uinput touchscreen link.
pub struct UinputLink {
    device: VirtualDevice,
    state: MtState,
}

fn axis(code: Abs, max: u32) -> UinputAbsSetup {
    let max = i32::try_from(max).unwrap_or(i32::MAX);
    UinputAbsSetup::new(code, AbsInfo::new(0, 0, max, 0, 0, 0))
}

impl UinputLink {
    /// Creates the device.
    pub fn create(cfg: &UinputConfig) -> io::Result<Self> {
        let why = |e: io::Error| {
            io::Error::new(
                e.kind(),
                format!("creating a touchscreen through /dev/uinput: {e} (is the uinput module loaded, and may we write to it?)"),
            )
        };
        let mut props = AttributeSet::<PropType>::new();
        props.insert(PropType::DIRECT);
        let mut keys = AttributeSet::<KeyCode>::new();
        keys.insert(KeyCode::BTN_TOUCH);
        let (w, h) = (cfg.width.saturating_sub(1), cfg.height.saturating_sub(1));
        let slots = cfg.slots.max(1);
        let device = VirtualDevice::builder()
            .map_err(why)?
            .name(&cfg.name)
            .input_id(InputId::new(BusType::BUS_VIRTUAL, 0, 0, 1))
            .with_properties(&props)
            .and_then(|b| b.with_keys(&keys))
            .and_then(|b| b.with_absolute_axis(&axis(Abs::ABS_X, w)))
            .and_then(|b| b.with_absolute_axis(&axis(Abs::ABS_Y, h)))
            .and_then(|b| b.with_absolute_axis(&axis(Abs::ABS_MT_SLOT, u32::from(slots) - 1)))
            .and_then(|b| {
                b.with_absolute_axis(&axis(Abs::ABS_MT_TRACKING_ID, MAX_TRACKING_ID as u32))
            })
            .and_then(|b| b.with_absolute_axis(&axis(Abs::ABS_MT_POSITION_X, w)))
            .and_then(|b| b.with_absolute_axis(&axis(Abs::ABS_MT_POSITION_Y, h)))
            .and_then(|b| b.with_absolute_axis(&axis(Abs::ABS_MT_TOOL_TYPE, MT_TOOL_MAX as u32)))
            .and_then(|b| b.build())
            .map_err(why)?;
        Ok(Self {
            device,
            state: MtState::new(cfg.width, cfg.height, slots),
        })
    }

    /// The device's evdev nodes (`/dev/input/eventN`).
    pub fn dev_nodes(&mut self) -> io::Result<Vec<PathBuf>> {
        self.device.enumerate_dev_nodes_blocking()?.collect()
    }

    fn write(&mut self, report: &[Ev]) -> io::Result<()> {
        let events: Vec<InputEvent> = report
            .iter()
            .map(|e| InputEvent::new(e.kind, e.code, e.value))
            .collect();
        self.device.emit(&events)
    }
}

impl Link for UinputLink {
    fn deliver(&mut self, out: &Output, _ctx: &Context) -> Delivery {
        let (accepted, reports) = self.state.handle(out);
        let mut written = false;
        for r in &reports {
            if self.write(r).is_err() {
                return Delivery::Lost;
            }
            written = true;
        }
        match accepted {
            Some(true) => Delivery::Sent,
            Some(false) => Delivery::Lost,
            None if written => Delivery::Sent,
            None => Delivery::Ignored,
        }
    }
}

/// Creates the device and starts its sink.
pub fn spawn(cfg: UinputConfig) -> io::Result<Sink> {
    let link = UinputLink::create(&cfg)?;
    spawn_link(&cfg, link)
}

/// Starts a sink for a link made with [`UinputLink::create`] (so the caller
/// can learn its device node first).
pub fn spawn_link(cfg: &UinputConfig, link: UinputLink) -> io::Result<Sink> {
    Sink::spawn(&format!("uinput:{}", cfg.name), link, cfg.capacity)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_or_say_why_not() {
        let c = UinputConfig::from_spec("", 1920, 1080);
        assert_eq!(c.as_ref().map(|c| c.name.as_str()), Ok(DEFAULT_NAME));
        assert_eq!(
            UinputConfig::from_spec("table", 800, 600).map(|c| (c.name, c.width, c.slots)),
            Ok(("table".to_owned(), 800, DEFAULT_SLOTS))
        );
        let long = "x".repeat(79);
        assert!(UinputConfig::from_spec(&long, 800, 600)
            .is_err_and(|e| e.to_string().contains("at most 78 bytes")));
        assert!(UinputConfig::from_spec("a", 0, 600).is_err());
    }
}
