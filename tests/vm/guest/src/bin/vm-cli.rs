//! Inside the kernel test rig: the `omnisurf` program itself (built static
//! with the `socketcan` feature, copied to /data/bin) run as a user would,
//!
//! ```text
//! omnisurf run --source replay:REC --calib CALIB --display 1024x768 \
//!     --sink can:socketcan:vcan1 --sink uinput:omnisurf cli --sink jsonl:FILE
//! ```
//!
//! A raw CAN socket on `vcan1` and a reader of the touchscreen's evdev node
//! (opened as soon as the device appears, before the recording's first
//! touch) must agree with the JSONL events of the same run: every touch
//! event as an `OmniTouch` frame in order with its id, phase, fingers and
//! position, a last heartbeat saying the source ended, and on the screen one
//! tracking id per touch, one lift per end or cancel, positions on the
//! display and no finger left down.

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use evdev::raw_stream::RawDevice;
use evdev::{AbsoluteAxisCode as Abs, EventType, InputEvent, KeyCode};
use omnisurf_core::event::Phase;
use omnisurf_core::wire::can::{CanConfig, CanFrame, CanId, CanMessage};
use omnisurf_core::wire::Health;
use socketcan::{CanSocket, EmbeddedFrame, Id, Socket};

const IFACE: &str = "vcan1";
const NAME: &str = "omnisurf cli";
const PROGRAM: &str = "/data/bin/omnisurf";
const EVENTS: &str = "/tmp/cli-events.jsonl";
const STDERR: &str = "/tmp/cli-stderr.txt";
const WIDTH: i32 = 1024;
const HEIGHT: i32 = 768;

/// A touch event as the JSONL sink wrote it.
#[derive(Debug)]
struct Line {
    id: u16,
    phase: Phase,
    u: f32,
    v: f32,
    fingers: u16,
}

fn sh(args: &[&str]) -> Result<(), String> {
    let st = Command::new(args.first().copied().unwrap_or("true"))
        .args(args.get(1..).unwrap_or(&[]))
        .status()
        .map_err(|e| format!("{}: {e}", args.join(" ")))?;
    st.success()
        .then_some(())
        .ok_or_else(|| format!("`{}` failed: {st}", args.join(" ")))
}

fn read_can(sock: &CanSocket, stop: &AtomicBool) -> Result<Vec<CanFrame>, String> {
    let mut got = Vec::new();
    let mut quiet = Instant::now();
    loop {
        match sock.read_frame() {
            Ok(f) => {
                let id = match f.id() {
                    Id::Standard(s) => CanId::Standard(s.as_raw()),
                    Id::Extended(e) => CanId::Extended(e.as_raw()),
                };
                let mut data = [0u8; 8];
                for (d, s) in data.iter_mut().zip(f.data()) {
                    *d = *s;
                }
                got.push(CanFrame { id, data });
                quiet = Instant::now();
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                if stop.load(Ordering::SeqCst) && quiet.elapsed() > Duration::from_millis(300) {
                    return Ok(got);
                }
            }
            Err(e) => return Err(format!("reading {IFACE}: {e}")),
        }
    }
}

/// The evdev node of the input device called `name`, once it exists: its
/// sysfs entry appears a moment before devtmpfs makes the node.
fn find_device(name: &str) -> Option<PathBuf> {
    let dir = std::fs::read_dir("/sys/class/input").ok()?;
    dir.flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("event"))
        .find(|e| {
            std::fs::read_to_string(e.path().join("device/name"))
                .is_ok_and(|n| n.trim_end() == name)
        })
        .map(|e| Path::new("/dev/input").join(e.file_name()))
        .filter(|node| node.exists())
}

fn jsonl_touches() -> Result<Vec<Line>, String> {
    let file = std::fs::File::open(EVENTS).map_err(|e| format!("{EVENTS}: {e}"))?;
    let mut out = Vec::new();
    for line in std::io::BufReader::new(file).lines() {
        let line = line.map_err(|e| format!("{EVENTS}: {e}"))?;
        let j: serde_json::Value =
            serde_json::from_str(&line).map_err(|e| format!("{EVENTS}: {e}: {line}"))?;
        if j["kind"] != "touch" {
            continue;
        }
        let phase = [Phase::Start, Phase::Move, Phase::End, Phase::Cancel]
            .into_iter()
            .find(|p| j["phase"] == p.as_str())
            .ok_or_else(|| format!("{EVENTS}: bad phase in {line}"))?;
        let num = |k: &str| {
            j[k].as_f64()
                .ok_or_else(|| format!("{EVENTS}: no {k} in {line}"))
        };
        out.push(Line {
            id: num("id")? as u16,
            phase,
            u: num("u")? as f32,
            v: num("v")? as f32,
            fingers: num("fingers")? as u16,
        });
    }
    Ok(out)
}

fn check_can(frames: &[CanFrame], lines: &[Line]) -> Result<usize, String> {
    let cfg = CanConfig::default();
    let mut touches = Vec::new();
    let mut last_health = None;
    for f in frames {
        match CanMessage::parse(&cfg, f).map_err(|e| format!("{IFACE}: {f:?}: {e}"))? {
            (CanMessage::Touch(t), _) => touches.push(t),
            (CanMessage::Heartbeat(h), _) => last_health = Some(h.health),
            _ => {}
        }
    }
    if touches.len() != lines.len() {
        return Err(format!(
            "{IFACE}: {} OmniTouch frames for {} JSONL touch events",
            touches.len(),
            lines.len()
        ));
    }
    for (i, (t, l)) in touches.iter().zip(lines).enumerate() {
        // JSONL has 2 decimals, CAN 1/8 px.
        let near = |a: f32, b: f32| (a - b).abs() <= 0.07;
        if t.id != (l.id & 0xff) as u8
            || t.phase != l.phase
            || u16::from(t.fingers) != l.fingers.min(7)
            || !near(t.u_px(), l.u)
            || !near(t.v_px(), l.v)
        {
            return Err(format!("{IFACE}: touch {i}: {t:?} for {l:?}"));
        }
    }
    if last_health != Some(Health::Ended) {
        return Err(format!(
            "{IFACE}: the last heartbeat says {last_health:?}, not Ended"
        ));
    }
    Ok(touches.len())
}

fn check_screen(events: &[InputEvent], lines: &[Line]) -> Result<usize, String> {
    let abs =
        |a: Abs| move |e: &&InputEvent| e.event_type() == EventType::ABSOLUTE && e.code() == a.0;
    let tracking: Vec<i32> = events
        .iter()
        .filter(abs(Abs::ABS_MT_TRACKING_ID))
        .map(|e| e.value())
        .collect();
    let starts = lines.iter().filter(|l| l.phase == Phase::Start).count();
    let lifts = lines
        .iter()
        .filter(|l| matches!(l.phase, Phase::End | Phase::Cancel))
        .count();
    let down = tracking.iter().filter(|&&t| t >= 0).count();
    let up = tracking.iter().filter(|&&t| t < 0).count();
    if (down, up) != (starts, lifts) {
        return Err(format!(
            "screen: {down} tracking ids and {up} lifts for {starts} starts and {lifts} ends/cancels"
        ));
    }
    let off = events
        .iter()
        .filter(abs(Abs::ABS_MT_POSITION_X))
        .any(|e| !(0..WIDTH).contains(&e.value()))
        || events
            .iter()
            .filter(abs(Abs::ABS_MT_POSITION_Y))
            .any(|e| !(0..HEIGHT).contains(&e.value()));
    if off {
        return Err("screen: a position off the display".into());
    }
    let last_btn = events
        .iter()
        .rev()
        .find(|e| e.event_type() == EventType::KEY && e.code() == KeyCode::BTN_TOUCH.0)
        .map(|e| e.value());
    if last_btn != Some(0) {
        return Err(format!("screen: BTN_TOUCH ends at {last_btn:?}, not 0"));
    }
    Ok(events.len())
}

fn test() -> Result<String, String> {
    sh(&["ip", "link", "add", "dev", IFACE, "type", "vcan"])?;
    sh(&["ip", "link", "set", IFACE, "up"])?;
    let sock = CanSocket::open(IFACE).map_err(|e| format!("opening {IFACE}: {e}"))?;
    sock.set_read_timeout(Duration::from_millis(50))
        .map_err(|e| e.to_string())?;
    let stop = Arc::new(AtomicBool::new(false));
    let can_stop = Arc::clone(&stop);
    let can = std::thread::spawn(move || read_can(&sock, &can_stop));

    let mut child = Command::new(PROGRAM)
        .args([
            "run",
            "--source",
            "replay:/data/demo/recording",
            "--calib",
            "/data/demo/calib.toml",
            "--display",
            "1024x768",
            "--sink",
            &format!("can:socketcan:{IFACE}"),
            "--sink",
            &format!("uinput:{NAME}"),
            "--sink",
            &format!("jsonl:{EVENTS}"),
        ])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(STDERR).map_err(|e| format!("{STDERR}: {e}"))?)
        .spawn()
        .map_err(|e| format!("{PROGRAM}: {e}"))?;

    // Open the screen as soon as it exists: the first touch is frames away.
    let t0 = Instant::now();
    let node = loop {
        if let Some(n) = find_device(NAME) {
            break n;
        }
        if t0.elapsed() > Duration::from_secs(10) || child.try_wait().ok().flatten().is_some() {
            let _ = child.kill();
            return Err(format!("no input device {NAME:?} appeared"));
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let mut dev = RawDevice::open(&node).map_err(|e| format!("{}: {e}", node.display()))?;
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        while let Ok(events) = dev.fetch_events() {
            for e in events {
                if tx.send(e).is_err() {
                    return;
                }
            }
        }
    });

    // Its stderr (a progress bar, the sinks' counters) only if it failed.
    let status = child.wait().map_err(|e| e.to_string())?;
    if !status.success() {
        return Err(format!(
            "omnisurf run: {status}: {}",
            std::fs::read_to_string(STDERR).unwrap_or_default()
        ));
    }
    stop.store(true, Ordering::SeqCst);
    let frames = can.join().map_err(|_| "CAN reader panicked")??;
    // The device is gone with the program; what it sent is in the channel.
    let mut events = Vec::new();
    while let Ok(e) = rx.recv_timeout(Duration::from_millis(300)) {
        events.push(e);
    }

    let lines = jsonl_touches()?;
    if lines.iter().filter(|l| l.phase == Phase::Start).count() < 2 {
        return Err(format!("the run is too thin: {} touch events", lines.len()));
    }
    let touches = check_can(&frames, &lines)?;
    let n = check_screen(&events, &lines)?;
    Ok(format!(
        "{} JSONL touch events = {touches} OmniTouch frames on {IFACE} ({} frames in all); {} read {n} events",
        lines.len(),
        frames.len(),
        node.display()
    ))
}

fn main() -> ExitCode {
    match test() {
        Ok(msg) => {
            println!("vm-cli: ok: {msg}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("vm-cli: FAILED: {e}");
            ExitCode::FAILURE
        }
    }
}
