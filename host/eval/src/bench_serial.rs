//! Latency from a frame's arrival to its touch events' bytes readable at the
//! far end of a serial link: the pipeline, the sink's queue and thread, the
//! wire encoding and the write, through a pseudo-terminal pair (which adds
//! no baud-rate delay: on a real UART add 10 bits per byte at its rate).
//! Frames come at 30 fps, as from a camera, so the queue is not flooded.
//! The pacing and the percentiles are shared with `bench_zenoh`.

use crate::error::EvalError;
use std::io::Read;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use omnisurf_camera::CameraInfo;
use omnisurf_core::config::MAX_EVENTS;
use omnisurf_core::event::TouchEvent;
use omnisurf_core::io::FrameInfo;
use omnisurf_core::pipeline::Pipeline;
use omnisurf_core::wire::{decode_frame, Message};
use omnisurf_serial::SerialConfig;
use omnisurf_sinks::Output;
use serialport::SerialPort;

/// Latency of touch events (or messages) from their frame's arrival, µs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Latency {
    /// Events measured.
    pub events: usize,
    /// Median.
    pub median_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Largest.
    pub max_us: f64,
}

impl Latency {
    /// Of these samples, µs; none if there are none.
    pub(crate) fn of(mut samples: Vec<f64>) -> Option<Self> {
        if samples.is_empty() {
            return None;
        }
        samples.sort_by(f64::total_cmp);
        let at = |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize];
        Some(Self {
            events: samples.len(),
            median_us: at(0.5),
            p99_us: at(0.99),
            max_us: at(1.0),
        })
    }
}

/// A camera's frame period at 30 fps, µs.
pub(crate) const FRAME_US: u64 = 33_333;

/// Calls `frame` with each of `frames` when it is due at 30 fps, as a
/// camera delivers them (the `i`-th: index `i`, time stamp `i` periods).
pub(crate) fn at_camera_rate<T>(
    frames: &[T],
    mut frame: impl FnMut(&T, FrameInfo) -> Result<(), EvalError>,
) -> Result<(), EvalError> {
    let start = Instant::now();
    for (i, f) in frames.iter().enumerate() {
        let due = start + Duration::from_micros(i as u64 * FRAME_US);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        let info = FrameInfo {
            index: i as u32,
            t_us: i as u64 * FRAME_US,
        };
        frame(f, info)?;
    }
    Ok(())
}

/// Runs `frames` through `pipeline` at 30 fps into a serial sink on a pty
/// and times each touch event from its frame's arrival to its bytes read.
pub fn serial_latency(
    pipeline: &Pipeline,
    frames: &[Vec<u16>],
    camera: &CameraInfo,
) -> Result<Latency, EvalError> {
    let (mut far, near) =
        serialport::TTYPort::pair().map_err(|e| EvalError::from(e).context("making a pty pair"))?;
    let path = near.name().ok_or("the pty has no name")?;
    far.set_timeout(Duration::from_millis(50))?;
    let sink = omnisurf_serial::spawn(SerialConfig::new(&path, 115_200))
        .map_err(|e| EvalError::from(e).context(format!("serial:{path}")))?;

    let stop = Arc::new(AtomicBool::new(false));
    let (arrived, arrivals) = mpsc::channel::<Instant>();
    let reader = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            let mut pending = Vec::new();
            let mut buf = [0u8; 4096];
            while !stop.load(Ordering::Relaxed) {
                let Ok(n) = far.read(&mut buf) else {
                    continue; // timed out: look at `stop` again
                };
                let now = Instant::now();
                for &b in buf.get(..n).unwrap_or(&[]) {
                    pending.push(b);
                    if b == 0 {
                        if let Ok(repr) = decode_frame(&pending) {
                            if matches!(repr.message, Message::Touch(_)) {
                                let _ = arrived.send(now);
                            }
                        }
                        pending.clear();
                    }
                }
            }
        })
    };

    let mut p = Box::new(pipeline.clone());
    let mut events: heapless::Vec<TouchEvent, MAX_EVENTS> = heapless::Vec::new();
    let mut sent: Vec<Instant> = Vec::new();
    // Give the sink's thread time to open the port.
    std::thread::sleep(Duration::from_millis(300));
    at_camera_rate(frames, |f, info| {
        let arrival = Instant::now();
        let frame = camera.frame(f)?;
        events.clear();
        let stats = p.process(&frame, info, &mut events)?;
        for e in &events {
            sink.push(Output::Touch {
                event: *e,
                fingers: stats.touches_down,
            });
            sent.push(arrival);
        }
        sink.push(Output::FrameEnd {
            frame: info.index,
            t_us: info.t_us,
        });
        Ok(())
    })?;
    let mut latencies = Vec::with_capacity(sent.len());
    for at in &sent {
        let Ok(got) = arrivals.recv_timeout(Duration::from_secs(2)) else {
            break;
        };
        latencies.push(got.duration_since(*at).as_secs_f64() * 1e6);
    }
    stop.store(true, Ordering::Relaxed);
    let _ = reader.join();
    let stats = sink.close(Duration::from_secs(1));
    drop(near);
    let measured = latencies.len();
    match Latency::of(latencies) {
        Some(l) if measured == sent.len() => Ok(l),
        _ => Err(format!(
            "{measured} of {} touch events arrived on the pty (sink: {stats:?})",
            sent.len()
        )
        .into()),
    }
}
