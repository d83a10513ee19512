//! `omnisurf bench`, surface rows: the surface-mode core pipeline per frame
//! (band test, 3D CCL, fingers, fingertips, distance to the B-spline,
//! tracker) on 640x480 and 1280x720 frames with one hand, beside a plain
//! copy of the same frame measured in the same run (a full-frame pass is
//! bound by memory bandwidth).

use crate::error::EvalError;
use std::hint::black_box;

use omnisurf_core::camera::Intrinsics;
use omnisurf_core::config::MAX_EVENTS;
use omnisurf_core::event::TouchEvent;
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::io::FrameInfo;
use omnisurf_core::surface_pipeline::{SurfacePipeline, TouchPipeline};
use omnisurf_sim::{surface_rig, surface_session, SurfaceKind, View};

use crate::bench::{median, time_per_frame};
use crate::eval_surface::calibrate_rig;
use omnisurf_calib::calibrate_surface::{MapBuffers, ModelChoice};

/// One row of the surface benchmark.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SurfaceBenchRow {
    /// Image width.
    pub width: u16,
    /// Image height.
    pub height: u16,
    /// Median time of the surface pipeline per frame, µs.
    pub pipeline_us: f64,
    /// Median time of copying the whole frame, µs.
    pub copy_us: f64,
    /// Median over batches of pipeline time / copy time of the same batch pair.
    pub ratio: f64,
    /// Fingertips per frame (on average), to show the frames had a hand.
    pub tips_per_frame: f64,
}

/// Times the surface pipeline on a curved panel seen from above at
/// `width` x `height` (Xtion optics at 640x480, a RealSense-like 1280x720).
pub fn bench_size(width: u16, height: u16, batches: usize) -> Result<SurfaceBenchRow, EvalError> {
    let mut rig = surface_rig(SurfaceKind::Curved, View::Above);
    if width != rig.intrinsics.width {
        let f = 0.5 * f32::from(width) / 35f32.to_radians().tan();
        rig.intrinsics = Intrinsics::pinhole(
            width,
            height,
            f,
            f,
            0.5 * f32::from(width) - 0.5,
            0.5 * f32::from(height) - 0.5,
        );
        rig.name = format!("{}-{width}x{height}", rig.name);
    }
    let (cal, _) = calibrate_rig(&rig, ModelChoice::BSpline, 1)?;
    let maps = MapBuffers::new(&cal.calib, None, &cal.mask)?;
    let session = surface_session(&rig, 12.0, 2);
    let mut frames = Vec::new();
    for i in 0..session.len() {
        if session.truth(i).contacts.iter().any(|c| c.touching) {
            let mut buf = vec![0u16; session.frame_len()];
            session.render_frame(i, &mut buf);
            frames.push(buf);
        }
        if frames.len() == 60 {
            break;
        }
    }
    if frames.is_empty() {
        return Err("the surface session has no frame with a finger touching".into());
    }
    let views: Vec<DepthFrame<'_>> = frames
        .iter()
        .map(|f| DepthFrame::new_checked(f, width, height, usize::from(width), 1.0))
        .collect::<Result<_, _>>()?;
    let mut copy = vec![0u16; usize::from(width) * usize::from(height)];
    let mut p: Box<SurfacePipeline> =
        Box::new(SurfacePipeline::new(cal.calib.clone(), maps.map(), 0)?);
    let mut events: heapless::Vec<TouchEvent, MAX_EVENTS> = heapless::Vec::new();
    let mut tips = 0u64;
    let mut t = 0u64;
    // Copy and pipeline batches alternate, so both see the same machine
    // (this one is shared and its load changes by the second).
    let (mut copies, mut runs, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..batches {
        let copy_us = time_per_frame(frames.len(), 1, |i| {
            copy.copy_from_slice(black_box(&frames[i]));
            black_box(&copy);
        });
        let pipeline_us = time_per_frame(frames.len(), 1, |i| {
            events.clear();
            t += 33_333;
            let info = FrameInfo {
                index: i as u32,
                t_us: t,
            };
            if p.process(black_box(&views[i]), info, &mut events).is_ok() {
                tips += p.detector().fingertips().len() as u64;
            }
            black_box(&events);
        });
        copies.push(copy_us);
        runs.push(pipeline_us);
        ratios.push(pipeline_us / copy_us.max(1e-9));
    }
    Ok(SurfaceBenchRow {
        width,
        height,
        pipeline_us: median(runs),
        copy_us: median(copies),
        ratio: median(ratios),
        tips_per_frame: tips as f64 / (frames.len() * batches) as f64,
    })
}

/// Prints the surface rows.
pub fn command(batches: usize) -> Result<(), EvalError> {
    println!();
    println!("surface method, one hand on a curved panel seen from above, median of {batches} batches, one core");
    println!("| frame | surface pipeline | plain copy of the frame | pipeline / copy (median of batch pairs) | fingertips per frame |");
    println!("|---|---|---|---|---|");
    for (w, h) in [(640, 480), (1280, 720)] {
        let r = bench_size(w, h, batches)?;
        println!(
            "| {w}x{h} | {:.1} µs | {:.1} µs | {:.2}x | {:.2} |",
            r.pipeline_us, r.copy_us, r.ratio, r.tips_per_frame
        );
    }
    println!(
        "size_of::<SurfacePipeline>() = {} bytes (plus the caller's map: 12 bytes per 2x2 pixels)",
        std::mem::size_of::<SurfacePipeline>()
    );
    Ok(())
}
