//! `omnisurf eval fusion`: several lateral sensors as one surface (TR-459
//! Sec. 3.3) on the simulator's two- and three-sensor arrays. Each sensor is
//! calibrated on its own from its own session, exactly as `omnisurf
//! calibrate` would; then fingertips cross from one sensor's area into the
//! next, and the fused run is scored: duplicate touches in the overlaps, id
//! switches at hand-over, and the localisation error at the seams against
//! the middle of a sensor's area.

use crate::error::EvalError;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::fusion::FusionConfig;
use omnisurf_sim::scenario::{self as sim, Scenario as SimScenario};
use omnisurf_sim::SensorArray;
use serde::Serialize;

use crate::eval::{CalibrationFigures, Spread};
use omnisurf_calib::calibrate::calibrate_lateral;
use omnisurf_frames::{FrameStream, Sequential};
use omnisurf_picture::{Canvas, PALETTE};
use omnisurf_runtime::outputs::Outputs;
use omnisurf_runtime::run::{run, RunOptions};
use omnisurf_runtime::scenarios;
use omnisurf_runtime::sensors::Sensors;

/// A reported touch within this distance of a finger (mm) is that finger's.
const MATCH_MM: f32 = 40.0;
/// "The middle of a sensor's area": this close to its camera's x (mm).
const MIDDLE_MM: f32 = 200.0;

/// The figures of one array.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArrayFigures {
    /// "wall2", "wall3".
    pub array: String,
    /// Sensors.
    pub sensors: usize,
    /// Each sensor's own calibration.
    pub calibration: Vec<CalibrationFigures>,
    /// Fingertips that crossed a seam.
    pub crossings: usize,
    /// Crossings no touch followed.
    pub missed: usize,
    /// Touches reported while another touch followed the same finger.
    pub duplicate_touches: usize,
    /// Times a finger's touch changed id while it stayed on the surface.
    pub id_switches: usize,
    /// Crossings reported as exactly one `start` and one `end`.
    pub one_start_one_end: usize,
    /// Touches that followed no finger.
    pub false_touches: usize,
    /// Detections merged in overlaps.
    pub merged_detections: u64,
    /// Error of touch positions in an overlap, mm.
    pub seam_error_mm: Spread,
    /// Error of touch positions near the middle of a sensor's area, mm.
    pub middle_error_mm: Spread,
    /// seam / middle mean error.
    pub seam_to_middle: f64,
}

/// Everything `omnisurf eval fusion` measures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FusionEval {
    /// Seed of the sessions.
    pub seed: u64,
    /// One entry per array.
    pub arrays: Vec<ArrayFigures>,
}

/// Runs both arrays with `crossings` hand-overs each.
pub fn fusion(seed: u64, crossings: usize, pictures: &Path) -> Result<FusionEval, EvalError> {
    std::fs::create_dir_all(pictures).map_err(|e| EvalError::io(pictures, e))?;
    let arrays = [SensorArray::two(), SensorArray::three()]
        .iter()
        .map(|a| array(a, seed, crossings, pictures))
        .collect::<Result<_, _>>()?;
    Ok(FusionEval { seed, arrays })
}

/// Calibrates every sensor of `array` from its own simulated session.
pub fn calibrated(
    array: &SensorArray,
    seed: u64,
) -> Result<(Sensors<'static>, Vec<CalibrationFigures>), EvalError> {
    let mut calibrations = Vec::new();
    let mut figures = Vec::new();
    for (k, rig) in array.sensors.iter().enumerate() {
        let name = format!("calibration-{}-{}", array.name, rig.name);
        let session = sim::calibration(rig, seed.wrapping_add(k as u64));
        let mut session = scenarios::from_sim(&name, session);
        let options = session.calibration_options();
        let (calib, _, report) =
            calibrate_lateral(session.frames.as_mut(), &session.targets, &options)
                .map_err(|e| EvalError::from(e).context(name.as_str()))?;
        calibrations.push((k as u8, calib.into()));
        figures.push(CalibrationFigures::from(&report));
    }
    Ok((
        Sensors::new(calibrations, FusionConfig::default())?,
        figures,
    ))
}

/// Runs `script` as every sensor of `array` sees it, fused by `sensors`.
pub fn fused_events(
    array: &SensorArray,
    script: &SimScenario,
    sensors: &mut Sensors<'_>,
) -> Result<(Vec<TouchEvent>, u64), EvalError> {
    let streams: Vec<Box<dyn FrameStream>> = array
        .sensors
        .iter()
        .enumerate()
        .map(|(k, rig)| {
            let seen = script.seen_by(rig, k as u8);
            let frames = scenarios::from_sim(&seen.name.clone(), seen).frames;
            Box::new(Sequential::new(frames)) as Box<dyn FrameStream>
        })
        .collect();
    let mut all = Vec::new();
    let summary = run(
        streams,
        sensors,
        &mut Outputs::default(),
        RunOptions::default(),
        |_, _, events| all.extend_from_slice(events),
    )?;
    Ok((all, summary.merged))
}

fn array(
    array: &SensorArray,
    seed: u64,
    crossings: usize,
    pictures: &Path,
) -> Result<ArrayFigures, EvalError> {
    let (mut sensors, calibration) = calibrated(array, seed)?;
    let script = sim::crossings(array, crossings, seed.wrapping_add(1000));
    let (events, merged) = fused_events(array, &script, &mut sensors)?;
    let score = Score::of(array, &script, &events);
    picture(array, &script, &events)
        .save(&pictures.join(format!("eval-fusion-{}.png", array.name)))?;
    let seam = Spread::of(&score.seam_errors);
    let middle = Spread::of(&score.middle_errors);
    Ok(ArrayFigures {
        array: array.name.clone(),
        sensors: array.sensors.len(),
        calibration,
        crossings: score.fingers,
        missed: score.missed,
        duplicate_touches: score.duplicates,
        id_switches: score.id_switches,
        one_start_one_end: score.one_start_one_end,
        false_touches: score.false_touches,
        merged_detections: merged,
        seam_to_middle: seam.mean / middle.mean.max(1e-9),
        seam_error_mm: seam,
        middle_error_mm: middle,
    })
}

/// Reported touches matched to the true fingers.
#[derive(Default)]
struct Score {
    fingers: usize,
    missed: usize,
    duplicates: usize,
    id_switches: usize,
    one_start_one_end: usize,
    false_touches: usize,
    seam_errors: Vec<f64>,
    middle_errors: Vec<f64>,
}

impl Score {
    fn of(array: &SensorArray, script: &SimScenario, events: &[TouchEvent]) -> Self {
        let mm_per_px = array.display.mm_per_px;
        let centres: Vec<f32> = array
            .sensors
            .iter()
            .map(|r| r.pose.position_mm[0])
            .collect();
        let by_frame = group_by_frame(events);
        // Per finger: the ids that followed it, frame by frame.
        let mut followed: BTreeMap<u32, Vec<(u32, u16)>> = BTreeMap::new();
        let mut matched_ids = BTreeSet::new();
        let mut touched = BTreeSet::new();
        let mut score = Self::default();
        for i in 0..script.len() {
            let truth = script.truth(i);
            for c in truth.contacts.iter().filter(|c| c.touching) {
                touched.insert(c.finger);
            }
            for e in by_frame.get(&i).into_iter().flatten() {
                if !matches!(e.phase, Phase::Start | Phase::Move) {
                    continue;
                }
                let nearest = truth
                    .contacts
                    .iter()
                    .map(|c| (c, ((c.u - e.u).hypot(c.v - e.v)) * mm_per_px))
                    .filter(|(_, d)| *d <= MATCH_MM)
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                let Some((c, error)) = nearest else {
                    continue;
                };
                matched_ids.insert(e.id);
                followed.entry(c.finger).or_default().push((i, e.id));
                if !c.touching {
                    continue;
                }
                let in_overlap = array
                    .sensors
                    .iter()
                    .filter(|r| r.workspace_contains(c.x_mm, c.y_mm))
                    .count()
                    >= 2;
                if in_overlap {
                    score.seam_errors.push(f64::from(error));
                } else if centres.iter().any(|x| (c.x_mm - x).abs() <= MIDDLE_MM) {
                    score.middle_errors.push(f64::from(error));
                }
            }
        }
        let starts = starts_and_ends(events);
        score.fingers = touched.len();
        for finger in &touched {
            let Some(seen) = followed.get(finger) else {
                score.missed += 1;
                continue;
            };
            let ids: BTreeSet<u16> = seen.iter().map(|&(_, id)| id).collect();
            let mut frames: BTreeMap<u32, usize> = BTreeMap::new();
            for &(f, _) in seen {
                *frames.entry(f).or_default() += 1;
            }
            let doubled = frames.values().any(|&n| n > 1);
            let extra = ids.len().saturating_sub(1);
            if doubled {
                score.duplicates += extra;
            } else {
                score.id_switches += extra;
            }
            if ids.len() == 1 && ids.iter().all(|id| starts.get(id) == Some(&(1, 1))) {
                score.one_start_one_end += 1;
            }
        }
        score.false_touches = starts.keys().filter(|id| !matched_ids.contains(id)).count();
        score
    }
}

fn group_by_frame(events: &[TouchEvent]) -> BTreeMap<u32, Vec<TouchEvent>> {
    let mut out: BTreeMap<u32, Vec<TouchEvent>> = BTreeMap::new();
    for e in events {
        out.entry(e.frame).or_default().push(*e);
    }
    out
}

/// (starts, ends or cancels) per touch id.
fn starts_and_ends(events: &[TouchEvent]) -> BTreeMap<u16, (usize, usize)> {
    let mut out: BTreeMap<u16, (usize, usize)> = BTreeMap::new();
    for e in events {
        let entry = out.entry(e.id).or_default();
        match e.phase {
            Phase::Start => entry.0 += 1,
            Phase::End | Phase::Cancel => entry.1 += 1,
            Phase::Move => {}
        }
    }
    out
}

/// The display with each sensor's workspace outlined (overlaps darker), the
/// true contacts in grey, and the reported touches in colour by id.
fn picture(array: &SensorArray, script: &SimScenario, events: &[TouchEvent]) -> Canvas {
    let d = &array.display;
    let (w, h) = (u32::from(d.width_px), u32::from(d.height_px));
    let mut canvas = Canvas::new(w, h, [255, 255, 255]);
    for v in (0..h).step_by(2) {
        for u in (0..w).step_by(2) {
            let (x, y) = d.from_uv(u as f32 + 0.5, v as f32 + 0.5);
            let seen = array
                .sensors
                .iter()
                .filter(|r| r.workspace_contains(x, y))
                .count();
            let shade = match seen {
                0 => [255, 230, 230],
                1 => [248, 248, 248],
                _ => [225, 235, 250],
            };
            for (du, dv) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                canvas.put(i64::from(u + du), i64::from(v + dv), shade);
            }
        }
    }
    for i in 0..script.len() {
        for c in script.truth(i).contacts.iter().filter(|c| c.touching) {
            canvas.disc(c.u, c.v, 1.5, [160, 160, 160]);
        }
    }
    let mut last: BTreeMap<u16, (f32, f32)> = BTreeMap::new();
    for e in events {
        let colour = PALETTE[usize::from(e.id) % PALETTE.len()];
        match e.phase {
            Phase::Start => {
                canvas.disc(e.u, e.v, 4.0, colour);
                last.insert(e.id, (e.u, e.v));
            }
            Phase::Move => {
                if let Some(p) = last.insert(e.id, (e.u, e.v)) {
                    canvas.line(p, (e.u, e.v), colour);
                }
            }
            Phase::End | Phase::Cancel => {
                last.remove(&e.id);
            }
        }
    }
    canvas
}

impl FusionEval {
    /// The results as a Markdown table, with the targets.
    pub fn table(&self) -> String {
        let mut out = String::from(
            "| array | crossings | missed | duplicate touches | id switches | one start + one end | false touches | seam error, mm | middle error, mm | seam / middle (target ≤ 1.5) |\n|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for a in &self.arrays {
            out.push_str(&format!(
                "| {} ({} sensors) | {} | {} | {} | {} | {} | {} | {:.2} ± {:.2} | {:.2} ± {:.2} | {:.2} |\n",
                a.array,
                a.sensors,
                a.crossings,
                a.missed,
                a.duplicate_touches,
                a.id_switches,
                a.one_start_one_end,
                a.false_touches,
                a.seam_error_mm.mean,
                a.seam_error_mm.sd,
                a.middle_error_mm.mean,
                a.middle_error_mm.sd,
                a.seam_to_middle
            ));
        }
        out
    }
}
