//! The simulator's scenarios as the rest of the program sees them: frames
//! rendered when they are read, ground truth, targets, and the operator's
//! calibration settings for the rig they were made on.

use std::path::Path;

use omnisurf_core::io::FrameInfo;
use omnisurf_replay::{CameraInfo, Target, TruthFrame};
use omnisurf_sim::rig::Rig;
use omnisurf_sim::scenario as sim;

use crate::calibrate::LateralOptions;
use crate::frames::Frames;

/// The names `lateral` accepts.
pub const NAMES: &str =
    "calibration-wall, calibration-bench, grid, sensitivity, episodes, hover, multi2, multi3, fig4, demo";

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
    fn read(&mut self, index: usize, buf: &mut Vec<u16>) -> Result<FrameInfo, String> {
        let i = u32::try_from(index).map_err(|_| format!("frame {index} does not exist"))?;
        if i >= self.scenario.len() {
            return Err(format!("frame {index} does not exist"));
        }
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
pub fn lateral(name: &str, seed: u64, duration_s: f64) -> Result<Scenario, String> {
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
        _ => {
            return Err(format!(
                "unknown scenario `{name}`: expected one of {NAMES}"
            ))
        }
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
pub fn write(scenario: &Scenario, dir: &Path) -> Result<usize, String> {
    let progress = progress(u64::from(scenario.sim.len()), "frames");
    let n = omnisurf_sim::write_scenario_with_progress(&scenario.sim, dir, &mut |done, _| {
        progress.set_position(done as u64)
    })
    .map_err(|e| e.to_string())?;
    progress.finish_and_clear();
    Ok(n)
}

/// The `--horizon` argument for a scenario's rig.
pub fn horizon_arg(scenario: &Scenario) -> String {
    let [(u1, v1), (u2, v2)] = scenario.horizon;
    format!("{u1:.1},{v1:.1},{u2:.1},{v2:.1}")
}

/// A progress bar on stderr when it is a terminal, else nothing.
pub fn progress(len: u64, what: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    // A source of unknown length (a camera): a running count instead of a bar.
    let template = if len == 0 {
        format!("{{spinner}} {{pos}} {what} {{msg}}")
    } else {
        format!("{{bar:40}} {{pos}}/{{len}} {what} {{eta}} {{msg}}")
    };
    let bar = indicatif::ProgressBar::new(len);
    if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
        bar.set_style(style);
    }
    bar
}
