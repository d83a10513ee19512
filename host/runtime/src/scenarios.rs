//! The simulator's scenarios as the rest of the program sees them: frames
//! rendered when they are read, ground truth, targets, and the operator's
//! calibration settings for the rig they were made on.

use std::path::Path;

use omnisurf_camera::CameraInfo;
use omnisurf_core::io::FrameInfo;
use omnisurf_replay::{ReplayError, Target, TruthFrame};
use omnisurf_sim::rig::Rig;
use omnisurf_sim::scenario as sim;
use omnisurf_sim::{surface_calibration, surface_rig, surface_session, SurfaceKind, View};

use omnisurf_calib::calibrate::LateralOptions;
use omnisurf_frames::{Frames, ReadError};

/// The names `lateral` accepts.
pub const NAMES: &str =
    "calibration-wall, calibration-bench, grid, sensitivity, episodes, hover, multi2, multi3, fig4, demo";

/// A scenario that cannot be made or written.
#[derive(Debug)]
#[non_exhaustive]
pub enum ScenarioError {
    /// [`lateral`] knows no scenario of this name.
    Unknown {
        /// The name asked for.
        name: String,
    },
    /// [`surface`] knows no scenario of this name.
    UnknownSurface {
        /// The name asked for.
        name: String,
    },
    /// Writing the recording failed (the error names the file).
    Write(ReplayError),
}

impl std::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Unknown { name } => {
                write!(f, "unknown scenario `{name}`: expected one of {NAMES}")
            }
            Self::UnknownSurface { name } => write!(
                f,
                "unknown surface scenario `{name}`: expected calibration-KIND-VIEW or session-KIND-VIEW, \
                 KIND flat|curved|concave|convex|bumpy, VIEW above|angled"
            ),
            Self::Write(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for ScenarioError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Write(e) => Some(e),
            Self::Unknown { .. } | Self::UnknownSurface { .. } => None,
        }
    }
}

/// The display's size and scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisplayInfo {
    /// Width, pixels.
    pub width_px: u32,
    /// Height, pixels.
    pub height_px: u32,
    /// Surface mm per display pixel.
    pub mm_per_px: f32,
}

/// A simulated session.
pub struct Scenario {
    /// Its name.
    pub name: String,
    /// The frames, rendered on demand.
    pub frames: Box<dyn Frames + Send>,
    /// Ground truth, one entry per frame.
    pub truth: Vec<TruthFrame>,
    /// Held targets (calibration, grid, sensitivity).
    pub targets: Vec<Target>,
    /// Fingertip height of each target hold, mm.
    pub target_heights_mm: Vec<f32>,
    /// Grid point of each target hold (repeated holds share it).
    pub target_points: Vec<u32>,
    /// L for this rig, as an operator would click it.
    pub horizon: [(f32, f32); 2],
    /// τh for this rig.
    pub zone_rows: u16,
    /// [τa, τc] for this rig, mm.
    pub depth_range_mm: (f32, f32),
    /// The display.
    pub display: DisplayInfo,
    /// The simulator's script, for writing it out.
    sim: sim::Scenario,
}

impl Scenario {
    /// The calibration settings an operator would give for this rig.
    pub fn calibration_options(&self) -> LateralOptions {
        LateralOptions {
            horizon: self.horizon,
            zone_rows: self.zone_rows,
            depth_range_mm: self.depth_range_mm,
            ..LateralOptions::default()
        }
    }
}

/// Frames of a scenario, rendered when read.
struct Rendered {
    scenario: sim::Scenario,
    camera: CameraInfo,
}

impl Frames for Rendered {
    fn camera(&self) -> &CameraInfo {
        &self.camera
    }
    fn len(&self) -> usize {
        self.scenario.len() as usize
    }
    fn read(&mut self, index: usize, buf: &mut Vec<u16>) -> Result<FrameInfo, ReadError> {
        let i = u32::try_from(index)
            .ok()
            .filter(|&i| i < self.scenario.len())
            .ok_or(ReadError::NoFrame { index })?;
        buf.resize(self.scenario.frame_len(), 0);
        self.scenario.render_frame(i, buf);
        Ok(FrameInfo {
            index: i,
            t_us: self.scenario.t_us(i),
        })
    }
}

/// Builds the lateral scenario `name`; `duration_s` sets the length of the
/// open-ended ones (episodes, hover).
pub fn lateral(name: &str, seed: u64, duration_s: f64) -> Result<Scenario, ScenarioError> {
    let wall = Rig::wall();
    let duration = duration_s.max(1.0) as f32;
    let scenario = match name {
        "calibration-wall" => sim::calibration(&wall, seed),
        "calibration-bench" => sim::calibration(&Rig::bench(), seed),
        "grid" => sim::grid(seed),
        "sensitivity" => sim::sensitivity(seed),
        "episodes" => sim::episodes(&wall, duration, seed),
        "hover" => sim::hover(&wall, duration, seed),
        "multi2" => sim::multi2(&wall, seed),
        "multi3" => sim::multi3(&wall, seed),
        "fig4" => sim::fig4(&wall, seed),
        "demo" => sim::demo(&wall, seed),
        _ => return Err(ScenarioError::Unknown { name: name.into() }),
    };
    Ok(from_sim(name, scenario))
}

/// A simulator scenario as the program sees it.
pub fn from_sim(name: &str, scenario: sim::Scenario) -> Scenario {
    let rig = scenario.rig.clone();
    let truth = (0..scenario.len())
        .map(|i| omnisurf_sim::write::replay_truth(&scenario.truth(i)))
        .collect();
    let targets = scenario
        .targets
        .iter()
        .map(|t| Target {
            frame_start: t.frame_start,
            frame_end: t.frame_end,
            u: t.u,
            v: t.v,
        })
        .collect();
    let target_heights_mm = scenario.targets.iter().map(|t| t.height_mm).collect();
    let target_points = scenario.targets.iter().map(|t| t.point).collect();
    let camera = CameraInfo {
        intrinsics: rig.intrinsics,
        depth_unit_mm: rig.depth_unit_mm,
        name: Some(format!("sim-{}", rig.name)),
    };
    Scenario {
        name: name.into(),
        truth,
        targets,
        target_heights_mm,
        target_points,
        horizon: rig.horizon_line(),
        zone_rows: rig.zone_rows(),
        depth_range_mm: rig.depth_range_mm,
        display: DisplayInfo {
            width_px: u32::from(rig.display.width_px),
            height_px: u32::from(rig.display.height_px),
            mm_per_px: rig.display.mm_per_px,
        },
        frames: Box::new(Rendered {
            scenario: scenario.clone(),
            camera,
        }),
        sim: scenario,
    }
}

/// Writes a scenario as a recording directory with `truth.jsonl` and, if it
/// has touch targets, `targets.csv` (the simulator's writer, which renders on
/// a second core while the first encodes). Returns the number of frames.
pub fn write(scenario: &Scenario, dir: &Path) -> Result<usize, ScenarioError> {
    let progress = crate::progress::bar(u64::from(scenario.sim.len()), "frames");
    let n = omnisurf_sim::write_scenario_with_progress(&scenario.sim, dir, &mut |done, _| {
        progress.set_position(done as u64)
    })
    .map_err(ScenarioError::Write)?;
    progress.finish_and_clear();
    Ok(n)
}

/// The `--horizon` argument for a scenario's rig.
pub fn horizon_arg(scenario: &Scenario) -> String {
    let [(u1, v1), (u2, v2)] = scenario.horizon;
    format!("{u1:.1},{v1:.1},{u2:.1},{v2:.1}")
}

/// The surface scenarios: `calibration-KIND-VIEW` (30 empty frames, then 9
/// targets) and `session-KIND-VIEW` (hands of 1–5 fingers for `duration_s`),
/// KIND one of flat, curved, concave, convex, bumpy and VIEW above or angled.
pub fn surface(
    name: &str,
    seed: u64,
    duration_s: f64,
) -> Result<omnisurf_sim::Scenario, ScenarioError> {
    let usage = || ScenarioError::UnknownSurface { name: name.into() };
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
pub fn write_surface(
    name: &str,
    seed: u64,
    duration_s: f64,
    out: &Path,
) -> Result<usize, ScenarioError> {
    let scenario = surface(name, seed, duration_s)?;
    omnisurf_sim::write_scenario(&scenario, out).map_err(ScenarioError::Write)
}
