//! The surface method's commands: `omnisurf sim surface`, `omnisurf
//! calibrate --mode surface` and what `omnisurf run` needs for a surface
//! sensor.

use std::path::Path;

use omnisurf_replay::Target;
use omnisurf_sim::{surface_calibration, surface_rig, surface_session, SurfaceKind, View};

use crate::calib_file::{CalibrationFile, SensorCalibration};
use crate::calib_surface::{write_background, Figures};
use crate::calibrate_surface::{calibrate_surface, MapBuffers, SurfaceOptions};
use crate::frames::Frames;

/// The surface scenarios: `calibration-KIND-VIEW` (30 empty frames, then 9
/// targets) and `session-KIND-VIEW` (hands of 1–5 fingers for `duration_s`),
/// KIND one of flat, curved, concave, convex, bumpy and VIEW above or angled.
pub fn sim_scenario(
    name: &str,
    seed: u64,
    duration_s: f64,
) -> Result<omnisurf_sim::Scenario, String> {
    let usage = || {
        format!(
            "unknown surface scenario `{name}`: expected calibration-KIND-VIEW or session-KIND-VIEW, \
             KIND flat|curved|concave|convex|bumpy, VIEW above|angled"
        )
    };
    let mut parts = name.splitn(3, '-');
    let (Some(what), Some(kind), Some(view)) = (parts.next(), parts.next(), parts.next()) else {
        return Err(usage());
    };
    let kind = SurfaceKind::ALL
        .into_iter()
        .find(|k| k.name() == kind)
        .ok_or_else(usage)?;
    let view = View::ALL
        .into_iter()
        .find(|v| v.name() == view)
        .ok_or_else(usage)?;
    let rig = surface_rig(kind, view);
    match what {
        "calibration" => Ok(surface_calibration(&rig, 30, seed)),
        "session" => Ok(surface_session(&rig, duration_s as f32, seed)),
        _ => Err(usage()),
    }
}

/// Writes a surface scenario as a recording directory.
pub fn write_sim(name: &str, seed: u64, duration_s: f64, out: &Path) -> Result<usize, String> {
    let scenario = sim_scenario(name, seed, duration_s)?;
    omnisurf_sim::write_scenario(&scenario, out).map_err(|e| e.to_string())
}

/// Calibrates a surface sensor and writes the calibration file (and, for
/// the background model, its sidecar file next to it).
pub fn calibrate(
    frames: &mut dyn Frames,
    targets: &[Target],
    options: &SurfaceOptions,
    out: &Path,
) -> Result<(), String> {
    let picture = out.with_extension("region.png");
    let options = SurfaceOptions {
        region_picture: Some(picture.clone()),
        ..options.clone()
    };
    let _ = std::fs::remove_file(&picture);
    let result = calibrate_surface(frames, targets, &options);
    if picture.exists() {
        println!(
            "wrote {} (the empty surface: green the region fitted, red left out)",
            picture.display()
        );
    }
    let cal = result.map_err(|e| e.to_string())?;
    println!("{}", cal.report);
    let background_file = cal.background.as_ref().map(|_| {
        let stem = out
            .file_name()
            .map_or("calib".into(), |n| n.to_string_lossy().into_owned());
        format!("{stem}.background")
    });
    if let (Some(bg), Some(name)) = (&cal.background, &background_file) {
        write_background(out, name, bg)?;
    }
    let sensor = SensorCalibration::from_surface_core(
        0,
        &cal.calib,
        &cal.surface,
        Figures {
            fit_mm: (cal.report.fit_rms_mm as f32, cal.report.fit_max_mm as f32),
            plane: cal.plane,
            homography_rms_px: cal.report.homography_rms_px,
            targets: cal.report.targets.0 as u32,
        },
        background_file,
        &cal.mask,
    );
    CalibrationFile {
        version: crate::calib_file::VERSION,
        sensor: vec![sensor],
    }
    .save(out)
    .map_err(|e| e.to_string())?;
    println!("wrote {}", out.display());
    Ok(())
}

/// A surface sensor's calibration and its filled map, from a loaded file.
pub fn load(
    sensor: &SensorCalibration,
    path: &Path,
) -> Result<
    (
        omnisurf_core::surface_pipeline::SurfaceCalibration,
        MapBuffers,
    ),
    String,
> {
    let here = |e: String| format!("{}: {e}", path.display());
    let calib = sensor.to_surface_core().map_err(here)?;
    let background = sensor.load_background(path)?;
    let mask = sensor.sample_mask().map_err(here)?;
    let maps = MapBuffers::new(&calib, background.as_deref(), &mask).map_err(here)?;
    Ok((calib, maps))
}
