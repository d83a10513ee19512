//! `omnisurf calibrate`: a sensor's calibration file from a recording of
//! the empty surface and held targets, checked before it is written.

use std::path::{Path, PathBuf};

use omnisurf_calib::calib_file::write_background;
use omnisurf_calib::calibrate::{calibrate_lateral, propose_horizon, LateralOptions};
use omnisurf_calib::calibrate_surface::{calibrate_surface, SurfaceOptions};
use omnisurf_frames::Frames;
use omnisurf_replay::Target;
use omnisurf_runtime::spec::{self, SourceSpec};

use super::{Method, SurfaceModelArg};

#[derive(clap::Args)]
pub struct Args {
    /// Detection method.
    #[arg(long, value_enum)]
    pub mode: Method,
    /// replay:DIR or fakenect:DIR.
    #[arg(long)]
    pub source: SourceSpec,
    /// The horizon line L: u1,v1,u2,v2 (image pixels); proposed from the recording when left out.
    #[arg(long)]
    pub horizon: Option<String>,
    /// Targets CSV: frame_start,frame_end,u,v (not with --live).
    #[arg(long, required_unless_present = "live")]
    pub targets: Option<PathBuf>,
    /// Guided calibration of a live source on the terminal: step 1 the
    /// fingertip over the surface (lateral) or the empty surface (surface,
    /// --empty-frames of it), then each target held in turn; the recording
    /// NAME-session/ and targets NAME-targets.csv are written beside --out
    /// (docs/console.md).
    #[arg(long, conflicts_with = "targets")]
    pub live: bool,
    /// With --live: the targets' display coordinates, u,v;u,v;... or @FILE
    /// (one u,v per line).
    #[arg(long, requires = "live")]
    pub targets_at: Option<String>,
    /// With --live: still frames that make a hold.
    #[arg(long, default_value_t = 12)]
    pub dwell_frames: usize,
    /// Seed of a sim: source (--live).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Test only: the sim: calibration scenario plays a user who touches
    /// the targets shown.
    #[arg(long, hide = true, requires = "live")]
    pub sim_user: bool,
    /// Output calibration file.
    #[arg(long)]
    pub out: PathBuf,
    /// τh: rows of the zone above L (proposed with L when left out, else 24).
    #[arg(long)]
    pub zone_rows: Option<u16>,
    /// τa,τc: usable depth range, mm.
    #[arg(long, default_value = "500,2000")]
    pub depth_range: String,
    /// Workspace Q in display coordinates, u,v;u,v;... (default: hull of the contacts).
    #[arg(long)]
    pub workspace: Option<String>,
    /// Surface mode: frames of the empty surface at the start of the recording.
    #[arg(long, default_value_t = 30)]
    pub empty_frames: usize,
    /// Surface mode: E, the RMS error the B-spline fit must reach, mm.
    #[arg(long, default_value_t = 1.5)]
    pub max_rms: f64,
    /// Surface mode: the surface model.
    #[arg(long, value_enum, default_value = "bspline")]
    pub model: SurfaceModelArg,
}

pub fn run(args: Args) -> Result<(), String> {
    if args.live {
        return live(args);
    }
    match args.mode {
        Method::Surface => surface(args),
        Method::Lateral => lateral(args),
    }
}

/// `--live`: the console's guided calibration with terminal prompts.
fn live(args: Args) -> Result<(), String> {
    let [near, far] =
        spec::numbers::<2>(&args.depth_range, "depth range").map_err(|e| e.to_string())?;
    let targets = args
        .targets_at
        .as_deref()
        .ok_or("--live needs --targets-at u,v;u,v;... (the targets' display coordinates)")?;
    let out =
        omnisurf_console::terminal::calibrate_live(&omnisurf_console::terminal::TerminalOptions {
            source: args.source,
            seed: args.seed,
            guide: omnisurf_console::guide::GuideOptions {
                method: args.mode.into(),
                empty_frames: args.empty_frames,
                targets: omnisurf_console::guide::parse_targets(targets)
                    .map_err(|e| e.to_string())?,
                out: args.out,
                dwell_frames: args.dwell_frames,
                depth_range_mm: (near, far),
                max_rms_mm: args.max_rms,
                model: args.model.into(),
            },
            sim_user: args.sim_user,
        })
        .map_err(|e| e.to_string())?;
    println!("wrote {}", out.display());
    Ok(())
}

fn surface(args: Args) -> Result<(), String> {
    let Args {
        source,
        targets,
        out,
        workspace,
        empty_frames,
        max_rms,
        model,
        ..
    } = args;

    let mut frames = match source {
        SourceSpec::Sim(_) => {
            return Err("calibrate reads recordings: expected replay:DIR or fakenect:DIR".into())
        }
        s => spec::open_frames(&s, 0).map_err(|e| e.to_string())?,
    };
    let targets = read_targets(targets)?;
    let options = omnisurf_calib::calibrate_surface::SurfaceOptions {
        empty_frames,
        fit: omnisurf_calib::bspline_fit::FitOptions {
            max_rms_mm: max_rms,
            ..Default::default()
        },
        model: model.into(),
        workspace_uv: workspace
            .as_deref()
            .map(spec::polygon)
            .transpose()
            .map_err(|e| e.to_string())?,
        ..Default::default()
    };
    calibrate_surface_to(frames.as_mut(), &targets, &options, &out)
}

fn lateral(args: Args) -> Result<(), String> {
    let Args {
        source,
        horizon,
        targets,
        out,
        zone_rows,
        depth_range,
        workspace,
        ..
    } = args;

    let [near, far] = spec::numbers::<2>(&depth_range, "depth range").map_err(|e| e.to_string())?;
    let horizon = horizon
        .as_deref()
        .map(|h| spec::numbers::<4>(h, "horizon"))
        .transpose()
        .map_err(|e| e.to_string())?;
    let mut frames = match source {
        SourceSpec::Sim(_) | SourceSpec::V4l2(_) | SourceSpec::OpenNi2(_) => {
            return Err(
                "calibrate reads recordings: expected replay:DIR or fakenect:DIR \
                 (record a live source first)"
                    .into(),
            )
        }
        s => spec::open_frames(&s, 0).map_err(|e| e.to_string())?,
    };
    let (line, zone_rows) = match horizon {
        Some([u1, v1, u2, v2]) => ([(u1, v1), (u2, v2)], zone_rows.unwrap_or(24)),
        None => {
            let p = propose_horizon(frames.as_mut(), (near, far)).map_err(|e| e.to_string())?;
            let [(u1, v1), (u2, v2)] = p.line;
            println!(
                "horizon (proposed from {} fingertip bottoms): {u1:.1},{v1:.1},{u2:.1},{v2:.1}; zone rows {}",
                p.samples, p.rows
            );
            (p.line, zone_rows.unwrap_or(p.rows))
        }
    };
    let targets = read_targets(targets)?;
    let options = LateralOptions {
        horizon: line,
        zone_rows,
        depth_range_mm: (near, far),
        workspace_uv: workspace
            .as_deref()
            .map(spec::polygon)
            .transpose()
            .map_err(|e| e.to_string())?,
        ..LateralOptions::default()
    };
    let unit = frames.camera().depth_unit_mm;
    let result = calibrate_lateral(frames.as_mut(), &targets, &options);
    let missed = result
        .as_ref()
        .map_or(true, |(_, _, r)| r.targets_used < r.targets_given);
    // A zone given by hand that misses targets: say what the
    // recording proposes.
    let hint = if horizon.is_some() && missed {
        match propose_horizon(frames.as_mut(), (near, far)) {
            Ok(p) => format!(
                "\nthe given zone (L, {zone_rows} rows, depth {near:.0}-{far:.0} mm) misses \
                 targets; the recording proposes --horizon {:.1},{:.1},{:.1},{:.1} \
                 --zone-rows {} (or leave --horizon out)",
                p.line[0].0, p.line[0].1, p.line[1].0, p.line[1].1, p.rows
            ),
            Err(e) => format!("\nno zone could be proposed either: {e}"),
        }
    } else {
        String::new()
    };
    let (calib, plane, report) = result.map_err(|e| format!("{e}{hint}"))?;
    if !hint.is_empty() {
        eprintln!("warning: {}", hint.trim_start());
    }
    println!(
        "plane: {} of {} fingertip samples are inliers; touches moved P by {:+.2} mm",
        report.plane_inliers, report.plane_samples, report.height_offset_mm
    );
    println!(
        "homography: {} of {} targets, RMS error {:.2} px{}",
        report.targets_used,
        report.targets_given,
        report.homography_rms_px,
        omnisurf_calib::targets::TouchList(&report.touches)
    );
    println!(
        "workspace: {} vertices around {} contacts",
        report.workspace_vertices, report.workspace_contacts
    );
    for m in &calib.masked {
        println!(
            "masked: a thing lying in the zone at ({:.0}, {:.0}) mm, nothing within {:.0} mm of it is a touch",
            m.x_mm, m.y_mm, m.radius_mm
        );
    }
    omnisurf_calib::calib_file::CalibrationFile::of_lateral(&calib, plane, &report, unit)
        .save(&out)
        .map_err(|e| e.to_string())?;
    println!("wrote {}", out.display());
    Ok(())
}

fn read_targets(path: Option<PathBuf>) -> Result<Vec<Target>, String> {
    let path = path.ok_or("--targets is needed: the targets CSV (or --live)")?;
    omnisurf_replay::read_targets(&path).map_err(|e| e.to_string())
}

/// Calibrates a surface sensor and writes the calibration file (and, for
/// the background model, its sidecar file next to it).
fn calibrate_surface_to(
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
        write_background(out, name, bg).map_err(|e| e.to_string())?;
    }
    omnisurf_calib::calib_file::CalibrationFile::of_surface(&cal, background_file)
        .save(out)
        .map_err(|e| e.to_string())?;
    println!("wrote {}", out.display());
    Ok(())
}
