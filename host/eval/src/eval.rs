//! `omnisurf eval lateral`: the experiments of TR-459 §4 on simulated
//! recordings, scored against their ground truth.
//!
//! Each experiment runs the whole chain a user runs: the simulator renders a
//! calibration session, `calibrate_lateral` fits P, H and Q from it, and the
//! pipeline runs on a separate session rendered with another seed.

use crate::error::EvalError;
use std::collections::BTreeMap;
use std::path::Path;

use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::pipeline::Pipeline;
use omnisurf_replay::TruthFrame;
use serde::Serialize;

use omnisurf_calib::calibrate::{calibrate_lateral, LateralReport};
use omnisurf_frames::Sequential;
use omnisurf_picture::{Canvas, PALETTE};
use omnisurf_runtime::outputs::Outputs;
use omnisurf_runtime::run::{run, RunOptions};
use omnisurf_runtime::scenarios::{self, Scenario};
use omnisurf_runtime::sensors::Sensors;

/// Mean and standard deviation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub sd: f64,
    /// Largest value.
    pub max: f64,
    /// Number of values.
    pub n: usize,
}

impl Spread {
    pub(crate) fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            return Self::default();
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        Self {
            mean,
            sd: var.sqrt(),
            max: values.iter().copied().fold(f64::MIN, f64::max),
            n: values.len(),
        }
    }
}

/// Experiment 1: localisation over a grid of targets.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Localisation {
    /// Targets touched.
    pub targets: usize,
    /// Targets where no touch was reported.
    pub missed: usize,
    /// Error in display pixels.
    pub error_px: Spread,
    /// Error on the surface, mm.
    pub error_mm: Spread,
    /// Display scale, mm per pixel.
    pub mm_per_px: f64,
}

/// Experiment 2: sensitivity s, the highest hover height that still gave a touch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sensitivity {
    /// Heights tried, mm.
    pub heights_mm: Vec<f64>,
    /// s per grid point, mm.
    pub per_point_mm: Vec<f64>,
    /// Mean and spread of s.
    pub s_mm: Spread,
    /// Grid points where the touch at 0 mm was not detected.
    pub missed_touches: usize,
    /// Detection rate at each height.
    pub detected_fraction: Vec<f64>,
}

/// Experiment 3 and 4: touch episodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Episodes {
    /// Ground-truth touch episodes.
    pub truth: usize,
    /// Touches reported (start to end).
    pub reported: usize,
    /// Precision of reported touches.
    pub precision: f64,
    /// Recall of true episodes.
    pub recall: f64,
    /// F1.
    pub f1: f64,
    /// Frames from contact to `start`.
    pub start_latency_frames: Spread,
    /// Episodes reported as more than one touch.
    pub fragmented: usize,
    /// Changes of touch id within an episode.
    pub id_switches: usize,
    /// Minutes of session.
    pub minutes: f64,
}

/// Touches reported while fingers only hovered 10–40 mm above the surface.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Hover {
    /// Minutes of hovering.
    pub minutes: f64,
    /// Touches reported.
    pub false_touches: usize,
    /// Per minute.
    pub per_minute: f64,
}

/// Everything `omnisurf eval lateral` measures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LateralEval {
    /// Seed of the sessions.
    pub seed: u64,
    /// Calibration of the wall rig (experiments 1, 3, 4).
    pub wall_calibration: CalibrationFigures,
    /// Calibration of the bench rig (experiment 2).
    pub bench_calibration: CalibrationFigures,
    /// Experiment 1.
    pub localisation: Localisation,
    /// Experiment 2.
    pub sensitivity: Sensitivity,
    /// Touch episodes, one finger.
    pub episodes: Episodes,
    /// Hovering only.
    pub hover: Hover,
    /// Two fingers moving together.
    pub two_fingers: Episodes,
    /// Three fingers moving together.
    pub three_fingers: Episodes,
}

/// How well a calibration fitted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CalibrationFigures {
    /// RMS error of H over the targets, px.
    pub homography_rms_px: f32,
    /// Plane inliers / samples.
    pub plane_inliers: usize,
    /// Plane samples.
    pub plane_samples: usize,
    /// Targets used.
    pub targets: usize,
}

impl From<&LateralReport> for CalibrationFigures {
    fn from(r: &LateralReport) -> Self {
        Self {
            homography_rms_px: r.homography_rms_px,
            plane_inliers: r.plane_inliers,
            plane_samples: r.plane_samples,
            targets: r.targets_used,
        }
    }
}

/// Runs a scenario and returns every event.
pub(crate) fn events_of(
    scenario: &mut Scenario,
    pipeline: &Pipeline,
) -> Result<Vec<TouchEvent>, EvalError> {
    let mut sensors = Sensors::single(pipeline.detector().calibration().clone(), 0)?;
    let mut all = Vec::new();
    run(
        vec![Box::new(Sequential::new(scenario.frames.as_mut()))],
        &mut sensors,
        &mut Outputs::default(),
        RunOptions::default(),
        |_, _, events| all.extend_from_slice(events),
    )?;
    Ok(all)
}

/// Calibrates a rig from its simulated calibration session.
pub fn calibrated(rig: &str, seed: u64) -> Result<(Pipeline, LateralReport), EvalError> {
    let mut session = scenarios::lateral(&format!("calibration-{rig}"), seed, 0.0)?;
    let options = session.calibration_options();
    let (calib, _, report) =
        calibrate_lateral(session.frames.as_mut(), &session.targets, &options)?;
    Ok((Pipeline::new(calib, 0)?, report))
}

fn median(values: &mut [f32]) -> Option<f32> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f32::total_cmp);
    Some(values[values.len() / 2])
}

pub(crate) fn localisation(
    scenario: &mut Scenario,
    events: &[TouchEvent],
    pictures: &Path,
) -> Result<Localisation, EvalError> {
    let mm_per_px = f64::from(scenario.display.mm_per_px);
    let mut errors = Vec::new();
    let mut missed = 0;
    let (w, h) = (scenario.display.width_px, scenario.display.height_px);
    let mut canvas = Canvas::new(w, h, [255, 255, 255]);
    for t in &scenario.targets {
        canvas.disc(t.u, t.v, 4.0, [0, 90, 220]);
        let seen: Vec<&TouchEvent> = events
            .iter()
            .filter(|e| {
                e.frame >= t.frame_start
                    && e.frame <= t.frame_end
                    && matches!(e.phase, Phase::Start | Phase::Move)
            })
            .collect();
        let mut us: Vec<f32> = seen.iter().map(|e| e.u).collect();
        let mut vs: Vec<f32> = seen.iter().map(|e| e.v).collect();
        match (median(&mut us), median(&mut vs)) {
            (Some(u), Some(v)) => {
                let err = f64::from(((u - t.u).powi(2) + (v - t.v).powi(2)).sqrt());
                errors.push(err);
                // Errors are drawn ten times enlarged, or they would not show.
                let tip = (t.u + 10.0 * (u - t.u), t.v + 10.0 * (v - t.v));
                canvas.line((t.u, t.v), tip, [200, 0, 0]);
                canvas.disc(tip.0, tip.1, 2.0, [220, 0, 0]);
            }
            _ => missed += 1,
        }
    }
    canvas.save(&pictures.join("eval-localisation.png"))?;
    let mm: Vec<f64> = errors.iter().map(|e| e * mm_per_px).collect();
    Ok(Localisation {
        targets: scenario.targets.len(),
        missed,
        error_px: Spread::of(&errors),
        error_mm: Spread::of(&mm),
        mm_per_px,
    })
}

pub(crate) fn sensitivity(scenario: &Scenario, events: &[TouchEvent]) -> Sensitivity {
    // Each target is one (point, height) hold; detected when a touch is down during it.
    let mut by_point: BTreeMap<u32, Vec<(f64, bool)>> = BTreeMap::new();
    for ((t, &height), &point) in scenario
        .targets
        .iter()
        .zip(&scenario.target_heights_mm)
        .zip(&scenario.target_points)
    {
        let detected = events.iter().any(|e| {
            e.frame >= t.frame_start
                && e.frame <= t.frame_end
                && matches!(e.phase, Phase::Start | Phase::Move)
        });
        by_point
            .entry(point)
            .or_default()
            .push((f64::from(height), detected));
    }
    let mut heights: Vec<f64> = by_point.values().flatten().map(|(h, _)| *h).collect();
    heights.sort_by(f64::total_cmp);
    heights.dedup_by(|a, b| (*a - *b).abs() < 0.01);
    // s: the highest height with a detection (the paper's measure).
    let per_point: Vec<f64> = by_point
        .values()
        .map(|holds| {
            holds
                .iter()
                .filter(|(_, d)| *d)
                .map(|(h, _)| *h)
                .fold(0.0, f64::max)
        })
        .collect();
    let missed_touches = by_point
        .values()
        .filter(|holds| holds.iter().any(|(h, d)| *h < 0.5 && !d))
        .count();
    let detected_fraction = heights
        .iter()
        .map(|&height| {
            let at: Vec<bool> = by_point
                .values()
                .flatten()
                .filter(|(h, _)| (h - height).abs() < 0.01)
                .map(|(_, d)| *d)
                .collect();
            at.iter().filter(|d| **d).count() as f64 / at.len().max(1) as f64
        })
        .collect();
    Sensitivity {
        heights_mm: heights,
        s_mm: Spread::of(&per_point),
        per_point_mm: per_point,
        missed_touches,
        detected_fraction,
    }
}

/// A true touch episode: one finger touching over consecutive frames.
struct TruthEpisode {
    first: u32,
    /// (frame, u, v) while touching.
    path: Vec<(u32, f32, f32)>,
}

fn truth_episodes(truth: &[TruthFrame]) -> Vec<TruthEpisode> {
    let mut open: BTreeMap<u32, TruthEpisode> = BTreeMap::new();
    let mut done = Vec::new();
    for f in truth {
        let touching: BTreeMap<u32, (f32, f32)> = f
            .contacts
            .iter()
            .enumerate()
            .filter(|(_, c)| c.touching)
            .map(|(i, c)| (c.finger.unwrap_or(i as u32), (c.u, c.v)))
            .collect();
        let ended: Vec<u32> = open
            .keys()
            .copied()
            .filter(|k| !touching.contains_key(k))
            .collect();
        for k in ended {
            if let Some(e) = open.remove(&k) {
                done.push(e);
            }
        }
        for (k, (u, v)) in touching {
            open.entry(k)
                .or_insert(TruthEpisode {
                    first: f.frame,
                    path: Vec::new(),
                })
                .path
                .push((f.frame, u, v));
        }
    }
    done.extend(open.into_values());
    done
}

/// A reported touch: events from `start` to `end` or `cancel`.
pub(crate) struct Track {
    pub(crate) first: u32,
    pub(crate) path: BTreeMap<u32, (f32, f32)>,
}

pub(crate) fn tracks(events: &[TouchEvent]) -> Vec<Track> {
    let mut open: BTreeMap<u16, Track> = BTreeMap::new();
    let mut done = Vec::new();
    for e in events {
        match e.phase {
            Phase::Start => {
                open.insert(
                    e.id,
                    Track {
                        first: e.frame,
                        path: BTreeMap::from([(e.frame, (e.u, e.v))]),
                    },
                );
            }
            Phase::Move => {
                if let Some(t) = open.get_mut(&e.id) {
                    t.path.insert(e.frame, (e.u, e.v));
                }
            }
            Phase::End | Phase::Cancel => done.extend(open.remove(&e.id)),
        }
    }
    done.extend(open.into_values());
    done
}

/// Scores reported touches against true episodes. A touch matches the
/// episode it follows (within `match_px`) on the most frames, the nearer
/// on average of two it follows as long.
pub(crate) fn episodes(scenario: &Scenario, events: &[TouchEvent], match_px: f32) -> Episodes {
    let truth = truth_episodes(&scenario.truth);
    let reported = tracks(events);
    let mut matched_tracks = 0;
    let mut per_episode: Vec<Vec<usize>> = vec![Vec::new(); truth.len()];
    for (ti, t) in reported.iter().enumerate() {
        // The episode it follows on the most frames; of two it follows on
        // as many (two fingers side by side, both within `match_px`), the
        // nearer one.
        let best = truth
            .iter()
            .enumerate()
            .map(|(ei, e)| {
                let (close, sum) = e
                    .path
                    .iter()
                    .filter_map(|(f, u, v)| {
                        t.path
                            .get(f)
                            .map(|(tu, tv)| (tu - u).hypot(tv - v))
                            .filter(|&d| d <= match_px)
                    })
                    .fold((0usize, 0.0f32), |(n, s), d| (n + 1, s + d));
                (close, sum / close.max(1) as f32, ei)
            })
            .max_by(|a, b| a.0.cmp(&b.0).then(b.1.total_cmp(&a.1)));
        if let Some((_, _, ei)) = best.filter(|(close, _, _)| *close > 0) {
            matched_tracks += 1;
            per_episode[ei].push(ti);
        }
    }
    let found = per_episode.iter().filter(|m| !m.is_empty()).count();
    let precision = matched_tracks as f64 / reported.len().max(1) as f64;
    let recall = found as f64 / truth.len().max(1) as f64;
    let latency: Vec<f64> = truth
        .iter()
        .zip(&per_episode)
        .filter_map(|(e, m)| {
            m.iter()
                .map(|&ti| reported[ti].first)
                .min()
                .map(|first| f64::from(first) - f64::from(e.first))
        })
        .collect();
    // Id switches: along each episode, which reported touch is nearest each frame.
    let mut id_switches = 0;
    for e in &truth {
        let mut last: Option<usize> = None;
        for (f, u, v) in &e.path {
            let nearest = reported
                .iter()
                .enumerate()
                .filter_map(|(ti, t)| t.path.get(f).map(|(tu, tv)| ((tu - u).hypot(tv - v), ti)))
                .filter(|(d, _)| *d <= match_px)
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|(_, ti)| ti);
            if let (Some(a), Some(b)) = (last, nearest) {
                if a != b {
                    id_switches += 1;
                }
            }
            if nearest.is_some() {
                last = nearest;
            }
        }
    }
    Episodes {
        truth: truth.len(),
        reported: reported.len(),
        precision,
        recall,
        f1: if precision + recall > 0.0 {
            2.0 * precision * recall / (precision + recall)
        } else {
            0.0
        },
        start_latency_frames: Spread::of(&latency),
        fragmented: per_episode.iter().filter(|m| m.len() > 1).count(),
        id_switches,
        minutes: scenario.truth.len() as f64 / 30.0 / 60.0,
    }
}

/// The reported touch paths (in colour, a dot at each start) over the true contacts (grey), in display coordinates.
pub fn tracks_picture(scenario: &Scenario, events: &[TouchEvent]) -> Canvas {
    let (w, h) = (scenario.display.width_px, scenario.display.height_px);
    let mut canvas = Canvas::new(w, h, [255, 255, 255]);
    for f in &scenario.truth {
        for c in f.contacts.iter().filter(|c| c.touching) {
            canvas.disc(c.u, c.v, 1.5, [170, 170, 170]);
        }
    }
    for t in tracks(events) {
        let colour = PALETTE[t.first as usize % PALETTE.len()];
        let points: Vec<(f32, f32)> = t.path.values().copied().collect();
        for pair in points.windows(2) {
            canvas.line(pair[0], pair[1], colour);
        }
        if let Some(&(u, v)) = points.first() {
            canvas.disc(u, v, 4.0, colour);
        }
    }
    canvas
}

/// Runs every experiment.
pub fn lateral(seed: u64, minutes: f64, pictures: &Path) -> Result<LateralEval, EvalError> {
    std::fs::create_dir_all(pictures).map_err(|e| EvalError::io(pictures, e))?;
    let (wall, wall_report) = calibrated("wall", seed)?;
    let (bench, bench_report) = calibrated("bench", seed)?;
    let session = seed.wrapping_add(1000);

    let mut grid = scenarios::lateral("grid", session, 0.0)?;
    let events = events_of(&mut grid, &wall)?;
    let localisation = localisation(&mut grid, &events, pictures)?;

    let mut sens = scenarios::lateral("sensitivity", session, 0.0)?;
    let events = events_of(&mut sens, &bench)?;
    let sensitivity = sensitivity(&sens, &events);

    let match_px = |s: &Scenario| 40.0 / s.display.mm_per_px;
    let mut ep = scenarios::lateral("episodes", session, minutes * 60.0)?;
    let events = events_of(&mut ep, &wall)?;
    let episodes_figures = episodes(&ep, &events, match_px(&ep));
    tracks_picture(&ep, &events).save(&pictures.join("eval-episodes.png"))?;

    let mut hv = scenarios::lateral("hover", session, minutes * 60.0)?;
    let events = events_of(&mut hv, &wall)?;
    let false_touches = tracks(&events).len();
    let hover_minutes = hv.truth.len() as f64 / 30.0 / 60.0;
    let hover = Hover {
        minutes: hover_minutes,
        false_touches,
        per_minute: false_touches as f64 / hover_minutes.max(1e-9),
    };

    let mut m2 = scenarios::lateral("multi2", session, 20.0)?;
    let events = events_of(&mut m2, &wall)?;
    let two_fingers = episodes(&m2, &events, match_px(&m2) * 0.6);
    tracks_picture(&m2, &events).save(&pictures.join("eval-multi2.png"))?;
    let mut m3 = scenarios::lateral("multi3", session, 20.0)?;
    let events = events_of(&mut m3, &wall)?;
    let three_fingers = episodes(&m3, &events, match_px(&m3) * 0.6);
    tracks_picture(&m3, &events).save(&pictures.join("eval-multi3.png"))?;

    Ok(LateralEval {
        seed,
        wall_calibration: (&wall_report).into(),
        bench_calibration: (&bench_report).into(),
        localisation,
        sensitivity,
        episodes: episodes_figures,
        hover,
        two_fingers,
        three_fingers,
    })
}

impl LateralEval {
    /// The results as a Markdown table, with the paper's figures and the targets.
    pub fn table(&self) -> String {
        let l = &self.localisation;
        let s = &self.sensitivity;
        let e = &self.episodes;
        let rows = [
            (
                "localisation error, px (mean ± sd)",
                format!("{:.2} ± {:.2}", l.error_px.mean, l.error_px.sd),
                "3.02 ± 2.19",
                "≤ 2.0",
            ),
            (
                "localisation error, mm (mean ± sd)",
                format!("{:.2} ± {:.2}", l.error_mm.mean, l.error_mm.sd),
                "—",
                "≤ 4",
            ),
            (
                "targets missed",
                format!("{} of {}", l.missed, l.targets),
                "—",
                "—",
            ),
            (
                "sensitivity s, mm (mean ± sd)",
                format!("{:.2} ± {:.2}", s.s_mm.mean, s.s_mm.sd),
                "4.55 ± 1.99",
                "≤ 3",
            ),
            (
                "touch episodes: precision / recall",
                format!("{:.3} / {:.3}", e.precision, e.recall),
                "—",
                "—",
            ),
            ("touch episodes: F1", format!("{:.3}", e.f1), "—", "≥ 0.98"),
            (
                "false touches per minute hovering 10–40 mm",
                format!("{:.2}", self.hover.per_minute),
                "—",
                "≤ 1",
            ),
            (
                "frames from contact to start (mean, max)",
                format!(
                    "{:.1}, {:.0}",
                    e.start_latency_frames.mean, e.start_latency_frames.max
                ),
                "4 (dwell)",
                "≤ 4",
            ),
            (
                "two fingers: F1, fragmented, id switches",
                format!(
                    "{:.3}, {}, {}",
                    self.two_fingers.f1, self.two_fingers.fragmented, self.two_fingers.id_switches
                ),
                "—",
                "—",
            ),
            (
                "three fingers: F1, fragmented, id switches",
                format!(
                    "{:.3}, {}, {}",
                    self.three_fingers.f1,
                    self.three_fingers.fragmented,
                    self.three_fingers.id_switches
                ),
                "—",
                "—",
            ),
        ];
        let mut out = String::from("| measure | omnisurf | TR-459 | target |\n|---|---|---|---|\n");
        for (name, ours, paper, target) in rows {
            out.push_str(&format!("| {name} | {ours} | {paper} | {target} |\n"));
        }
        out
    }
}
