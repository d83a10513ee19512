//! `omnisurf demo`: simulate, calibrate, run and draw, with nothing attached.
//!
//! It goes through the files a user would have: the simulated sessions are
//! written as recording directories, calibrated into `calib.toml`, and run
//! from disk to `events.jsonl`.

use crate::error::EvalError;
use std::path::Path;

use omnisurf_core::event::TouchEvent;
use omnisurf_replay::Recording;

use crate::eval::tracks_picture;
use omnisurf_calib::calib_file::CalibrationFile;
use omnisurf_calib::calibrate::calibrate_lateral;
use omnisurf_frames::Frames;
use omnisurf_frames::Sequential;
use omnisurf_picture::{depth_image, draw_blobs, draw_zone, Canvas};
use omnisurf_runtime::jsonl::JsonlWriter;
use omnisurf_runtime::outputs::Outputs;
use omnisurf_runtime::run::{run, RunOptions};
use omnisurf_runtime::scenarios;
use omnisurf_runtime::sensors::Sensors;

/// Runs the demo into `out`.
pub fn demo(out: &Path) -> Result<(), EvalError> {
    std::fs::create_dir_all(out).map_err(|e| EvalError::io(out, e))?;
    let seed = 7;

    println!("1. simulating a calibration session (wall rig, fingertip traced, 9 targets touched)");
    let session = scenarios::lateral("calibration-wall", seed, 0.0)?;
    let options = session.calibration_options();
    let calib_dir = out.join("calibration");
    let _ = std::fs::remove_dir_all(&calib_dir);
    scenarios::write(&session, &calib_dir)?;

    println!("2. calibrating from {}", calib_dir.display());
    let mut recording = Recording::open(&calib_dir)?;
    let targets = omnisurf_replay::read_targets(&calib_dir.join("targets.csv"))?;
    let (calib, plane, report) = calibrate_lateral(&mut recording, &targets, &options)?;
    println!(
        "   plane from {} of {} fingertip samples; H from {} targets, RMS {:.2} px",
        report.plane_inliers, report.plane_samples, report.targets_used, report.homography_rms_px
    );
    let calib_path = out.join("calib.toml");
    CalibrationFile::of_lateral(&calib, plane, &report, recording.camera().depth_unit_mm)
        .save(&calib_path)?;
    let loaded = CalibrationFile::load(&calib_path)?;
    let calib = loaded.sensor[0].to_lateral_core()?;

    println!("3. simulating a session of one to three fingers touching, moving and lifting");
    let scene = scenarios::lateral("demo", seed + 1, 0.0)?;
    let demo_dir = out.join("demo");
    let _ = std::fs::remove_dir_all(&demo_dir);
    scenarios::write(&scene, &demo_dir)?;

    println!("4. running it; events (also in events.jsonl):");
    let mut recording = Recording::open(&demo_dir)?;
    let mut sensors = Sensors::single(calib, 0)?;
    let events_path = out.join("events.jsonl");
    let file = std::fs::File::create(&events_path).map_err(|e| EvalError::io(&events_path, e))?;
    let mut outputs = Outputs {
        jsonl: Some(JsonlWriter::new(Box::new(std::io::BufWriter::new(file)))),
        ..Outputs::default()
    };
    let mut all: Vec<TouchEvent> = Vec::new();
    // Keep the frame with the most contacts for the picture.
    let mut best: Option<(u16, Snapshot)> = None;
    let mut buf = Vec::new();
    let summary = run(
        vec![Box::new(Sequential::new(&mut recording))],
        &mut sensors,
        &mut outputs,
        RunOptions::default(),
        |p, info, events| {
            all.extend_from_slice(events);
            let Some(d) = p.detector(0).and_then(|d| d.lateral()) else {
                return;
            };
            let contacts = d
                .blobs()
                .iter()
                .filter(|b| b.verdict == omnisurf_core::blob::Verdict::Contact)
                .count() as u16;
            if best.as_ref().is_none_or(|(n, _)| contacts > *n) {
                best = Some((
                    contacts,
                    Snapshot {
                        index: info.index as usize,
                        points: d.points().to_vec(),
                        labels: d.labels().to_vec(),
                        blobs: d.blobs().to_vec(),
                    },
                ));
            }
        },
    )?;
    for e in all
        .iter()
        .filter(|e| e.phase != omnisurf_core::event::Phase::Move)
    {
        println!(
            "   frame {:4}  touch {:2} {:6}  u {:7.1}  v {:7.1}",
            e.frame,
            e.id,
            e.phase.as_str(),
            e.u,
            e.v
        );
    }
    let moves = all
        .iter()
        .filter(|e| e.phase == omnisurf_core::event::Phase::Move)
        .count();
    println!(
        "   ({moves} move events not shown) — {} frames, {} touches, {} events, {} frames dropped",
        summary.frames, summary.touches, summary.events, summary.frames_dropped
    );

    println!("5. drawing demo.png (depth, zone, blobs, tracks)");
    let (_, snap) = best.ok_or("the demo recording has no frames")?;
    recording.read(snap.index, &mut buf)?;
    let camera = recording.camera().clone();
    let (w, h) = (
        u32::from(camera.intrinsics.width),
        u32::from(camera.intrinsics.height),
    );
    let mut depth = depth_image(&buf, w, h, camera.depth_unit_mm, (500.0, 2500.0));
    let zone = sensors
        .detector(0)
        .and_then(|d| d.lateral())
        .map(|d| d.zone().clone())
        .ok_or("no sensor")?;
    draw_zone(&mut depth, &zone);
    draw_blobs(&mut depth, &snap.points, &snap.labels, &snap.blobs);

    let half = tracks_picture(&scene, &all).scaled(0.5);

    // The zone is a thin band: show it magnified below.
    let zone = &zone;
    let rows: Vec<u16> = (0..zone.spec().rows)
        .flat_map(|l| (0..zone.width()).filter_map(move |c| zone.row_of(c, l, h as u16)))
        .collect();
    let (top, bottom) = (
        rows.iter().min().copied().unwrap_or(0),
        rows.iter().max().copied().unwrap_or(0),
    );
    let strip = depth
        .crop(
            0,
            u32::from(top.saturating_sub(4)),
            w,
            u32::from(bottom - top) + 9,
        )
        .scaled(2.0);

    let width = (w + half.width()).max(strip.width());
    let mut canvas = Canvas::new(width, h + strip.height() + 4, [255, 255, 255]);
    canvas.paste(&depth, 0, 0);
    canvas.paste(&half, w, 0);
    canvas.paste(&strip, 0, h + 4);
    let png = out.join("demo.png");
    canvas.save(&png)?;
    let contacts = snap
        .blobs
        .iter()
        .filter(|b| b.verdict == omnisurf_core::blob::Verdict::Contact)
        .count();
    println!("   wrote {} (depth of frame {} with {contacts} contacts; the touch tracks; the zone magnified)", png.display(), snap.index);
    Ok(())
}

struct Snapshot {
    index: usize,
    points: Vec<omnisurf_core::zone::ZonePoint>,
    labels: Vec<u16>,
    blobs: Vec<omnisurf_core::blob::Blob>,
}
