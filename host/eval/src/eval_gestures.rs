//! `omnisurf eval gestures`: scripted gesture sequences from the simulator,
//! through the calibrated lateral pipeline and the gesture recogniser,
//! scored per class (precision, recall) with a confusion table.
//!
//! The wall rig is calibrated from its simulated calibration session (as
//! `eval lateral` does); the gesture session is rendered with another seed.
//! Each instance owns the frames from its first frame to the next instance's
//! first: every gesture recognised in them is its answer. An answer is right
//! when its class (kind, and finger count for touches) matches, and for
//! swipes its direction, for pinches in/out and for rotations the sign.
//! Hovering instances (the same motions 10–40 mm up) must have no answer.
//!
//! The session is cut at instance boundaries (where nothing is down) into
//! one chunk per core, each run by its own copy of the pipeline and the
//! recogniser.

use crate::error::EvalError;
use std::collections::BTreeMap;
use std::path::Path;

use omnisurf_core::config::MAX_EVENTS;
use omnisurf_core::event::TouchEvent;
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::gesture::{Gesture, GestureConfig, GestureEvent, GestureKind, Recogniser};
use omnisurf_core::io::FrameInfo;
use omnisurf_core::pipeline::Pipeline;
use omnisurf_sim::gestures::{self as sim, GestureClass, GestureTruth};
use omnisurf_sim::rig::Rig;
use serde::Serialize;

use crate::eval::{calibrated, CalibrationFigures};
use omnisurf_picture::{Canvas, PALETTE};

/// Touching instances per class.
pub const PER_CLASS: usize = 40;
/// Hovering instances per class.
pub const HOVER_PER_CLASS: usize = 8;

/// One class's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassFigures {
    /// Class name (`tap`, …, `touch5`).
    pub class: String,
    /// Instances performed.
    pub instances: usize,
    /// Instances answered right.
    pub correct: usize,
    /// Answers of this class that were wrong (including any while hovering).
    pub false_positives: usize,
    /// correct / (correct + false positives).
    pub precision: f64,
    /// correct / instances.
    pub recall: f64,
}

/// Everything `omnisurf eval gestures` measures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GestureEval {
    /// Seed of the sessions.
    pub seed: u64,
    /// Calibration of the wall rig.
    pub calibration: CalibrationFigures,
    /// Frames run.
    pub frames: u32,
    /// Minutes of session.
    pub minutes: f64,
    /// Per class, in table order.
    pub classes: Vec<ClassFigures>,
    /// Hovering instances.
    pub hover_instances: usize,
    /// Gestures fired during hovering instances.
    pub hover_gestures: usize,
    /// truth class → answer → count; answers are class names, `none`, or a
    /// class name with `/wrong-direction` (swipe direction, pinch in/out,
    /// rotation sign) or `/Nf` (wrong finger count); the truth `hover`
    /// collects answers to hovering instances.
    pub confusion: BTreeMap<String, BTreeMap<String, usize>>,
}

/// The class name an answer claims, given what was performed.
fn answer(e: &GestureEvent, truth: &GestureTruth) -> String {
    let kind = e.kind();
    let n = e.fingers.count;
    let mut name = match kind {
        GestureKind::Touch => format!("touch{n}"),
        k => k.as_str().to_string(),
    };
    let expected_fingers = match kind {
        GestureKind::Touch => n,
        GestureKind::Pinch | GestureKind::Rotate | GestureKind::Pan => 2,
        _ => 1,
    };
    if n != expected_fingers {
        name.push_str(&format!("/{n}f"));
        return name;
    }
    if truth.class.kind() == kind && !truth.hover {
        let wrong = match e.gesture {
            Gesture::Swipe { direction, .. } => truth.direction != Some(direction),
            Gesture::Pinch { scale } => truth.pinch_out != Some(scale > 1.0),
            Gesture::Rotate { angle_deg } => truth
                .angle_deg
                .is_some_and(|a| a.signum() != angle_deg.signum()),
            _ => false,
        };
        if wrong {
            name.push_str("/wrong-direction");
        }
    }
    name
}

/// Runs frames `range` of the session; returns the gestures.
fn run_chunk(
    session: &sim::GestureSession,
    pipeline: &Pipeline,
    range: std::ops::Range<u32>,
) -> Result<Vec<GestureEvent>, EvalError> {
    let scen = &session.scenario;
    let k = scen.rig.intrinsics;
    let mut p = Box::new(pipeline.clone());
    let mut r: Recogniser = Recogniser::new(GestureConfig::default());
    let mut buf = vec![0u16; scen.frame_len()];
    let mut scratch = omnisurf_sim::Scratch::default();
    let mut events: heapless::Vec<TouchEvent, MAX_EVENTS> = heapless::Vec::new();
    let mut gestures: heapless::Vec<GestureEvent, 8> = heapless::Vec::new();
    let mut all = Vec::new();
    let mut last = FrameInfo {
        index: range.start,
        t_us: scen.t_us(range.start),
    };
    for i in range {
        scen.render_frame_with(i, &mut buf, &mut scratch);
        let frame = DepthFrame::new_checked(&buf, k.width, k.height, usize::from(k.width), 1.0)
            .map_err(|e| EvalError::from(e).context(format!("frame {i}")))?;
        let info = FrameInfo {
            index: i,
            t_us: scen.t_us(i),
        };
        events.clear();
        p.process(&frame, info, &mut events)
            .map_err(|e| EvalError::from(e).context(format!("frame {i}")))?;
        gestures.clear();
        r.update(info, &events, &mut gestures);
        all.extend_from_slice(&gestures);
        last = info;
    }
    events.clear();
    p.source_lost(last, &mut events);
    gestures.clear();
    r.update(last, &events, &mut gestures);
    r.finish(last, &mut gestures);
    all.extend_from_slice(&gestures);
    Ok(all)
}

/// Runs the whole session on all cores, cut at instance boundaries.
fn run_session(
    session: &sim::GestureSession,
    pipeline: &Pipeline,
) -> Result<Vec<GestureEvent>, EvalError> {
    let n = session.scenario.len();
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, 8);
    let starts: Vec<u32> = session.truth.iter().map(|t| t.frame_start).collect();
    let mut cuts = vec![0u32];
    for k in 1..threads {
        let want = (u64::from(n) * k as u64 / threads as u64) as u32;
        if let Some(&s) = starts.iter().find(|&&s| s >= want) {
            if s > *cuts.last().unwrap_or(&0) {
                cuts.push(s);
            }
        }
    }
    cuts.push(n);
    let results: Vec<Result<Vec<GestureEvent>, EvalError>> = std::thread::scope(|s| {
        let handles: Vec<_> = cuts
            .windows(2)
            .map(|w| {
                let range = w[0]..w[1];
                s.spawn(move || run_chunk(session, pipeline, range))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err("a worker thread panicked".into()))
            })
            .collect()
    });
    let mut all = Vec::new();
    for r in results {
        all.extend(r?);
    }
    all.sort_by_key(|e| e.frame);
    Ok(all)
}

/// Scores gestures against the truth.
fn score(
    truth: &[GestureTruth],
    gestures: &[GestureEvent],
) -> (
    Vec<ClassFigures>,
    usize,
    BTreeMap<String, BTreeMap<String, usize>>,
) {
    let mut confusion: BTreeMap<String, BTreeMap<String, usize>> = BTreeMap::new();
    let mut correct: BTreeMap<String, usize> = BTreeMap::new();
    let mut wrong: BTreeMap<String, usize> = BTreeMap::new();
    let mut hover_gestures = 0;
    for (i, t) in truth.iter().enumerate() {
        let end = truth.get(i + 1).map_or(u32::MAX, |n| n.frame_start);
        let answers: Vec<&GestureEvent> = gestures
            .iter()
            .filter(|e| e.frame >= t.frame_start && e.frame < end)
            .collect();
        let row = if t.hover {
            "hover".to_string()
        } else {
            t.class.name()
        };
        let cells = confusion.entry(row).or_default();
        if answers.is_empty() {
            *cells.entry("none".into()).or_default() += 1;
        }
        let mut hit = false;
        for e in answers {
            let a = answer(e, t);
            let base = a.split('/').next().unwrap_or("").to_string();
            *cells.entry(a.clone()).or_default() += 1;
            if t.hover {
                hover_gestures += 1;
                *wrong.entry(base).or_default() += 1;
            } else if !hit && a == t.class.name() {
                hit = true;
                *correct.entry(a).or_default() += 1;
            } else {
                *wrong.entry(base).or_default() += 1;
            }
        }
    }
    let classes = GestureClass::ALL
        .iter()
        .map(|c| {
            let name = c.name();
            let instances = truth.iter().filter(|t| t.class == *c && !t.hover).count();
            let ok = correct.get(&name).copied().unwrap_or(0);
            let fp = wrong.get(&name).copied().unwrap_or(0);
            ClassFigures {
                class: name,
                instances,
                correct: ok,
                false_positives: fp,
                precision: if ok + fp == 0 {
                    1.0
                } else {
                    ok as f64 / (ok + fp) as f64
                },
                recall: ok as f64 / instances.max(1) as f64,
            }
        })
        .collect();
    (classes, hover_gestures, confusion)
}

/// Where each gesture was recognised (coloured by kind) over where each
/// instance was performed (grey), in display coordinates.
fn picture(session: &sim::GestureSession, gestures: &[GestureEvent]) -> Canvas {
    let d = session.scenario.rig.display;
    let mut canvas = Canvas::new(
        u32::from(d.width_px),
        u32::from(d.height_px),
        [255, 255, 255],
    );
    for t in &session.truth {
        let mid = (t.frame_start + t.frame_end) / 2;
        for c in session.scenario.truth(mid).contacts {
            canvas.disc(c.u, c.v, 2.0, [190, 190, 190]);
        }
    }
    for e in gestures {
        let k = GestureKind::ALL
            .iter()
            .position(|k| *k == e.kind())
            .unwrap_or(0);
        canvas.disc(e.u, e.v, 4.0, PALETTE[k % PALETTE.len()]);
    }
    canvas
}

/// Calibrates the wall rig, runs [`PER_CLASS`] touching and
/// [`HOVER_PER_CLASS`] hovering instances of every class, and scores them.
pub fn gestures(seed: u64, pictures: &Path) -> Result<GestureEval, EvalError> {
    gestures_with(seed, PER_CLASS, HOVER_PER_CLASS, pictures)
}

/// [`gestures`] with other instance counts.
pub fn gestures_with(
    seed: u64,
    per_class: usize,
    hover_per_class: usize,
    pictures: &Path,
) -> Result<GestureEval, EvalError> {
    std::fs::create_dir_all(pictures).map_err(|e| EvalError::io(pictures, e))?;
    let (wall, report) = calibrated("wall", seed)?;
    let session = sim::sequences(
        &Rig::wall(),
        per_class,
        hover_per_class,
        seed.wrapping_add(2000),
    );
    let gestures = run_session(&session, &wall)?;
    picture(&session, &gestures).save(&pictures.join("eval-gestures.png"))?;
    let (classes, hover_gestures, confusion) = score(&session.truth, &gestures);
    let frames = session.scenario.len();
    Ok(GestureEval {
        seed,
        calibration: (&report).into(),
        frames,
        minutes: f64::from(frames) / 30.0 / 60.0,
        classes,
        hover_instances: session.truth.iter().filter(|t| t.hover).count(),
        hover_gestures,
        confusion,
    })
}

impl GestureEval {
    /// The smallest precision and recall over the classes.
    pub fn worst(&self) -> (f64, f64) {
        let p = self.classes.iter().map(|c| c.precision).fold(1.0, f64::min);
        let r = self.classes.iter().map(|c| c.recall).fold(1.0, f64::min);
        (p, r)
    }

    /// The results as Markdown: per-class figures with the targets, then
    /// the confusion table.
    pub fn table(&self) -> String {
        let mut out = String::from(
            "| gesture | instances | correct | false positives | precision | recall | target |\n|---|---|---|---|---|---|---|\n",
        );
        for c in &self.classes {
            out.push_str(&format!(
                "| {} | {} | {} | {} | {:.3} | {:.3} | ≥ 0.97 / ≥ 0.97 |\n",
                c.class, c.instances, c.correct, c.false_positives, c.precision, c.recall
            ));
        }
        out.push_str(&format!(
            "| hovering 10–40 mm | {} | — | {} gestures fired | — | — | 0 |\n",
            self.hover_instances, self.hover_gestures
        ));
        out.push_str(&format!(
            "\n{} frames ({:.1} min), seed {}.\n\nConfusion (rows: performed, columns: recognised):\n\n",
            self.frames, self.minutes, self.seed
        ));
        let mut cols: Vec<String> = self
            .confusion
            .values()
            .flat_map(|r| r.keys().cloned())
            .collect();
        let order = |s: &String| {
            let base = s.split('/').next().unwrap_or("");
            let k = GestureClass::ALL
                .iter()
                .position(|c| c.name() == base)
                .unwrap_or(usize::MAX);
            (k, s.clone())
        };
        cols.sort_by_key(order);
        cols.dedup();
        let mut rows: Vec<String> = self.confusion.keys().cloned().collect();
        rows.sort_by_key(order);
        out.push_str("| performed |");
        for c in &cols {
            out.push_str(&format!(" {c} |"));
        }
        out.push_str("\n|---|");
        out.push_str(&"---|".repeat(cols.len()));
        out.push('\n');
        for r in rows {
            out.push_str(&format!("| {r} |"));
            for c in &cols {
                let n = self
                    .confusion
                    .get(&r)
                    .and_then(|m| m.get(c))
                    .copied()
                    .unwrap_or(0);
                if n == 0 {
                    out.push_str(" · |");
                } else {
                    out.push_str(&format!(" {n} |"));
                }
            }
            out.push('\n');
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use omnisurf_core::gesture::Fingers;

    fn event(gesture: Gesture, frame: u32, fingers: u8) -> GestureEvent {
        GestureEvent {
            gesture,
            frame,
            t_us: 0,
            start_us: 0,
            sensor: 0,
            u: 0.0,
            v: 0.0,
            fingers: Fingers {
                count: fingers,
                ids: [1, 2, 3, 4, 5],
            },
        }
    }

    fn truth(class: GestureClass, start: u32, hover: bool) -> GestureTruth {
        GestureTruth {
            class,
            hover,
            frame_start: start,
            frame_end: start + 10,
            direction: None,
            pinch_out: Some(true),
            angle_deg: None,
            floor_mm: 0.0,
        }
    }

    #[test]
    fn scoring_counts_hits_misses_extras_and_hover() {
        let truth = [
            truth(GestureClass::Tap, 0, false),
            truth(GestureClass::Touch(3), 100, false),
            truth(GestureClass::Pinch, 200, false),
            truth(GestureClass::Tap, 300, true),
            truth(GestureClass::Tap, 400, false),
        ];
        let gestures = [
            event(Gesture::Tap, 20, 1),
            event(Gesture::Touch { held_us: 0 }, 110, 2),
            event(Gesture::Pinch { scale: 0.5 }, 210, 2),
            event(Gesture::Tap, 310, 1),
        ];
        let (classes, hover, confusion) = score(&truth, &gestures);
        let tap = classes.iter().find(|c| c.class == "tap").unwrap();
        assert_eq!((tap.instances, tap.correct, tap.false_positives), (2, 1, 1));
        assert_eq!(hover, 1);
        let t3 = classes.iter().find(|c| c.class == "touch3").unwrap();
        assert_eq!((t3.correct, t3.recall), (0, 0.0));
        let t2 = classes.iter().find(|c| c.class == "touch2").unwrap();
        assert_eq!(t2.false_positives, 1);
        assert_eq!(confusion["touch3"]["touch2"], 1);
        assert_eq!(confusion["pinch"]["pinch/wrong-direction"], 1);
        assert_eq!(confusion["tap"]["none"], 1);
        assert_eq!(confusion["hover"]["tap"], 1);
    }
}
