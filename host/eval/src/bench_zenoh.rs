//! Latency from a frame's arrival at a sensor node to what a subscriber in
//! another process receives over Zenoh on loopback, and the bytes per frame
//! of the node's detection messages (feature `zenoh`).
//!
//! This process is the sensor node: the frames of `bench_serial` at 30 fps
//! through the sensor's detector and tracker, its touch events to a
//! `zenoh:` sink (the JSON objects `omnisurf run --sink zenoh:` publishes)
//! and its detections to `--publish zenoh:` (what a fusing node takes). The
//! subscriber is the program itself in another process (`omnisurf bench
//! --zenoh-subscriber`): a Zenoh peer listening on loopback that stamps each
//! sample as it arrives, so no interpreter's overhead is measured. Both
//! processes stamp with the system clock, which one machine shares.

use crate::error::EvalError;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use omnisurf_camera::CameraInfo;
use omnisurf_core::pipeline::Pipeline;
use omnisurf_core::wire::Health;
use omnisurf_runtime::remote::SensorPublisher;
use omnisurf_runtime::sensors::Sensors;
use omnisurf_runtime::zenoh_out::ZenohOutputs;
use omnisurf_zenoh::detections::SensorFrame;
use omnisurf_zenoh::remote::Listener;
use omnisurf_zenoh::ZenohSpec;

use crate::bench_serial::{at_camera_rate, Latency};

/// What [`zenoh_latency`] measured.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ZenohLatency {
    /// Frame arrival to each touch event received.
    pub touches: Latency,
    /// Frame arrival to its detection message received.
    pub detections: Latency,
    /// Mean bytes of a detection message (the payload; Zenoh's own framing
    /// is not counted).
    pub bytes_per_frame: f64,
    /// Largest detection message, bytes.
    pub max_bytes: usize,
    /// Detections per message, on average.
    pub detections_per_frame: f64,
}

/// What the subscriber takes: (the system clock at arrival, ns; key; payload).
type Samples = Arc<Mutex<Vec<(u64, String, Vec<u8>)>>>;

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or_default()
}

/// The subscriber process (`omnisurf bench --zenoh-subscriber SPEC`): a
/// session of `SPEC` (`KEY,listen=ENDPOINT`) takes every sample below KEY
/// and stamps it; it says `READY`, and when its standard input closes
/// prints one line per sample: `NS touches FRAME BYTES` or
/// `NS detections FRAME BYTES DETECTIONS` (`NS`: the system clock, ns).
pub fn subscriber(text: &str) -> Result<(), EvalError> {
    let spec = ZenohSpec::parse(text)?;
    let got: Samples = Arc::default();
    let listener = {
        let got = Arc::clone(&got);
        Listener::open(&spec, move |key, payload| {
            let at = now_ns();
            if let Ok(mut g) = got.lock() {
                g.push((at, key.to_owned(), payload));
            }
        })?
    };
    println!("READY");
    std::io::stdout().flush()?;
    let _ = std::io::stdin().read_to_end(&mut Vec::new());
    drop(listener);
    let got = got.lock().map_err(|_| "the samples' lock is poisoned")?;
    let mut out = std::io::stdout().lock();
    let touches = spec.below("touches");
    for (at, key, payload) in got.iter() {
        let line = if *key == touches {
            serde_json::from_slice::<serde_json::Value>(payload)
                .ok()
                .and_then(|v| v["frame"].as_u64())
                .map(|frame| format!("{at} touches {frame} {}", payload.len()))
        } else if key.ends_with("/detections") {
            SensorFrame::decode(payload)
                .ok()
                .filter(|m| m.health == Health::Ok)
                .map(|m| {
                    let (frame, n) = (m.frame, m.detections.len());
                    format!("{at} detections {frame} {} {n}", payload.len())
                })
        } else {
            None
        };
        if let Some(line) = line {
            writeln!(out, "{line}")?;
        }
    }
    Ok(())
}

/// The subscriber process, killed if it is still there when dropped.
struct Subscriber(Child);

impl Drop for Subscriber {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Runs `frames` at 30 fps through `pipeline`'s calibration as a sensor
/// node whose touches and detections go over Zenoh to a subscriber process
/// started from `program` (this program), and times them.
pub fn zenoh_latency(
    program: &Path,
    pipeline: &Pipeline,
    frames: &[Vec<u16>],
    camera: &CameraInfo,
) -> Result<ZenohLatency, EvalError> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map_err(|e| EvalError::from(e).context("a free loopback port"))?
        .port();
    let key = format!("omnisurf/bench{}", std::process::id());
    let mut child = Subscriber(
        Command::new(program)
            .args(["bench", "--zenoh-subscriber"])
            .arg(format!("{key},listen=tcp/127.0.0.1:{port}"))
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .map_err(|e| EvalError::io(program, e))?,
    );
    let mut said = BufReader::new(child.0.stdout.take().ok_or("the subscriber's stdout")?);
    let mut line = String::new();
    said.read_line(&mut line)?;
    if line.trim() != "READY" {
        return Err(format!("the subscriber process said {line:?}").into());
    }

    let to = format!("connect=tcp/127.0.0.1:{port},wait=5000");
    let mut touches = ZenohOutputs::default();
    touches.add(&format!("{key},{to}"))?;
    let mut publisher = SensorPublisher::open(&format!("{key}/sensor/bench,{to}"), 0)?;
    let mut sensors = Sensors::single(pipeline.detector().calibration().clone(), 0)?;
    // Both links connected before the first frame, so the sessions'
    // opening is not timed.
    let deadline = Instant::now() + Duration::from_secs(10);
    while !(touches.up() && publisher.link().0) {
        if Instant::now() > deadline {
            return Err("the sensor node's Zenoh links did not come up in 10 s".into());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(300));

    let mut arrivals = Vec::with_capacity(frames.len());
    let mut events = heapless::Vec::new();
    let mut sent = 0;
    let mut last = None;
    at_camera_rate(frames, |f, info| {
        arrivals.push(now_ns());
        let frame = camera.frame(f)?;
        events.clear();
        let stats = sensors
            .step(&[(0, frame)], info, &mut events)
            .map_err(|(_, e)| EvalError::from(e))?;
        // As in `omnisurf run`: the step's events to the sinks, then its
        // detections to the fusing node.
        for e in &events {
            touches.touch(e, stats.frames.touches_down);
        }
        sent += events.len();
        publisher.publish(info, Health::Ok, sensors.step_detections());
        last = Some(info);
        Ok(())
    })?;
    let last = last.ok_or("no frames")?;
    let _ = publisher.close(last, Duration::from_secs(2));
    let _ = touches.close(Duration::from_secs(2));
    std::thread::sleep(Duration::from_millis(200));
    drop(child.0.stdin.take());
    let mut rest = String::new();
    said.read_to_string(&mut rest)?;

    let mut touch_us = Vec::new();
    let mut detection_us = Vec::new();
    let (mut bytes, mut max_bytes, mut detections) = (0usize, 0usize, 0usize);
    for line in rest.lines() {
        let f: Vec<&str> = line.split(' ').collect();
        let number = |k: usize| f.get(k).and_then(|s| s.parse::<u64>().ok());
        let (Some(at), Some(frame)) = (number(0), number(2)) else {
            return Err(format!("the subscriber said {line:?}").into());
        };
        let Some(&arrived) = arrivals.get(frame as usize) else {
            return Err(format!("the subscriber got frame {frame}, never sent").into());
        };
        let us = at.saturating_sub(arrived) as f64 / 1e3;
        match f.get(1) {
            Some(&"touches") => touch_us.push(us),
            _ => {
                detection_us.push(us);
                let n = number(3).unwrap_or_default() as usize;
                bytes += n;
                max_bytes = max_bytes.max(n);
                detections += number(4).unwrap_or_default() as usize;
            }
        }
    }
    let messages = detection_us.len();
    if touch_us.len() != sent || messages != frames.len() {
        return Err(format!(
            "the subscriber got {} of {sent} touch events and {messages} of {} detection messages",
            touch_us.len(),
            frames.len()
        )
        .into());
    }
    Ok(ZenohLatency {
        touches: Latency::of(touch_us).ok_or("no touch events")?,
        detections: Latency::of(detection_us).ok_or("no detection messages")?,
        bytes_per_frame: bytes as f64 / messages as f64,
        max_bytes,
        detections_per_frame: detections as f64 / messages as f64,
    })
}
