//! `omnisurf console`: the live web view of one sensor, or of each sensor
//! of a fused surface.

use std::path::PathBuf;

use omnisurf_runtime::spec::{self, SourceSpec};

use super::{Method, SurfaceModelArg};

#[derive(clap::Args)]
pub struct Args {
    /// replay:DIR, fakenect:DIR, sim:SCENARIO, v4l2:DEVICE or openni2:URI;
    /// repeated, one per sensor of a fused surface, in the calibration
    /// file's order (as for `run`).
    #[arg(long, required = true)]
    pub source: Vec<SourceSpec>,
    /// Calibration file of the sensors, one per --source (without it only
    /// the depth images are shown).
    #[arg(long)]
    pub calib: Option<PathBuf>,
    /// Address and port to listen on; any address but 127.0.0.1 or ::1
    /// needs the token printed with the URL.
    #[arg(long, default_value = omnisurf_console::DEFAULT_LISTEN)]
    pub listen: std::net::SocketAddr,
    /// Display size WxH, pixels (the extent of the touch view).
    #[arg(long, default_value = "1024x768")]
    pub display: String,
    /// Seed of a sim: source.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Guided calibration: the calibration file to write (the session's
    /// recording NAME-session/ and targets CSV NAME-targets.csv go beside it).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The targets' display coordinates, u,v;u,v;... or @FILE (one u,v per
    /// line; default: 13 targets, a 3x3 grid at 10/50/90 % of the display
    /// and four at 30/70 %).
    #[arg(long)]
    pub targets_at: Option<String>,
    /// Guided calibration: the detection method calibrated.
    #[arg(long, value_enum, default_value = "lateral")]
    pub mode: Method,
    /// Guided calibration, surface: frames of the empty surface recorded in step 1.
    #[arg(long, default_value_t = 30)]
    pub empty_frames: usize,
    /// Guided calibration, surface: E, the RMS error the B-spline fit must reach, mm.
    #[arg(long, default_value_t = 1.5)]
    pub max_rms: f64,
    /// Guided calibration, surface: the surface model.
    #[arg(long, value_enum, default_value = "bspline")]
    pub model: SurfaceModelArg,
    /// Still frames that make a hold.
    #[arg(long, default_value_t = 12)]
    pub dwell_frames: usize,
    /// τa,τc: usable depth range, mm (lateral).
    #[arg(long, default_value = "500,2000")]
    pub depth_range: String,
    /// Test only: the sim: calibration scenario plays a user who touches
    /// the targets the console shows.
    #[arg(long, hide = true)]
    pub sim_user: bool,
}

/// The default targets: where the simulator's calibration puts them.
fn default_targets((w, h): (u32, u32)) -> Vec<(f32, f32)> {
    let (w, h) = (w as f32, h as f32);
    let mut at: Vec<(f32, f32)> = [0.1, 0.5, 0.9]
        .iter()
        .flat_map(|&fv| [0.1, 0.5, 0.9].map(|fu| (fu, fv)))
        .collect();
    at.extend([(0.3, 0.3), (0.7, 0.3), (0.7, 0.7), (0.3, 0.7)]);
    at.into_iter().map(|(fu, fv)| (fu * w, fv * h)).collect()
}

pub fn run(args: Args) -> Result<(), String> {
    let Args {
        source,
        calib,
        listen,
        display,
        seed,
        out,
        targets_at,
        mode,
        empty_frames,
        max_rms,
        model,
        dwell_frames,
        depth_range,
        sim_user,
    } = args;
    let display = spec::size(&display).map_err(|e| e.to_string())?;
    let [near, far] = spec::numbers::<2>(&depth_range, "depth range").map_err(|e| e.to_string())?;
    let guide = match (out, targets_at) {
        (None, None) => None,
        (None, Some(_)) => {
            return Err("--targets-at needs --out, the calibration file to write".into())
        }
        (Some(out), at) => Some(omnisurf_console::guide::GuideOptions {
            method: mode.into(),
            empty_frames,
            targets: match at {
                Some(at) => {
                    omnisurf_console::guide::parse_targets(&at).map_err(|e| e.to_string())?
                }
                None => default_targets(display),
            },
            out,
            dwell_frames,
            depth_range_mm: (near, far),
            max_rms_mm: max_rms,
            model: model.into(),
        }),
    };

    omnisurf_console::serve(&omnisurf_console::ConsoleOptions {
        sources: source,
        calib,
        listen,
        display,
        seed,
        guide,
        sim_user,
    })
    .map_err(|e| e.to_string())
}
