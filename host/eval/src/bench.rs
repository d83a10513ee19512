//! `omnisurf bench`: the core pipeline per frame, beside the floor of a plain
//! copy of the zone's pixels, and frames per second end to end from PNG files.
//!
//! Timings are medians over batches, and the copy is measured in the same run,
//! so the ratio holds on a busy machine even when the microseconds do not.

use crate::error::EvalError;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use omnisurf_camera::CameraInfo;
use omnisurf_core::config::MAX_EVENTS;
use omnisurf_core::event::TouchEvent;
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::io::FrameInfo;
use omnisurf_core::pipeline::Pipeline;
use omnisurf_replay::{Recording, RecordingWriter};

use omnisurf_frames::Frames;
use omnisurf_frames::Sequential;
use omnisurf_runtime::jsonl::JsonlWriter;
use omnisurf_runtime::outputs::Outputs;
use omnisurf_runtime::run::{run, RunOptions};
use omnisurf_runtime::sensors::Sensors;

/// The figures `omnisurf bench` prints.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BenchReport {
    /// Median time of the core pipeline per frame, µs.
    pub pipeline_us: f64,
    /// Median time of copying the zone's pixels per frame, µs (the floor).
    pub zone_copy_us: f64,
    /// Zone pixels per frame.
    pub zone_pixels: u32,
    /// Contacts found per frame (on average), to show the frames had fingers.
    pub contacts_per_frame: f64,
    /// Frames per second from PNG files through the pipeline to events.
    pub end_to_end_fps: f64,
    /// Size of the pipeline state, bytes.
    pub pipeline_bytes: usize,
}

pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Times `work` over `frames` in `batches` batches, returning the median µs per frame.
pub(crate) fn time_per_frame(frames: usize, batches: usize, mut work: impl FnMut(usize)) -> f64 {
    let mut samples = Vec::with_capacity(batches);
    for _ in 0..batches {
        let start = Instant::now();
        for i in 0..frames {
            work(i);
        }
        samples.push(start.elapsed().as_secs_f64() * 1e6 / frames as f64);
    }
    median(samples)
}

/// Runs the benchmark on `frames` (640x480 with fingers), using `scratch` for the PNG recording.
pub fn bench(
    camera: &CameraInfo,
    frames: &[Vec<u16>],
    pipeline: &Pipeline,
    batches: usize,
    scratch: &Path,
) -> Result<BenchReport, EvalError> {
    let (w, h) = (camera.intrinsics.width, camera.intrinsics.height);
    let views: Vec<DepthFrame<'_>> = frames
        .iter()
        .map(|f| DepthFrame::new_checked(f, w, h, usize::from(w), camera.depth_unit_mm))
        .collect::<Result<_, _>>()?;

    // The zone's pixels as runs of image rows: the copy reads exactly what the pipeline reads.
    let zone = pipeline.detector().zone();
    let runs: Vec<(usize, usize)> = (0..zone.spec().rows)
        .flat_map(|level| zone.runs(level, h))
        .map(|(row, start, end)| {
            let at = usize::from(row) * usize::from(w) + usize::from(start);
            (at, at + usize::from(end - start))
        })
        .collect();
    let zone_pixels: usize = runs.iter().map(|(a, b)| b - a).sum();
    let mut copy = vec![0u16; zone_pixels];
    let zone_copy_us = time_per_frame(frames.len(), batches, |i| {
        let src = black_box(&frames[i]);
        let mut at = 0;
        for &(a, b) in &runs {
            copy[at..at + b - a].copy_from_slice(&src[a..b]);
            at += b - a;
        }
        black_box(&copy);
    });

    let mut p = Box::new(pipeline.clone());
    let mut events: heapless::Vec<TouchEvent, MAX_EVENTS> = heapless::Vec::new();
    let mut contacts = 0u64;
    let mut t = 0u64;
    let pipeline_us = time_per_frame(frames.len(), batches, |i| {
        events.clear();
        t += 33_333;
        let info = FrameInfo {
            index: i as u32,
            t_us: t,
        };
        if let Ok(stats) = p.process(black_box(&views[i]), info, &mut events) {
            contacts += u64::from(stats.contacts);
        }
        black_box(&events);
    });

    // End to end: PNG files → decode → pipeline → JSONL to nowhere.
    let dir = scratch.join("bench-recording");
    let _ = std::fs::remove_dir_all(&dir);
    let mut writer = RecordingWriter::create(&dir, camera)?;
    for (i, f) in frames.iter().enumerate() {
        writer.write_frame(f, i as u64 * 33_333)?;
    }
    writer.finish()?;
    let recording = Recording::open(&dir)?;
    let mut sensors = Sensors::single(pipeline.detector().calibration().clone(), 0)?;
    let mut out = Outputs {
        jsonl: Some(JsonlWriter::new(Box::new(std::io::sink()))),
        ..Outputs::default()
    };
    let start = Instant::now();
    let summary = run(
        vec![Box::new(Sequential::new(recording))],
        &mut sensors,
        &mut out,
        RunOptions::default(),
        |_, _, _| {},
    )?;
    let end_to_end_fps = summary.frames as f64 / start.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);

    Ok(BenchReport {
        pipeline_us,
        zone_copy_us,
        zone_pixels: zone_pixels as u32,
        contacts_per_frame: contacts as f64 / (frames.len() * batches) as f64,
        end_to_end_fps,
        pipeline_bytes: std::mem::size_of::<Pipeline>(),
    })
}

/// `omnisurf bench`: calibrates the wall rig from its simulated session, then
/// times three fingers moving on it.
pub fn command(batches: usize) -> Result<(), EvalError> {
    let (pipeline, _) = crate::eval::calibrated("wall", 1)?;
    let mut scene = omnisurf_runtime::scenarios::lateral("multi3", 2, 0.0)?;
    // The frames where all three fingers touch, up to 120 of them.
    let mut frames = Vec::new();
    let mut buf = Vec::new();
    for i in 0..scene.frames.len() {
        let touching = scene
            .truth
            .get(i)
            .map_or(0, |t| t.contacts.iter().filter(|c| c.touching).count());
        if touching == 3 {
            scene.frames.read(i, &mut buf)?;
            frames.push(buf.clone());
        }
        if frames.len() == 120 {
            break;
        }
    }
    if frames.is_empty() {
        return Err("the multi3 scenario has no frame with three fingers touching".into());
    }
    let camera = scene.frames.camera().clone();
    let scratch = std::env::temp_dir().join(format!("omnisurf-bench-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).map_err(|e| EvalError::io(&scratch, e))?;
    let report = bench(&camera, &frames, &pipeline, batches, &scratch);
    let _ = std::fs::remove_dir_all(&scratch);
    let r = report?;
    println!(
        "{} frames of 640x480 with three fingers touching, median of {batches} batches, one core",
        frames.len()
    );
    println!("| measure | per frame |");
    println!("|---|---|");
    println!(
        "| core pipeline (zone, 3D CCL, blobs, tracker) | {:.1} µs |",
        r.pipeline_us
    );
    println!(
        "| plain copy of the zone's {} pixels (floor) | {:.1} µs |",
        r.zone_pixels, r.zone_copy_us
    );
    println!(
        "| pipeline / copy | {:.1}x |",
        r.pipeline_us / r.zone_copy_us.max(1e-9)
    );
    println!(
        "| end to end from PNG files (decode, pipeline, JSONL) | {:.0} frames/s |",
        r.end_to_end_fps
    );
    println!(
        "contacts per frame {:.2}; size_of::<Pipeline>() = {} bytes",
        r.contacts_per_frame, r.pipeline_bytes
    );
    let l = crate::bench_serial::serial_latency(&pipeline, &frames, &camera)?;
    println!(
        "frame arrival to its touch events' bytes read from a serial pty, at 30 fps: median {:.0} µs, p99 {:.0} µs, max {:.0} µs ({} events)",
        l.median_us, l.p99_us, l.max_us, l.events
    );
    zenoh(&pipeline, &frames, &camera)
}

/// The Zenoh figures: this program is the subscriber process.
#[cfg(feature = "zenoh")]
fn zenoh(pipeline: &Pipeline, frames: &[Vec<u16>], camera: &CameraInfo) -> Result<(), EvalError> {
    let program =
        std::env::current_exe().map_err(|e| EvalError::from(e).context("this program's path"))?;
    let z = crate::bench_zenoh::zenoh_latency(&program, pipeline, frames, camera)?;
    let (t, d) = (z.touches, z.detections);
    println!(
        "frame arrival at a sensor node to its touch events received by a subscriber process over Zenoh on loopback, at 30 fps: median {:.0} µs, p99 {:.0} µs, max {:.0} µs ({} events)",
        t.median_us, t.p99_us, t.max_us, t.events
    );
    println!(
        "to its detection message received: median {:.0} µs, p99 {:.0} µs, max {:.0} µs; {:.1} bytes per frame (largest {} B, {:.2} detections per frame; the frame itself {} B)",
        d.median_us, d.p99_us, d.max_us, z.bytes_per_frame, z.max_bytes, z.detections_per_frame,
        frames.first().map_or(0, |f| f.len() * 2)
    );
    Ok(())
}

#[cfg(not(feature = "zenoh"))]
fn zenoh(_: &Pipeline, _: &[Vec<u16>], _: &CameraInfo) -> Result<(), EvalError> {
    println!(
        "Zenoh latency: not in this build (cargo build --release -p omnisurf --features zenoh)"
    );
    Ok(())
}
