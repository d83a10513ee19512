//! USB enumeration and hot-plug, on a context of our own
//! (`rusb::Context::new()`; the global context can panic when libusb
//! cannot start).

use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use rusb::UsbContext;

use crate::known::{identify, KnownDevice};

/// A device on the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct UsbDevice {
    /// Bus number.
    pub bus: u8,
    /// Address on the bus.
    pub address: u8,
    /// Vendor id.
    pub vendor_id: u16,
    /// Product id.
    pub product_id: u16,
}

impl UsbDevice {
    fn of(device: &rusb::Device<rusb::Context>) -> Option<Self> {
        let d = device.device_descriptor().ok()?;
        Some(Self {
            bus: device.bus_number(),
            address: device.address(),
            vendor_id: d.vendor_id(),
            product_id: d.product_id(),
        })
    }

    /// The known camera it is, if any.
    pub fn known(&self) -> Option<&'static KnownDevice> {
        identify(self.vendor_id, self.product_id)
    }
}

impl std::fmt::Display for UsbDevice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "bus {:03} device {:03} {:04x}:{:04x}",
            self.bus, self.address, self.vendor_id, self.product_id
        )?;
        match self.known() {
            Some(k) => write!(f, " {}: {}", k.name, k.reader.advice()),
            None => Ok(()),
        }
    }
}

/// A context of our own, or libusb's reason for not giving one.
pub fn context() -> Result<rusb::Context, rusb::Error> {
    rusb::Context::new()
}

/// Every device on every bus, in bus and address order.
pub fn list(context: &rusb::Context) -> Result<Vec<UsbDevice>, rusb::Error> {
    let mut devices: Vec<UsbDevice> = context
        .devices()?
        .iter()
        .filter_map(|d| UsbDevice::of(&d))
        .collect();
    devices.sort();
    Ok(devices)
}

/// A device arriving or leaving.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UsbEvent {
    /// Plugged in.
    Arrived(UsbDevice),
    /// Unplugged.
    Left(UsbDevice),
}

/// How a [`Watcher`] learns of changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WatchMode {
    /// libusb's hot-plug notifications.
    Hotplug,
    /// Listing the bus every interval and comparing.
    Polling(Duration),
}

/// Watches the bus on a thread of its own and sends [`UsbEvent`]s.
pub struct Watcher {
    events: Receiver<UsbEvent>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    mode: WatchMode,
}

struct Forward(Sender<UsbEvent>);

impl rusb::Hotplug<rusb::Context> for Forward {
    fn device_arrived(&mut self, device: rusb::Device<rusb::Context>) {
        if let Some(d) = UsbDevice::of(&device) {
            let _ = self.0.send(UsbEvent::Arrived(d));
        }
    }
    fn device_left(&mut self, device: rusb::Device<rusb::Context>) {
        if let Some(d) = UsbDevice::of(&device) {
            let _ = self.0.send(UsbEvent::Left(d));
        }
    }
}

impl Watcher {
    /// Starts watching: with hot-plug notifications where libusb has them,
    /// else by polling every `poll_interval`. Devices present now are not
    /// reported; [`list`] gives them.
    pub fn start(poll_interval: Duration) -> Result<Self, rusb::Error> {
        let mode = if rusb::has_hotplug() {
            WatchMode::Hotplug
        } else {
            WatchMode::Polling(poll_interval)
        };
        Self::start_with(mode)
    }

    /// Starts watching in the given mode.
    pub fn start_with(mode: WatchMode) -> Result<Self, rusb::Error> {
        let (tx, rx) = mpsc::channel();
        let stop = Arc::new(AtomicBool::new(false));
        let context = context()?;
        let thread = match mode {
            WatchMode::Hotplug => {
                let registration = rusb::HotplugBuilder::new()
                    .enumerate(false)
                    .register(&context, Box::new(Forward(tx)))?;
                let stop = Arc::clone(&stop);
                std::thread::spawn(move || {
                    let _registration = registration;
                    while !stop.load(Ordering::Relaxed) {
                        if context
                            .handle_events(Some(Duration::from_millis(100)))
                            .is_err()
                        {
                            std::thread::sleep(Duration::from_millis(100));
                        }
                    }
                })
            }
            WatchMode::Polling(interval) => {
                let stop = Arc::clone(&stop);
                let mut before: BTreeSet<UsbDevice> = list(&context)?.into_iter().collect();
                std::thread::spawn(move || {
                    while !stop.load(Ordering::Relaxed) {
                        std::thread::sleep(interval);
                        let Ok(now) = list(&context) else { continue };
                        let now: BTreeSet<UsbDevice> = now.into_iter().collect();
                        for event in diff(&before, &now) {
                            if tx.send(event).is_err() {
                                return;
                            }
                        }
                        before = now;
                    }
                })
            }
        };
        Ok(Self {
            events: rx,
            stop,
            thread: Some(thread),
            mode,
        })
    }

    /// How it watches.
    pub fn mode(&self) -> WatchMode {
        self.mode
    }

    /// The next event, waiting up to `timeout`.
    pub fn next(&self, timeout: Duration) -> Option<UsbEvent> {
        self.events.recv_timeout(timeout).ok()
    }
}

impl Drop for Watcher {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// What changed between two listings: arrivals, then departures.
pub fn diff(before: &BTreeSet<UsbDevice>, now: &BTreeSet<UsbDevice>) -> Vec<UsbEvent> {
    now.difference(before)
        .map(|d| UsbEvent::Arrived(*d))
        .chain(before.difference(now).map(|d| UsbEvent::Left(*d)))
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn dev(address: u8, product_id: u16) -> UsbDevice {
        UsbDevice {
            bus: 1,
            address,
            vendor_id: 0x045e,
            product_id,
        }
    }

    #[test]
    fn polling_diff_reports_arrivals_and_departures() {
        let before: BTreeSet<_> = [dev(1, 0x02ae), dev(2, 0x02b0)].into();
        let now: BTreeSet<_> = [dev(2, 0x02b0), dev(3, 0x02ad)].into();
        assert_eq!(
            diff(&before, &now),
            [
                UsbEvent::Arrived(dev(3, 0x02ad)),
                UsbEvent::Left(dev(1, 0x02ae))
            ]
        );
        assert!(diff(&now, &now).is_empty());
    }

    #[test]
    fn devices_say_which_source_reads_them() {
        let kinect = dev(4, 0x02ae).to_string();
        assert!(
            kinect.contains("Kinect v1") && kinect.contains("openni2"),
            "{kinect}"
        );
        assert_eq!(dev(5, 0x1234).to_string(), "bus 001 device 005 045e:1234");
    }

    #[test]
    fn a_context_of_our_own_lists_without_panicking() {
        // This machine's kernel has no USB: the list is empty, or libusb
        // says why it could not start; either way no panic.
        if let Ok(c) = context() {
            assert!(list(&c).is_ok());
        }
    }
}
