//! `omnisurf eval surface`: the surface method on simulated surfaces (the
//! paper's Table 1 on our data), per surface type, both camera views.
//!
//! Each rig is calibrated from its own simulated calibration recording
//! (empty frames, then 9 target touches) exactly as `omnisurf calibrate
//! --mode surface` does, then a session of 1–5-finger hands is run through
//! the surface pipeline. Samples are the fingers inside the workspace in
//! every frame: *touching* (0 mm) or *hovering* (10–40 mm up); fingers 1–10 mm
//! up are neither and are reported apart (how often each is called a
//! touch). A detection matches the truth finger within 20 mm of it.
//!
//! As in the paper's Table 1, whose samples are fingertips marked in the
//! images, a touching fingertip is a sample when the sensor sees it: at
//! least one depth pixel of its tip (the half of the tip sphere beyond its
//! centre) that camera and projector both reach
//! ([`omnisurf_sim::visibility`]). Tips hidden behind their own finger or
//! another one are counted apart, and recall and F1 over every finger,
//! hidden ones included, are reported too.

use crate::error::EvalError;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use omnisurf_core::config::MAX_EVENTS;
use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::io::FrameInfo;
use omnisurf_core::surface::{self, Grid};
use omnisurf_core::surface_pipeline::{SurfacePipeline, TouchPipeline};
use omnisurf_sim::visibility::tip_pixels;
use omnisurf_sim::write::{camera_info, replay_targets};
use omnisurf_sim::{surface_calibration, surface_rig, surface_session, Rig, SurfaceKind, View};
use serde::Serialize;

use omnisurf_calib::calibrate_surface::{
    calibrate_surface, MapBuffers, ModelChoice, SurfaceCalibrated, SurfaceOptions,
};
use omnisurf_frames::MemoryFrames;
use omnisurf_picture::{depth_image, Canvas};

/// A detection matches a truth finger this close, mm.
pub const MATCH_MM: f32 = 20.0;
/// Frames rendered at once (memory: 0.6 MB each).
const CHUNK: u32 = 96;

/// One surface type's figures.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SurfaceRow {
    /// Surface type.
    pub surface: String,
    /// Touching samples (fingertips the sensor sees).
    pub touching: u64,
    /// Touching fingers whose tip the sensor cannot see (not samples).
    pub hidden_touching: u64,
    /// Hovering (10–40 mm) samples.
    pub hovering: u64,
    /// Touching samples called touches.
    pub true_positives: u64,
    /// Hovering samples called touches, plus touches where no finger is.
    pub false_positives: u64,
    /// Touching samples not called touches.
    pub false_negatives: u64,
    /// TP / (TP + FP).
    pub precision: f64,
    /// TP / (TP + FN).
    pub recall: f64,
    /// F1.
    pub f1: f64,
    /// Recall over every touching finger, hidden tips included.
    pub recall_all_fingers: f64,
    /// F1 over every touching finger, hidden tips included.
    pub f1_all_fingers: f64,
    /// Mean localisation error of the true positives, mm.
    pub error_mean_mm: f64,
    /// 95th percentile of it, mm.
    pub error_p95_mm: f64,
    /// Hovering (≥ 10 mm) samples called touches, fraction.
    pub hover_false_rate: f64,
    /// Fingers 1–10 mm up called touches, fraction, per 3 mm bin (1–4, 4–7, 7–10).
    pub near_called: [f64; 3],
    /// Mean |reported − true| hover height of matched hovering fingers 8–40 mm up, mm.
    pub hover_height_error_mm: f64,
    /// Episodes: truth touch episodes in which a touch was down near the finger / all.
    pub episode_recall: f64,
    /// Episodes: tracked touches that started near a touching finger / all.
    pub episode_precision: f64,
    /// Episode F1.
    pub episode_f1: f64,
    /// Tracked touches that started near a finger touching or less than
    /// 10 mm up (the method's sensitivity) / all.
    pub episode_precision_below_10mm: f64,
    /// Touches started per minute of frames in which every finger is 8 mm
    /// up or more (and one at most 40 mm).
    pub false_touches_per_min: f64,
    /// Events of touches that are down (start or move) near a touching
    /// finger / all of them: a touch held after its finger lifted, or
    /// following a hovering one, lowers it.
    pub down_on_touch: f64,
    /// Tracked touches started per truth touch episode: above 1 when a
    /// touch breaks up (or starts from a near hover).
    pub starts_per_episode: f64,
    /// Recall by the number of extended fingers of the hand (1 to 5).
    pub recall_by_fingers: [f64; 5],
    /// B-spline fit RMS, mm (worst of the two views).
    pub fit_rms_mm: f64,
    /// B-spline fit largest error, mm (worst of the two views).
    pub fit_max_mm: f64,
    /// Control grid side (largest of the two views).
    pub fit_grid: usize,
    /// Frames run.
    pub frames: u64,
}

/// The whole evaluation.
#[derive(Debug, Clone, Serialize)]
pub struct SurfaceEval {
    /// Model evaluated ("bspline" or "background").
    pub model: String,
    /// Seed.
    pub seed: u64,
    /// Session seconds per view.
    pub seconds_per_view: f32,
    /// Rows, per surface type, then "overall".
    pub rows: Vec<SurfaceRow>,
}

#[derive(Default)]
pub(crate) struct Counts {
    touching: u64,
    hidden: u64,
    hidden_called: u64,
    hovering: u64,
    tp: u64,
    fp: u64,
    fn_: u64,
    hover_fp: u64,
    by_fingers: [(u64, u64); 5],
    near: [(u64, u64); 3],
    errors: Vec<f64>,
    height_errors: Vec<f64>,
    episodes: u64,
    episodes_seen: u64,
    starts: u64,
    starts_good: u64,
    starts_low: u64,
    downs: u64,
    downs_good: u64,
    false_starts: u64,
    hover_frames: u64,
    frames: u64,
    fit_rms: f64,
    fit_max: f64,
    grid: usize,
}

impl Counts {
    pub(crate) fn add(&mut self, o: &Counts) {
        self.touching += o.touching;
        self.hidden += o.hidden;
        self.hidden_called += o.hidden_called;
        self.hovering += o.hovering;
        self.tp += o.tp;
        self.fp += o.fp;
        self.fn_ += o.fn_;
        self.hover_fp += o.hover_fp;
        for (a, b) in self.by_fingers.iter_mut().zip(&o.by_fingers) {
            a.0 += b.0;
            a.1 += b.1;
        }
        for (a, b) in self.near.iter_mut().zip(&o.near) {
            a.0 += b.0;
            a.1 += b.1;
        }
        self.errors.extend(&o.errors);
        self.height_errors.extend(&o.height_errors);
        self.episodes += o.episodes;
        self.episodes_seen += o.episodes_seen;
        self.starts += o.starts;
        self.starts_good += o.starts_good;
        self.starts_low += o.starts_low;
        self.downs += o.downs;
        self.downs_good += o.downs_good;
        self.false_starts += o.false_starts;
        self.hover_frames += o.hover_frames;
        self.frames += o.frames;
        self.fit_rms = self.fit_rms.max(o.fit_rms);
        self.fit_max = self.fit_max.max(o.fit_max);
        self.grid = self.grid.max(o.grid);
    }

    pub(crate) fn row(&self, name: &str) -> SurfaceRow {
        let ratio = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        let f1 = |p: f64, r: f64| {
            if p + r > 0.0 {
                2.0 * p * r / (p + r)
            } else {
                0.0
            }
        };
        let precision = ratio(self.tp, self.tp + self.fp);
        let recall = ratio(self.tp, self.tp + self.fn_);
        let tp_all = self.tp + self.hidden_called;
        let precision_all = ratio(tp_all, tp_all + self.fp);
        let recall_all = ratio(tp_all, self.touching + self.hidden);
        let mut e = self.errors.clone();
        e.sort_by(f64::total_cmp);
        let mean = |v: &[f64]| {
            if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let ep = ratio(self.starts_good, self.starts);
        let er = ratio(self.episodes_seen, self.episodes);
        SurfaceRow {
            surface: name.into(),
            touching: self.touching,
            hidden_touching: self.hidden,
            hovering: self.hovering,
            true_positives: self.tp,
            false_positives: self.fp,
            false_negatives: self.fn_,
            precision,
            recall,
            f1: f1(precision, recall),
            recall_all_fingers: recall_all,
            f1_all_fingers: f1(precision_all, recall_all),
            error_mean_mm: mean(&e),
            error_p95_mm: e
                .get((e.len() as f64 * 0.95) as usize)
                .copied()
                .unwrap_or(0.0),
            hover_false_rate: ratio(self.hover_fp, self.hovering),
            recall_by_fingers: self.by_fingers.map(|(a, b)| ratio(a, b)),
            near_called: self.near.map(|(a, b)| ratio(a, b)),
            hover_height_error_mm: mean(&self.height_errors),
            episode_recall: er,
            episode_precision: ep,
            episode_precision_below_10mm: ratio(self.starts_low, self.starts),
            down_on_touch: ratio(self.downs_good, self.downs),
            starts_per_episode: ratio(self.starts, self.episodes),
            episode_f1: f1(ep, er),
            false_touches_per_min: if self.hover_frames == 0 {
                0.0
            } else {
                self.false_starts as f64 / (self.hover_frames as f64 / 30.0 / 60.0)
            },
            fit_rms_mm: self.fit_rms,
            fit_max_mm: self.fit_max,
            fit_grid: self.grid,
            frames: self.frames,
        }
    }
}

/// Calibrates `rig` from its simulated calibration recording.
pub fn calibrate_rig(
    rig: &Rig,
    model: ModelChoice,
    seed: u64,
) -> Result<(SurfaceCalibrated, Vec<Vec<u16>>), EvalError> {
    let scen = surface_calibration(rig, 30, seed);
    let rec = scen.record();
    let targets = replay_targets(&rec.targets);
    let d = &rig.display;
    let (w, h) = (f32::from(d.width_px), f32::from(d.height_px));
    let options = SurfaceOptions {
        model,
        workspace_uv: Some(vec![(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)]),
        ..SurfaceOptions::default()
    };
    let mut frames = MemoryFrames {
        camera: camera_info(rig),
        frames: rec.frames,
        t_us: rec.t_us,
    };
    let cal = calibrate_surface(&mut frames, &targets, &options)
        .map_err(|e| EvalError::from(e).context(rig.name.clone()))?;
    frames.frames.truncate(30);
    Ok((cal, frames.frames))
}

struct Det {
    u: f32,
    v: f32,
    touching: bool,
    height: f32,
}

/// Greedy nearest matching of detections to truth positions within `MATCH_MM`
/// (display pixels are 1 mm in the surface rigs).
fn match_nearest(truth: &[(f32, f32)], dets: &[Det], mm_per_px: f32) -> Vec<Option<usize>> {
    let mut pairs = Vec::new();
    for (i, t) in truth.iter().enumerate() {
        for (j, d) in dets.iter().enumerate() {
            let dist = (t.0 - d.u).hypot(t.1 - d.v) * mm_per_px;
            if dist <= MATCH_MM {
                pairs.push((dist, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut of_truth = vec![None; truth.len()];
    let mut used = vec![false; dets.len()];
    for (_, i, j) in pairs {
        if of_truth[i].is_none() && !used[j] {
            of_truth[i] = Some(j);
            used[j] = true;
        }
    }
    of_truth
}

/// Runs one rig: calibration, session, counts; writes its pictures.
fn run_rig(
    kind: SurfaceKind,
    view: View,
    model: ModelChoice,
    seconds: f32,
    seed: u64,
    pictures: &Path,
) -> Result<Counts, EvalError> {
    let rig = surface_rig(kind, view);
    let (cal, empty) = calibrate_rig(&rig, model, seed)?;
    eprintln!("{}: {}", rig.name, cal.report);
    let session = surface_session(&rig, seconds, seed ^ 0x55);
    let c = score_session(&rig, &cal, &session, Some(pictures), &mut |_, _| {})?;
    residual_picture(&rig, &cal, &empty, pictures)?;
    Ok(c)
}

/// Runs `session` through the surface pipeline of `cal` and counts it
/// against its truth; `on_frame` sees each frame's events. Writes a
/// detections picture into `pictures`, if given.
pub(crate) fn score_session(
    rig: &Rig,
    cal: &SurfaceCalibrated,
    session: &omnisurf_sim::Scenario,
    pictures: Option<&Path>,
    on_frame: &mut dyn FnMut(u32, &[TouchEvent]),
) -> Result<Counts, EvalError> {
    let buffers = MapBuffers::new(&cal.calib, cal.background.as_deref(), &cal.mask)?;
    let mut pipeline: SurfacePipeline = SurfacePipeline::new(cal.calib.clone(), buffers.map(), 0)?;
    let mm_per_px = rig.display.mm_per_px;
    let (w, h) = (rig.intrinsics.width, rig.intrinsics.height);
    let mut c = Counts {
        fit_rms: cal.report.fit_rms_mm,
        fit_max: cal.report.fit_max_mm,
        grid: cal.report.fit_grid,
        ..Counts::default()
    };
    // Per finger id: touching now, and the number of its touch episodes.
    let mut episodes: BTreeMap<u32, (bool, u32)> = BTreeMap::new();
    let mut seen: BTreeSet<(u32, u32)> = BTreeSet::new();
    let mut picture_done = false;
    let mut events: heapless::Vec<TouchEvent, MAX_EVENTS> = heapless::Vec::new();
    let mut start = 0;
    while start < session.len() {
        let end = (start + CHUNK).min(session.len());
        let frames = session.render_range(start..end);
        for (k, px) in frames.iter().enumerate() {
            let i = start + k as u32;
            let frame = DepthFrame::new_checked(px, w, h, usize::from(w), rig.depth_unit_mm)?;
            events.clear();
            let info = FrameInfo {
                index: i,
                t_us: session.t_us(i),
            };
            pipeline.process(&frame, info, &mut events)?;
            on_frame(i, &events);
            let detector = pipeline.detector();
            let dets: Vec<Det> = detector
                .fingertips()
                .iter()
                .filter_map(|t| {
                    let uv = cal.calib.homography.apply(&t.contact)?;
                    Some(Det {
                        u: uv.x,
                        v: uv.y,
                        touching: t.touching,
                        height: (t.distance_mm - cal.calib.thresholds.finger_thickness_mm).max(0.0),
                    })
                })
                .collect();
            let truth = session.truth(i);
            let hand_size: BTreeMap<u32, usize> = session
                .scene(i)
                .hands
                .iter()
                .flat_map(|h| h.fingers.iter().map(move |f| (f.id, h.fingers.len())))
                .collect();
            let fingers: Vec<_> = truth.contacts.iter().filter(|t| t.in_workspace).collect();
            let tip_pixels: BTreeMap<u32, u32> =
                tip_pixels(rig, &session.scene(i), session.noise.projector_offset_mm)
                    .into_iter()
                    .collect();
            let pos: Vec<(f32, f32)> = fingers.iter().map(|t| (t.u, t.v)).collect();
            let matched = match_nearest(&pos, &dets, mm_per_px);
            let mut used = vec![false; dets.len()];
            c.frames += 1;
            for (t, m) in fingers.iter().zip(&matched) {
                let det = m.map(|j| &dets[j]);
                if let Some(j) = m {
                    used[*j] = true;
                }
                let called = det.is_some_and(|d| d.touching);
                let hidden = tip_pixels.get(&t.finger).is_none_or(|&n| n == 0);
                if t.touching && hidden {
                    c.hidden += 1;
                    c.hidden_called += u64::from(called);
                } else if t.touching {
                    c.touching += 1;
                    let k = hand_size.get(&t.finger).copied().unwrap_or(1).clamp(1, 5) - 1;
                    c.by_fingers[k].1 += 1;
                    c.by_fingers[k].0 += u64::from(called);
                    if called {
                        c.tp += 1;
                        let d = det.map_or(0.0, |d| (d.u - t.u).hypot(d.v - t.v) * mm_per_px);
                        c.errors.push(f64::from(d));
                    } else {
                        c.fn_ += 1;
                    }
                } else if t.height_mm >= 10.0 {
                    c.hovering += 1;
                    if called {
                        c.fp += 1;
                        c.hover_fp += 1;
                    }
                } else if t.height_mm >= 1.0 {
                    let bin = (((t.height_mm - 1.0) / 3.0) as usize).min(2);
                    c.near[bin].1 += 1;
                    if called {
                        c.near[bin].0 += 1;
                    }
                }
                if !t.touching && (8.0..=40.0).contains(&t.height_mm) {
                    if let Some(d) = det {
                        c.height_errors
                            .push(f64::from((d.height - t.height_mm).abs()));
                    }
                }
            }
            // Touches called where no truth finger is.
            c.fp += dets
                .iter()
                .zip(&used)
                .filter(|(d, u)| d.touching && !**u)
                .count() as u64;
            // Episodes: a finger's run of touching frames; seen when a touch
            // is down (start or move) within the match distance during it.
            for t in &fingers {
                let e = episodes.entry(t.finger).or_insert((false, 0));
                if t.touching && !e.0 {
                    c.episodes += 1;
                    e.1 += 1;
                }
                e.0 = t.touching;
            }
            for ev in events
                .iter()
                .filter(|e| matches!(e.phase, Phase::Start | Phase::Move))
            {
                let near_low = fingers.iter().any(|t| {
                    t.height_mm < 10.0 && (t.u - ev.u).hypot(t.v - ev.v) * mm_per_px <= MATCH_MM
                });
                let mut near_touch = false;
                for t in fingers.iter().filter(|t| t.touching) {
                    if (t.u - ev.u).hypot(t.v - ev.v) * mm_per_px <= MATCH_MM {
                        near_touch = true;
                        if let Some(&(_, n)) = episodes.get(&t.finger) {
                            seen.insert((t.finger, n));
                        }
                    }
                }
                c.downs += 1;
                c.downs_good += u64::from(near_touch);
                if ev.phase == Phase::Start {
                    c.starts += 1;
                    c.starts_good += u64::from(near_touch);
                    c.starts_low += u64::from(near_low);
                }
            }
            // Hovering frames: every finger 8 mm up or more, one at most 40 mm.
            let hovering = !fingers.is_empty()
                && fingers.iter().all(|t| t.height_mm >= 8.0)
                && fingers.iter().any(|t| t.height_mm <= 40.0);
            if hovering {
                c.hover_frames += 1;
                c.false_starts += events.iter().filter(|e| e.phase == Phase::Start).count() as u64;
            }
            if let Some(pictures) = pictures.filter(|_| {
                !picture_done
                    && fingers.len() >= 3
                    && fingers.iter().filter(|t| t.touching).count() >= 1
            }) {
                picture_done = true;
                detections_picture(
                    rig,
                    px,
                    &dets,
                    &fingers
                        .iter()
                        .map(|t| (t.u, t.v, t.touching))
                        .collect::<Vec<_>>(),
                    cal,
                    pictures,
                )?;
            }
        }
        start = end;
    }
    c.episodes_seen = seen.len() as u64;
    Ok(c)
}

/// Depth with the fingertips (green: touch, orange: hover) and the truth
/// (blue rings: touching, grey rings: not).
fn detections_picture(
    rig: &Rig,
    px: &[u16],
    dets: &[Det],
    truth: &[(f32, f32, bool)],
    cal: &SurfaceCalibrated,
    dir: &Path,
) -> Result<(), EvalError> {
    let (w, h) = (
        u32::from(rig.intrinsics.width),
        u32::from(rig.intrinsics.height),
    );
    let mut canvas = depth_image(px, w, h, rig.depth_unit_mm, (700.0, 1600.0));
    let inverse = cal.calib.homography.inverse();
    let to_pixel = |u: f32, v: f32| -> Option<(f32, f32)> {
        let xy = inverse
            .as_ref()?
            .apply(&omnisurf_core::nalgebra::Vector2::new(u, v))?;
        let z = match &cal.calib.model {
            omnisurf_core::surface_pipeline::SurfaceModel::BSpline(s) => {
                s.point(s.guess(&xy).x, s.guess(&xy).y).z
            }
            _ => 0.0,
        };
        let p = omnisurf_core::nalgebra::Vector3::new(xy.x, xy.y, z);
        let t = &cal.calib.to_surface;
        let cam = t.rotation.transpose() * (p - t.translation);
        cal.calib.intrinsics.project(&cam)
    };
    for &(u, v, touching) in truth {
        if let Some((x, y)) = to_pixel(u, v) {
            let colour = if touching {
                [0, 90, 255]
            } else {
                [150, 150, 150]
            };
            for a in 0..48 {
                let t = a as f32 / 48.0 * std::f32::consts::TAU;
                canvas.put(
                    (x + 9.0 * t.cos()).round() as i64,
                    (y + 9.0 * t.sin()).round() as i64,
                    colour,
                );
            }
        }
    }
    for d in dets {
        if let Some((x, y)) = to_pixel(d.u, d.v) {
            canvas.disc(
                x,
                y,
                3.5,
                if d.touching {
                    [0, 220, 0]
                } else {
                    [255, 140, 0]
                },
            );
        }
    }
    canvas
        .save(&dir.join(format!("surface-{}-detections.png", rig.name)))
        .map_err(EvalError::from)
}

/// Height error of the fitted surface over the averaged empty frames, per
/// pixel: blue below, red above, white within 0.5 mm, full colour at 3 mm.
fn residual_picture(
    rig: &Rig,
    cal: &SurfaceCalibrated,
    empty: &[Vec<u16>],
    dir: &Path,
) -> Result<(), EvalError> {
    let (w, h) = (rig.intrinsics.width, rig.intrinsics.height);
    let views: Vec<DepthFrame<'_>> = empty
        .iter()
        .filter_map(|p| DepthFrame::new_checked(p, w, h, usize::from(w), rig.depth_unit_mm).ok())
        .collect();
    let grid = Grid::new(w, h, 1).ok_or("empty image")?;
    let mut bg = vec![surface::BackgroundPixel::default(); grid.len()];
    surface::fit_background(&views, grid, &mut bg);
    let mut full = cal.calib.clone();
    full.stride = 1;
    let everywhere = omnisurf_core::geometry::Polygon::new_checked(&[
        omnisurf_core::nalgebra::Vector2::new(-1e5, -1e5),
        omnisurf_core::nalgebra::Vector2::new(1e5, -1e5),
        omnisurf_core::nalgebra::Vector2::new(1e5, 1e5),
        omnisurf_core::nalgebra::Vector2::new(-1e5, 1e5),
    ])?;
    full.workspace = everywhere;
    let Ok(maps) = MapBuffers::new(&full, None, &Default::default()) else {
        return Ok(());
    };
    let mut canvas = Canvas::new(u32::from(w), u32::from(h), [0, 0, 40]);
    for (i, (b, s)) in bg.iter().zip(&maps.depths).enumerate() {
        if b.count == 0 || s.depth_mm <= 0.0 {
            continue;
        }
        let e = (s.depth_mm - b.mean_mm) * s.height_per_mm; // + : the data lies above the fit
        let t = ((e.abs() - 0.5) / 2.5).clamp(0.0, 1.0);
        let fade = (255.0 * (1.0 - t)) as u8;
        let colour = if e > 0.0 {
            [255, fade, fade]
        } else {
            [fade, fade, 255]
        };
        canvas.put(
            i64::from(i as u32 % u32::from(w)),
            i64::from(i as u32 / u32::from(w)),
            colour,
        );
    }
    canvas
        .save(&dir.join(format!("surface-{}-fit-residual.png", rig.name)))
        .map_err(EvalError::from)
}

/// Runs the evaluation for every surface type and both views.
pub fn surface(
    seed: u64,
    seconds_per_view: f32,
    model: ModelChoice,
    kinds: &[SurfaceKind],
    pictures: &Path,
) -> Result<SurfaceEval, EvalError> {
    std::fs::create_dir_all(pictures).map_err(|e| EvalError::io(pictures, e))?;
    let mut rows = Vec::new();
    let mut all = Counts::default();
    for &kind in kinds {
        let mut per = Counts::default();
        for view in View::ALL {
            let c = run_rig(kind, view, model, seconds_per_view, seed, pictures)?;
            per.add(&c);
        }
        all.add(&per);
        rows.push(per.row(kind.name()));
    }
    rows.push(all.row("overall"));
    Ok(SurfaceEval {
        model: match model {
            ModelChoice::BSpline => "bspline".into(),
            ModelChoice::Background => "background".into(),
        },
        seed,
        seconds_per_view,
        rows,
    })
}

impl SurfaceEval {
    /// The Markdown table of the README.
    pub fn table(&self) -> String {
        let mut s = String::from(
            "| surface | samples (touch / hover), hidden tips | precision | recall | F1 | recall / F1 of all fingers | error mean / p95 mm | hovers ≥10 mm called touch | 1–4 / 4–7 / 7–10 mm called touch | hover height error mm | episode P / R / F1 (P with < 10 mm hovers) | false touches /min hovering 8–40 mm | touch events on a touching finger | fit RMS / max mm, grid |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for r in &self.rows {
            s += &format!(
                "| {} | {} / {}, {} | {:.2} % | {:.2} % | {:.2} % | {:.2} / {:.2} % | {:.2} / {:.2} | {:.2} % | {:.0} / {:.0} / {:.0} % | {:.1} | {:.2} / {:.2} / {:.2} ({:.2}) | {:.2} | {:.2} % | {:.2} / {:.2}, {g}x{g} |\n",
                r.surface,
                r.touching,
                r.hovering,
                r.hidden_touching,
                100.0 * r.precision,
                100.0 * r.recall,
                100.0 * r.f1,
                100.0 * r.recall_all_fingers,
                100.0 * r.f1_all_fingers,
                r.error_mean_mm,
                r.error_p95_mm,
                100.0 * r.hover_false_rate,
                100.0 * r.near_called[0],
                100.0 * r.near_called[1],
                100.0 * r.near_called[2],
                r.hover_height_error_mm,
                r.episode_precision,
                r.episode_recall,
                r.episode_f1,
                r.episode_precision_below_10mm,
                r.false_touches_per_min,
                100.0 * r.down_on_touch,
                r.fit_rms_mm,
                r.fit_max_mm,
                g = r.fit_grid
            );
        }
        s
    }
}
