//! Inside the kernel test rig: the uinput touchscreen sink, read back
//! through the kernel.
//!
//! Creates the device as `--sink uinput:NAME --display 1024x768` would,
//! checks what its evdev node says about itself (name, `INPUT_PROP_DIRECT`,
//! axes and ranges), plays a touch sequence through the sink (two fingers in
//! two slots that start, move and end, a cancel, a slot reused) and compares
//! every event read from `/dev/input/eventN` with the sequence that the
//! multitouch protocol type B prescribes for it, written out below.

use std::process::ExitCode;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use evdev::raw_stream::RawDevice;
use evdev::{AbsoluteAxisCode as Abs, EventType, KeyCode, PropType, SynchronizationCode};
use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::wire::{Health, Heartbeat};
use omnisurf_sinks::Output;
use omnisurf_uinput::mt::{Ev, MT_TOOL_PALM};
use omnisurf_uinput::{spawn_link, UinputConfig, UinputLink};

const NAME: &str = "omnisurf vm touchscreen";
const WIDTH: u32 = 1024;
const HEIGHT: u32 = 768;

fn touch(frame: u32, id: u16, phase: Phase, u: f32, v: f32) -> Output {
    Output::Touch {
        event: TouchEvent {
            frame,
            t_us: u64::from(frame) * 33_333,
            sensor: 0,
            id,
            phase,
            u,
            v,
            x_mm: 0.0,
            y_mm: 0.0,
            height_mm: 5.0,
        },
        fingers: 0,
    }
}

/// The run: each frame's touch events, then its end (and one heartbeat,
/// which a touchscreen has nothing to say about).
fn sequence() -> Vec<Output> {
    use Phase::*;
    let frames: [&[(u16, Phase, f32, f32)]; 7] = [
        &[(1, Start, 100.0, 100.0)],
        &[(1, Move, 120.0, 110.0), (2, Start, 600.0, 400.0)],
        &[(1, Move, 140.2, 119.6), (2, Move, 620.0, 400.0)],
        &[(1, End, 140.0, 120.0), (2, Move, 640.0, 410.0)],
        &[(2, Cancel, 640.0, 410.0)],
        &[(3, Start, 10.0, 700.0)],
        &[(3, End, 10.0, 700.0)],
    ];
    let mut out = Vec::new();
    for (f, events) in (0u32..).zip(frames) {
        for &(id, phase, u, v) in events {
            out.push(touch(f, id, phase, u, v));
        }
        if f == 2 {
            out.push(Output::Heartbeat {
                t_us: 66_666,
                heartbeat: Heartbeat {
                    frame: f,
                    sensor: 0,
                    health: Health::Ok,
                    fps_centi: 3000,
                    calibration_id: 1,
                    frames_dropped: 0,
                    points_dropped: 0,
                    events_dropped: 0,
                    sink_dropped: 0,
                    touches: 2,
                    interval_ms: 100,
                },
            });
        }
        out.push(Output::FrameEnd {
            frame: f,
            t_us: u64::from(f) * 33_333,
        });
    }
    out
}

/// What a reader must see: one list per `SYN_REPORT`.
fn expected() -> Vec<Vec<Ev>> {
    let a = Ev::abs;
    let key = |v| Ev::key(KeyCode::BTN_TOUCH, v);
    vec![
        // Frame 0: finger 1 down in slot 0 (already the current slot).
        vec![
            a(Abs::ABS_MT_TRACKING_ID, 0),
            a(Abs::ABS_MT_POSITION_X, 100),
            a(Abs::ABS_MT_POSITION_Y, 100),
            key(1),
            a(Abs::ABS_X, 100),
            a(Abs::ABS_Y, 100),
        ],
        // Frame 1: finger 1 moves, finger 2 down in slot 1.
        vec![
            a(Abs::ABS_MT_POSITION_X, 120),
            a(Abs::ABS_MT_POSITION_Y, 110),
            a(Abs::ABS_MT_SLOT, 1),
            a(Abs::ABS_MT_TRACKING_ID, 1),
            a(Abs::ABS_MT_POSITION_X, 600),
            a(Abs::ABS_MT_POSITION_Y, 400),
            a(Abs::ABS_X, 120),
            a(Abs::ABS_Y, 110),
        ],
        // Frame 2: both move (finger 2 only in x); positions are rounded.
        vec![
            a(Abs::ABS_MT_SLOT, 0),
            a(Abs::ABS_MT_POSITION_X, 140),
            a(Abs::ABS_MT_POSITION_Y, 120),
            a(Abs::ABS_MT_SLOT, 1),
            a(Abs::ABS_MT_POSITION_X, 620),
            a(Abs::ABS_X, 140),
            a(Abs::ABS_Y, 120),
        ],
        // Frame 3: finger 1 up; the pointer goes over to finger 2.
        vec![
            a(Abs::ABS_MT_SLOT, 0),
            a(Abs::ABS_MT_TRACKING_ID, -1),
            a(Abs::ABS_MT_SLOT, 1),
            a(Abs::ABS_MT_POSITION_X, 640),
            a(Abs::ABS_MT_POSITION_Y, 410),
            a(Abs::ABS_X, 640),
            a(Abs::ABS_Y, 410),
        ],
        // Frame 4: finger 2 cancelled: a palm first, then lifted.
        vec![a(Abs::ABS_MT_TOOL_TYPE, MT_TOOL_PALM), key(0)],
        vec![a(Abs::ABS_MT_TRACKING_ID, -1)],
        // Frame 5: finger 3 down in the free slot 0 with a new tracking id.
        vec![
            a(Abs::ABS_MT_SLOT, 0),
            a(Abs::ABS_MT_TRACKING_ID, 2),
            a(Abs::ABS_MT_POSITION_X, 10),
            a(Abs::ABS_MT_POSITION_Y, 700),
            key(1),
            a(Abs::ABS_X, 10),
            a(Abs::ABS_Y, 700),
        ],
        // Frame 6: finger 3 up.
        vec![a(Abs::ABS_MT_TRACKING_ID, -1), key(0)],
    ]
}

fn check_device(dev: &RawDevice) -> Result<(), String> {
    if dev.name() != Some(NAME) {
        return Err(format!("device name {:?}, expected {NAME:?}", dev.name()));
    }
    if !dev.properties().contains(PropType::DIRECT) {
        return Err("the device lacks INPUT_PROP_DIRECT".into());
    }
    if !dev
        .supported_keys()
        .is_some_and(|k| k.contains(KeyCode::BTN_TOUCH))
    {
        return Err("the device lacks BTN_TOUCH".into());
    }
    let info: Vec<(Abs, i32, i32)> = dev
        .get_absinfo()
        .map_err(|e| format!("EVIOCGABS: {e}"))?
        .map(|(code, i)| (code, i.minimum(), i.maximum()))
        .collect();
    let want = [
        (Abs::ABS_X, 0, WIDTH as i32 - 1),
        (Abs::ABS_Y, 0, HEIGHT as i32 - 1),
        (Abs::ABS_MT_SLOT, 0, 9),
        (Abs::ABS_MT_POSITION_X, 0, WIDTH as i32 - 1),
        (Abs::ABS_MT_POSITION_Y, 0, HEIGHT as i32 - 1),
        (Abs::ABS_MT_TOOL_TYPE, 0, 15),
        (Abs::ABS_MT_TRACKING_ID, 0, 65535),
    ];
    let mut info_sorted = info.clone();
    info_sorted.sort_by_key(|(c, _, _)| c.0);
    if info_sorted != want {
        return Err(format!("axes {info:?}, expected {want:?}"));
    }
    Ok(())
}

fn test() -> Result<String, String> {
    let cfg = UinputConfig::from_spec(NAME, WIDTH, HEIGHT).map_err(|e| e.to_string())?;
    let mut link = UinputLink::create(&cfg).map_err(|e| e.to_string())?;
    let nodes = link.dev_nodes().map_err(|e| format!("device nodes: {e}"))?;
    let node = nodes.first().ok_or("the device has no evdev node")?.clone();
    let t0 = Instant::now();
    while !node.exists() {
        if t0.elapsed() > Duration::from_secs(5) {
            return Err(format!("{} did not appear", node.display()));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut dev = RawDevice::open(&node).map_err(|e| format!("{}: {e}", node.display()))?;
    check_device(&dev)?;

    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || loop {
        match dev.fetch_events() {
            Ok(events) => {
                for e in events {
                    if tx.send(Ok(e)).is_err() {
                        return;
                    }
                }
            }
            Err(e) => {
                let _ = tx.send(Err(e.to_string()));
                return;
            }
        }
    });

    let sink = spawn_link(&cfg, link).map_err(|e| e.to_string())?;
    for o in sequence() {
        sink.push(o);
    }
    if !sink.flush(Duration::from_secs(5)) {
        return Err("the sink did not drain".into());
    }
    let want = expected();
    let mut got: Vec<Vec<Ev>> = Vec::new();
    let mut report = Vec::new();
    let mut last_time = None;
    let deadline = Instant::now() + Duration::from_secs(5);
    // Read until the expected reports are in, then 300 ms more for extras.
    loop {
        let wait = if got.len() >= want.len() {
            Duration::from_millis(300)
        } else {
            deadline.saturating_duration_since(Instant::now())
        };
        let e = match rx.recv_timeout(wait) {
            Ok(e) => e?,
            Err(_) => break,
        };
        if last_time.is_some_and(|t| e.timestamp() < t) {
            return Err(format!("event time went back at report {}", got.len()));
        }
        last_time = Some(e.timestamp());
        match (e.event_type(), e.code()) {
            (EventType::SYNCHRONIZATION, c) if c == SynchronizationCode::SYN_REPORT.0 => {
                got.push(std::mem::take(&mut report))
            }
            (EventType::SYNCHRONIZATION, c) => {
                return Err(format!("unexpected SYN code {c} (events dropped?)"))
            }
            _ => report.push(Ev {
                kind: e.event_type().0,
                code: e.code(),
                value: e.value(),
            }),
        }
    }
    let stats = sink.close(Duration::from_secs(1));
    if stats.dropped() != 0 {
        return Err(format!("the sink dropped outputs: {stats:?}"));
    }
    if !report.is_empty() {
        return Err(format!("events after the last SYN_REPORT: {report:?}"));
    }
    let show = |r: &[Ev]| r.iter().map(Ev::to_string).collect::<Vec<_>>().join(", ");
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        if g != w {
            return Err(format!(
                "report {i}:\n  read     [{}]\n  expected [{}]",
                show(g),
                show(w)
            ));
        }
    }
    if got.len() != want.len() {
        return Err(format!(
            "{} reports read, {} expected; extra: {:?}",
            got.len(),
            want.len(),
            got.get(want.len()..)
                .map(|r| r.iter().map(|r| show(r)).collect::<Vec<_>>())
        ));
    }
    let events: usize = got.iter().map(Vec::len).sum();
    Ok(format!(
        "{} read back {} reports ({events} events) equal to protocol B's",
        node.display(),
        got.len()
    ))
}

fn main() -> ExitCode {
    match test() {
        Ok(msg) => {
            println!("vm-uinput: ok: {msg}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("vm-uinput: FAILED: {e}");
            ExitCode::FAILURE
        }
    }
}
