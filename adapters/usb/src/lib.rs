//! Depth cameras on USB: which known camera each device is and which
//! omnisurf source reads it ([`known`]), enumeration and hot-plug events
//! ([`devices`]), and the Kinect v1's tilt motor, LED and accelerometer
//! ([`kinect`]).
#![deny(clippy::indexing_slicing)] // no index that could panic: get() and checked lengths

pub mod devices;
pub mod kinect;
pub mod known;

pub use devices::{context, list, UsbDevice, UsbEvent, WatchMode, Watcher};
pub use known::{identify, KnownDevice, Reader, KNOWN};
