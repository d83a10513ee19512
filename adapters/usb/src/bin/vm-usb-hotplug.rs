//! Inside the kernel test rig, with QEMU's xHCI controller and an emulated
//! USB keyboard: enumeration on a context of our own finds the devices,
//! and plugging and unplugging a second keyboard through QEMU's monitor
//! (`device_add` / `device_del`, asked for on the console) gives an
//! arrival and a departure from the watcher. Run by tests/vm/run.sh with
//! `--module xhci_pci --qemu -device --qemu qemu-xhci,id=xhci
//! --qemu -device --qemu usb-kbd,bus=xhci.0`.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use omnisurf_usb::{context, list, UsbDevice, UsbEvent, WatchMode, Watcher};

/// QEMU's emulated HID devices: vendor 0x0627, product 0x0001.
const QEMU_HID: (u16, u16) = (0x0627, 0x0001);
/// Linux's root hubs: vendor 0x1d6b.
const LINUX_FOUNDATION: u16 = 0x1d6b;

fn main() -> ExitCode {
    match check() {
        Ok(()) => {
            println!("vm-usb-hotplug: all checks passed");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("vm-usb-hotplug: FAILED: {e}");
            ExitCode::FAILURE
        }
    }
}

fn is_hid(d: &UsbDevice) -> bool {
    (d.vendor_id, d.product_id) == QEMU_HID
}

/// Waits for an event matching `want`, printing the others.
fn wait_for(
    watcher: &Watcher,
    what: &str,
    want: impl Fn(&UsbEvent) -> bool,
) -> Result<UsbEvent, String> {
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline {
        if let Some(event) = watcher.next(Duration::from_millis(200)) {
            println!("event {event:?}");
            if want(&event) {
                return Ok(event);
            }
        }
    }
    Err(format!("no {what} within 20 s"))
}

fn check() -> Result<(), String> {
    let ctx = context().map_err(|e| format!("libusb context: {e}"))?;
    // The kernel enumerates the bus asynchronously after the module loads.
    let deadline = Instant::now() + Duration::from_secs(10);
    let devices = loop {
        let devices = list(&ctx).map_err(|e| format!("listing: {e}"))?;
        if devices.iter().any(is_hid) || Instant::now() > deadline {
            break devices;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    for d in &devices {
        println!("found {d}");
    }
    let hubs = devices
        .iter()
        .filter(|d| d.vendor_id == LINUX_FOUNDATION)
        .count();
    if hubs < 2 {
        return Err(format!("expected the xHCI's two root hubs, found {hubs}"));
    }
    if devices.iter().filter(|d| is_hid(d)).count() != 1 {
        return Err("expected exactly one emulated keyboard at boot".into());
    }
    if devices.iter().any(|d| d.known().is_some()) {
        return Err("an emulated device was taken for a depth camera".into());
    }

    let watcher =
        Watcher::start(Duration::from_millis(250)).map_err(|e| format!("watcher: {e}"))?;
    println!("watching with {:?}", watcher.mode());
    if watcher.mode() != WatchMode::Hotplug {
        return Err("libusb offers no hot-plug here; expected netlink hot-plug".into());
    }
    plug_and_unplug(&ctx, &watcher, "hotplugged")?;
    drop(watcher);
    // The fallback for where libusb has no hot-plug: polling the bus.
    let polling = Watcher::start_with(WatchMode::Polling(Duration::from_millis(250)))
        .map_err(|e| format!("polling watcher: {e}"))?;
    plug_and_unplug(&ctx, &polling, "polled")
}

/// Plugs a second keyboard (QEMU id `id`) and unplugs it, checking the
/// watcher's events and the listings in between.
fn plug_and_unplug(ctx: &rusb::Context, watcher: &Watcher, id: &str) -> Result<(), String> {
    // Let the watcher's thread start before plugging.
    std::thread::sleep(Duration::from_millis(500));
    println!("OMNISURF-VM-MONITOR device_add usb-kbd,bus=xhci.0,id={id}");
    let arrived = wait_for(
        watcher,
        "arrival",
        |e| matches!(e, UsbEvent::Arrived(d) if is_hid(d)),
    )?;
    let UsbEvent::Arrived(plugged) = arrived else {
        return Err("not an arrival".into());
    };
    let now = list(ctx).map_err(|e| format!("listing: {e}"))?;
    if !now.contains(&plugged) || now.iter().filter(|d| is_hid(d)).count() != 2 {
        return Err(format!("the plugged keyboard {plugged} is not listed"));
    }
    println!("OMNISURF-VM-MONITOR device_del {id}");
    wait_for(watcher, "departure", |e| *e == UsbEvent::Left(plugged))?;
    let after = list(ctx).map_err(|e| format!("listing: {e}"))?;
    if after.contains(&plugged) {
        return Err(format!("{plugged} is still listed after device_del"));
    }
    println!("{id}: {plugged} arrived and left");
    Ok(())
}
