//! Inside the kernel test rig: the SocketCAN sink on a `vcan` interface.
//!
//! Creates and ups `vcan0` with busybox `ip`, opens a raw CAN socket on it
//! as the reader, then runs omnisurf's frame loop over the demo recording
//! (made on the host by `omnisurf demo`, copied to /data) with two sinks: the
//! SocketCAN sink as `--sink can:socketcan:vcan0,surface` builds it, and a
//! tap that keeps every output. The reader must receive exactly the frames
//! that the CAN encoder makes of the tapped outputs, in order, and nothing
//! else.

use std::path::Path;
use std::process::{Command, ExitCode};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use omnisurf_calib::calib_file::CalibrationFile;
use omnisurf_can::frames_of;
use omnisurf_core::event::Phase;
use omnisurf_core::wire::can::{CanConfig, CanId, Encoder};
use omnisurf_frames::Sequential;
use omnisurf_replay::Recording;
use omnisurf_runtime::outputs::Outputs;
use omnisurf_runtime::run::{run, RunOptions};
use omnisurf_runtime::sensors::Sensors;
use omnisurf_sinks::{Context, Delivery, Link, Output, Sink};
use socketcan::{CanSocket, EmbeddedFrame, Id, Socket};

const IFACE: &str = "vcan0";
const RECORDING: &str = "/data/demo/recording";
const CALIB: &str = "/data/demo/calib.toml";

/// A received or expected frame: identifier, extended, data.
type Wire = (u32, bool, Vec<u8>);

/// Keeps every output with the context the sink gave it.
struct Tap(Arc<Mutex<Vec<(Output, Context)>>>);

impl Link for Tap {
    fn deliver(&mut self, out: &Output, ctx: &Context) -> Delivery {
        self.0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((*out, *ctx));
        Delivery::Sent
    }
}

fn sh(args: &[&str]) -> Result<(), String> {
    let st = Command::new(args.first().copied().unwrap_or("true"))
        .args(args.get(1..).unwrap_or(&[]))
        .status()
        .map_err(|e| format!("{}: {e}", args.join(" ")))?;
    if st.success() {
        Ok(())
    } else {
        Err(format!("`{}` failed: {st}", args.join(" ")))
    }
}

/// Reads frames until `stop` is set and the bus has been quiet for 300 ms.
fn read_all(sock: &CanSocket, stop: &AtomicBool) -> Result<Vec<Wire>, String> {
    let mut got = Vec::new();
    let mut quiet_since = Instant::now();
    loop {
        match sock.read_frame() {
            Ok(f) => {
                let (id, ext) = match f.id() {
                    Id::Standard(s) => (u32::from(s.as_raw()), false),
                    Id::Extended(e) => (e.as_raw(), true),
                };
                got.push((id, ext, f.data().to_vec()));
                quiet_since = Instant::now();
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                if stop.load(Ordering::SeqCst) && quiet_since.elapsed() > Duration::from_millis(300)
                {
                    return Ok(got);
                }
            }
            Err(e) => return Err(format!("reading {IFACE}: {e}")),
        }
    }
}

fn test() -> Result<String, String> {
    sh(&["ip", "link", "add", "dev", IFACE, "type", "vcan"])?;
    sh(&["ip", "link", "set", IFACE, "up"])?;
    let reader = CanSocket::open(IFACE).map_err(|e| format!("opening {IFACE}: {e}"))?;
    reader
        .set_read_timeout(Duration::from_millis(50))
        .map_err(|e| e.to_string())?;
    let stop = Arc::new(AtomicBool::new(false));
    let reader_stop = Arc::clone(&stop);
    let reading = std::thread::spawn(move || read_all(&reader, &reader_stop));

    let file = CalibrationFile::load(Path::new(CALIB)).map_err(|e| format!("{CALIB}: {e}"))?;
    let sensor = file.sensor.first().ok_or("calibration has no sensor")?;
    let mut sensors = Sensors::single(
        sensor.to_lateral_core().map_err(|e| e.to_string())?,
        sensor.id,
    )
    .map_err(|e| format!("{CALIB}: {e}"))?;
    let frames = Recording::open(Path::new(RECORDING)).map_err(|e| e.to_string())?;

    let tapped = Arc::new(Mutex::new(Vec::new()));
    let mut outputs = Outputs::default();
    outputs.sinks.add(
        omnisurf_can::spawn_spec(&format!("socketcan:{IFACE},surface"))
            .map_err(|e| e.to_string())?,
    );
    outputs
        .sinks
        .add(Sink::spawn("tap", Tap(Arc::clone(&tapped)), 4096).map_err(|e| e.to_string())?);
    let summary = run(
        vec![Box::new(Sequential::new(frames))],
        &mut sensors,
        &mut outputs,
        RunOptions::default(),
        |_, _, _| {},
    )
    .map_err(|e| e.to_string())?;
    for (name, st) in outputs.sinks.close(Duration::from_secs(5)) {
        if st.dropped() != 0 || st.pushed == 0 {
            return Err(format!("sink {name}: {st:?}"));
        }
    }
    stop.store(true, Ordering::SeqCst);
    let got = reading.join().map_err(|_| "reader panicked")??;

    let tapped = tapped.lock().unwrap_or_else(|e| e.into_inner());
    let mut enc = Encoder::new(CanConfig::default());
    let mut expected: Vec<Wire> = Vec::new();
    let (mut starts, mut ends, mut heartbeats) = (0, 0, 0);
    for (out, ctx) in tapped.iter() {
        match out {
            Output::Touch { event, .. } if event.phase == Phase::Start => starts += 1,
            Output::Touch { event, .. } if event.phase != Phase::Move => ends += 1,
            Output::Heartbeat { .. } => heartbeats += 1,
            _ => {}
        }
        for f in frames_of(&mut enc, true, out, ctx) {
            let ext = matches!(f.id, CanId::Extended(_));
            expected.push((f.id.raw(), ext, f.data.to_vec()));
        }
    }
    if starts == 0 || ends != starts || heartbeats == 0 {
        return Err(format!(
            "the run is too thin to test: {starts} starts, {ends} ends, {heartbeats} heartbeats"
        ));
    }
    if got.len() != expected.len() {
        return Err(format!(
            "{IFACE}: received {} frames, the encoder made {}",
            got.len(),
            expected.len()
        ));
    }
    if let Some((i, (g, e))) = got
        .iter()
        .zip(&expected)
        .enumerate()
        .find(|(_, (g, e))| g != e)
    {
        return Err(format!("frame {i}: received {g:03x?}, expected {e:03x?}"));
    }
    Ok(format!(
        "{} frames on {IFACE} equal to the encoder's ({} frames of video, {} events, {starts} touches, {heartbeats} heartbeats)",
        got.len(),
        summary.frames,
        summary.events
    ))
}

fn main() -> ExitCode {
    match test() {
        Ok(msg) => {
            println!("vm-socketcan: ok: {msg}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("vm-socketcan: FAILED: {e}");
            ExitCode::FAILURE
        }
    }
}
