//! `omnisurf eval robustness`: both methods on randomised rooms, not one
//! simulator.
//!
//! For N randomised rigs of the lateral method and of each surface type
//! (`omnisurf_sim::random`: floor, wall and table edges in view, objects on
//! the table, a random placement, a Kinect v1 or D4xx-like sensor with
//! correlated noise, jitter, dropout clusters and flying pixels; closed
//! hands pointing one 14–20 mm finger), each rig's calibration session is
//! calibrated exactly as a user would: through `calibrate_surface` or
//! `propose_horizon` and `calibrate_lateral`, given only the recording, the
//! targets and a workspace polygon in display coordinates. A failure is
//! reported with its message. A calibrated rig then runs a randomised
//! session (touches, hovers, taps at 80 and 120 a minute, double taps, fast
//! drags, two hands), scored with the scoring code of `eval surface` and
//! `eval lateral`.
//!
//! Per kind: the share of rigs calibrated, every failure, and each figure's
//! median and worst 5 % over the calibrated rigs (the value that 5 % of the
//! rigs do worse than or equal to, counted from the bad end: with fewer than
//! 20 rigs, the worst rig).

use crate::error::EvalError;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use omnisurf_camera::CameraInfo;
use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::io::FrameInfo;
use omnisurf_core::pipeline::Pipeline;
use omnisurf_replay::{RecordingWriter, Target};
use omnisurf_sim::random::{
    random_lateral_calibration, random_lateral_rig, random_session, random_surface_calibration,
    random_surface_rig, PartKind, RandomRig, SessionPart,
};
use omnisurf_sim::write::{camera_info, replay_targets};
use omnisurf_sim::{Scenario as SimScenario, SurfaceKind, SENSITIVITY_HEIGHTS_MM};
use serde::Serialize;

use crate::eval::{episodes, events_of, localisation, sensitivity, tracks};
use crate::eval_surface::score_session;
use omnisurf_calib::calibrate::{calibrate_lateral, propose_horizon, LateralOptions};
use omnisurf_calib::calibrate_surface::{calibrate_surface, SurfaceCalibrated, SurfaceOptions};
use omnisurf_frames::{Frames, ReadError};
use omnisurf_picture::depth_image;
use omnisurf_runtime::scenarios::from_sim;

mod lateral;
mod surface;

use lateral::lateral_rig_outcome;
use surface::surface_rig_outcome;

/// Frames of the empty surface at the start of each calibration session
/// (the calibration's default, as a user would record).
const EMPTY_FRAMES: u32 = 30;
/// Seconds of the scored session per rig.
const SESSION_S: f32 = 15.0;

/// What to run.
#[derive(Debug, Clone)]
pub struct RobustOptions {
    /// Rigs per kind (lateral, and each surface type).
    pub rigs: usize,
    /// Seed of everything.
    pub seed: u64,
    /// Directory for the report, the pictures and the recordings.
    pub out: PathBuf,
    /// Write each rig's calibration session as a user would have it.
    pub keep_recordings: bool,
    /// Surface types (default all).
    pub surfaces: Vec<SurfaceKind>,
    /// Run the lateral rigs.
    pub lateral: bool,
    /// Leave out some of what makes the rigs hard (`room`, `objects`,
    /// `noise`; see `RandomRig::without`).
    pub without: Vec<String>,
}

/// One rig's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct RigOutcome {
    /// "lateral" or the surface type.
    pub kind: String,
    /// Index within its kind.
    pub index: usize,
    /// The rig's seed.
    pub seed: u64,
    /// What was drawn.
    pub description: String,
    /// Whether calibration succeeded.
    pub calibrated: bool,
    /// The calibration's (or session's) error message.
    pub failure: Option<String>,
    /// The calibration's report.
    pub calibration: Option<String>,
    /// Figures of the session, by name.
    pub figures: BTreeMap<String, f64>,
    /// Wall-clock seconds the rig took.
    pub seconds: f64,
    /// Of which calibrating (rendering its session included).
    pub calibration_seconds: f64,
}

/// A figure over the rigs of a kind.
#[derive(Debug, Clone, Serialize)]
pub struct FigureSummary {
    /// Name.
    pub figure: String,
    /// Whether higher values are better.
    pub higher_is_better: bool,
    /// Rigs with a value.
    pub rigs: usize,
    /// Median over them.
    pub median: f64,
    /// Worst 5 %.
    pub worst_5pct: f64,
    /// Index of the worst rig.
    pub worst_rig: usize,
}

/// One kind's summary.
#[derive(Debug, Clone, Serialize)]
pub struct KindSummary {
    /// "lateral" or the surface type.
    pub kind: String,
    /// Rigs run.
    pub rigs: usize,
    /// Rigs calibrated.
    pub calibrated: usize,
    /// Share calibrated.
    pub calibrated_share: f64,
    /// Every failure: "rig i: message".
    pub failures: Vec<String>,
    /// Figures.
    pub figures: Vec<FigureSummary>,
}

/// The whole evaluation.
#[derive(Debug, Clone, Serialize)]
pub struct RobustEval {
    /// Seed.
    pub seed: u64,
    /// Rigs per kind.
    pub rigs_per_kind: usize,
    /// Per kind.
    pub kinds: Vec<KindSummary>,
    /// Every rig.
    pub rigs: Vec<RigOutcome>,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// Figures and whether higher is better.
const LATERAL_FIGURES: [(&str, bool); 8] = [
    ("localisation error px", false),
    ("episode F1", true),
    ("sensitivity mm", false),
    ("false touches per min hovering", false),
    ("release frames", false),
    ("start latency frames", false),
    ("taps 120/min 1-2 cm separate", true),
    ("calibration H RMS px", false),
];
const SURFACE_FIGURES: [(&str, bool); 7] = [
    ("F1 seen fingertips", true),
    ("hovers >= 10 mm called touch", false),
    ("error mean mm", false),
    ("episode F1", true),
    ("taps 120/min 1-2 cm separate", true),
    ("calibration fit RMS mm", false),
    ("calibration H RMS px", false),
];

fn rig_seed(seed: u64, kind: &str, i: usize) -> u64 {
    let mut h = seed ^ 0x0B05_7000_0000_0000;
    for b in kind.bytes() {
        h = h.wrapping_mul(0x100_0000_01B3) ^ u64::from(b);
    }
    h.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (i as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
}

/// Frames of a simulated scenario, rendered when read (one at a time).
struct Rendered<'a> {
    scenario: &'a SimScenario,
    camera: CameraInfo,
    scratch: omnisurf_sim::Scratch,
}

impl<'a> Rendered<'a> {
    fn new(scenario: &'a SimScenario) -> Self {
        Self {
            scenario,
            camera: camera_info(&scenario.rig),
            scratch: omnisurf_sim::Scratch::default(),
        }
    }
}

impl Frames for Rendered<'_> {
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
        self.scenario.render_frame_with(i, buf, &mut self.scratch);
        Ok(FrameInfo {
            index: i,
            t_us: self.scenario.t_us(i),
        })
    }
}

/// The workspace a user gives: the rig's workspace polygon in display
/// coordinates (they measured it on their display).
fn workspace_uv(r: &RandomRig) -> Vec<(f32, f32)> {
    r.rig
        .workspace
        .iter()
        .map(|p| r.rig.display.to_uv(p[0], p[1]))
        .collect()
}

/// Writes a calibration session as a user would have it: `rec/` (camera,
/// frames, no truth), `targets.csv`, `workspace.txt`.
fn keep_recording(
    scen: &SimScenario,
    targets: &[Target],
    workspace: &[(f32, f32)],
    dir: &Path,
) -> Result<(), EvalError> {
    let rec = dir.join("rec");
    let mut writer = RecordingWriter::create(&rec, &camera_info(&scen.rig))?;
    let mut scratch = omnisurf_sim::Scratch::default();
    let mut buf = vec![0u16; scen.frame_len()];
    for i in 0..scen.len() {
        scen.render_frame_with(i, &mut buf, &mut scratch);
        writer.write_frame(&buf, scen.t_us(i))?;
    }
    writer.finish()?;
    omnisurf_replay::write_targets(&dir.join("targets.csv"), targets)?;
    let ws: Vec<String> = workspace
        .iter()
        .map(|(u, v)| format!("{u:.1},{v:.1}"))
        .collect();
    std::fs::write(dir.join("workspace.txt"), ws.join(";") + "\n")
        .map_err(|e| EvalError::io(dir, e))
}

/// Taps of the 120/min, 1–2 cm trains reported as touches of their own: a
/// tap counts when a touch starts during it (from 2 frames before its
/// contact to 3 after) within 40 mm of it.
fn separate_taps(
    scen: &SimScenario,
    parts: &[SessionPart],
    events: &[TouchEvent],
    mm_per_px: f32,
) -> Option<f64> {
    let (mut taps, mut separate) = (0u32, 0u32);
    for p in parts {
        let PartKind::Taps {
            per_min, lift_mm, ..
        } = p.kind
        else {
            continue;
        };
        if per_min < 100.0 || lift_mm > 25.0 {
            continue;
        }
        let mut was = false;
        let mut onset: Option<(u32, f32, f32)> = None;
        for i in p.frames.0..=p.frames.1 {
            let truth = scen.truth(i);
            let c = truth.contacts.iter().find(|c| c.finger == p.fingers.0);
            let touching = c.is_some_and(|c| c.touching);
            if touching && !was {
                if let Some(c) = c.filter(|c| c.in_workspace) {
                    onset = Some((i, c.u, c.v));
                }
            }
            if !touching && was {
                if let Some((first, u, v)) = onset.take() {
                    taps += 1;
                    let hit = events.iter().any(|e| {
                        e.phase == Phase::Start
                            && e.frame + 2 >= first
                            && e.frame <= i + 3
                            && (e.u - u).hypot(e.v - v) * mm_per_px <= 40.0
                    });
                    separate += u32::from(hit);
                }
            }
            was = touching;
        }
    }
    (taps > 0).then(|| f64::from(separate) / f64::from(taps))
}

/// The depth of a calibration session's first target hold (the room, the
/// objects and the hand), as `DIR/NAME-calibration.png`.
fn calibration_picture(scen: &SimScenario, dir: &Path, name: &str) -> Result<(), EvalError> {
    let Some(t) = scen.targets.first() else {
        return Ok(());
    };
    let mut buf = vec![0u16; scen.frame_len()];
    scen.render_frame(t.frame_start, &mut buf);
    let k = &scen.rig.intrinsics;
    let range = if scen.rig.pose.pitch_deg < 10.0 {
        (300.0, 4000.0)
    } else {
        (400.0, 2600.0)
    };
    depth_image(
        &buf,
        u32::from(k.width),
        u32::from(k.height),
        scen.rig.depth_unit_mm,
        range,
    )
    .save(&dir.join(format!("{name}-calibration.png")))
    .map_err(EvalError::from)
}

/// Copies the pictures of each kind's worst rig (by its first figure, or
/// its first failed rig) to `pictures/worst-KIND-*.png`.
fn worst_pictures(out: &Path, kinds: &[KindSummary], rigs: &[RigOutcome]) {
    let pictures = out.join("pictures");
    for k in kinds {
        let worst = k.figures.first().map(|f| f.worst_rig).or_else(|| {
            rigs.iter()
                .find(|o| o.kind == k.kind && !o.calibrated)
                .map(|o| o.index)
        });
        let Some(i) = worst else { continue };
        let Some(rig) = rigs.iter().find(|o| o.kind == k.kind && o.index == i) else {
            continue;
        };
        let name = format!("{}-{i}", k.kind);
        let mut sources = vec![(
            pictures.join(format!("{name}-calibration.png")),
            "calibration",
        )];
        if k.kind == "lateral" {
            sources.push((pictures.join(&name).join("tracks.png"), "tracks"));
            sources.push((
                pictures.join(&name).join("eval-localisation.png"),
                "localisation",
            ));
        } else {
            sources.push((
                pictures.join(format!(
                    "surface-{}-random-{}-detections.png",
                    k.kind, rig.seed
                )),
                "detections",
            ));
        }
        for (src, what) in sources {
            if src.exists() {
                let _ = std::fs::copy(&src, pictures.join(format!("worst-{}-{what}.png", k.kind)));
            }
        }
    }
}

fn summarise(kind: &str, outcomes: &[&RigOutcome], figures: &[(&str, bool)]) -> KindSummary {
    let calibrated = outcomes.iter().filter(|o| o.calibrated).count();
    let failures = outcomes
        .iter()
        .filter_map(|o| o.failure.as_ref().map(|f| format!("rig {}: {f}", o.index)))
        .collect();
    let figures = figures
        .iter()
        .filter_map(|&(name, higher)| {
            let mut v: Vec<(f64, usize)> = outcomes
                .iter()
                .filter_map(|o| o.figures.get(name).map(|&x| (x, o.index)))
                .filter(|(x, _)| x.is_finite())
                .collect();
            if v.is_empty() {
                return None;
            }
            // Worst first.
            v.sort_by(|a, b| {
                if higher {
                    a.0.total_cmp(&b.0)
                } else {
                    b.0.total_cmp(&a.0)
                }
            });
            let n = v.len();
            let worst = v[((0.05 * n as f64).ceil() as usize).clamp(1, n) - 1].0;
            let mut sorted: Vec<f64> = v.iter().map(|x| x.0).collect();
            sorted.sort_by(f64::total_cmp);
            let median = if n % 2 == 1 {
                sorted[n / 2]
            } else {
                0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
            };
            Some(FigureSummary {
                figure: name.into(),
                higher_is_better: higher,
                rigs: n,
                median,
                worst_5pct: worst,
                worst_rig: v[0].1,
            })
        })
        .collect();
    KindSummary {
        kind: kind.into(),
        rigs: outcomes.len(),
        calibrated,
        calibrated_share: calibrated as f64 / outcomes.len().max(1) as f64,
        failures,
        figures,
    }
}

/// Runs the evaluation on all cores (one rig per core at a time).
pub fn robustness(options: &RobustOptions) -> Result<RobustEval, EvalError> {
    let t0 = Instant::now();
    if let Some(w) = options
        .without
        .iter()
        .find(|w| !["room", "objects", "noise"].contains(&w.as_str()))
    {
        return Err(format!("--without: `{w}` is none of room, objects, noise").into());
    }
    let out = &options.out;
    std::fs::create_dir_all(out.join("pictures")).map_err(|e| EvalError::io(out, e))?;
    #[derive(Clone, Copy)]
    enum Job {
        Lateral(usize),
        Surface(SurfaceKind, usize),
    }
    let mut jobs = Vec::new();
    for i in 0..options.rigs {
        if options.lateral {
            jobs.push(Job::Lateral(i));
        }
        for &k in &options.surfaces {
            jobs.push(Job::Surface(k, i));
        }
    }
    let without: Vec<&str> = options.without.iter().map(String::as_str).collect();
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, RigOutcome)>> = Mutex::new(Vec::new());
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, 8)
        .min(jobs.len().max(1));
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let j = next.fetch_add(1, Ordering::Relaxed);
                let Some(&job) = jobs.get(j) else {
                    break;
                };
                let o = match job {
                    Job::Lateral(i) => lateral_rig_outcome(
                        i,
                        rig_seed(options.seed, "lateral", i),
                        out,
                        options.keep_recordings,
                        &without,
                    ),
                    Job::Surface(k, i) => surface_rig_outcome(
                        k,
                        i,
                        rig_seed(options.seed, k.name(), i),
                        out,
                        options.keep_recordings,
                        &without,
                    ),
                };
                eprintln!(
                    "{}-{}: {} in {:.1} s (calibration {:.1} s){}",
                    o.kind,
                    o.index,
                    if o.calibrated {
                        "calibrated"
                    } else {
                        "NOT calibrated"
                    },
                    o.seconds,
                    o.calibration_seconds,
                    o.failure
                        .as_ref()
                        .map(|f| format!(" — {f}"))
                        .unwrap_or_default()
                );
                if let Ok(mut r) = results.lock() {
                    r.push((j, o));
                }
            });
        }
    });
    let mut rigs = results.into_inner().map_err(|_| "a worker panicked")?;
    rigs.sort_by_key(|(j, _)| *j);
    let rigs: Vec<RigOutcome> = rigs.into_iter().map(|(_, o)| o).collect();
    let mut kinds = Vec::new();
    if options.lateral {
        let of: Vec<&RigOutcome> = rigs.iter().filter(|o| o.kind == "lateral").collect();
        kinds.push(summarise("lateral", &of, &LATERAL_FIGURES));
    }
    for k in &options.surfaces {
        let of: Vec<&RigOutcome> = rigs.iter().filter(|o| o.kind == k.name()).collect();
        kinds.push(summarise(k.name(), &of, &SURFACE_FIGURES));
    }
    worst_pictures(out, &kinds, &rigs);
    Ok(RobustEval {
        seed: options.seed,
        rigs_per_kind: options.rigs,
        kinds,
        rigs,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

impl RobustEval {
    /// The results as Markdown.
    pub fn table(&self) -> String {
        let mut s = format!(
            "Robustness: {} randomised rigs per kind, seed {}, {:.0} s\n\n| kind | calibrated | figure | median | worst 5 % (rig) |\n|---|---|---|---|---|\n",
            self.rigs_per_kind, self.seed, self.seconds
        );
        for k in &self.kinds {
            let cal = format!(
                "{} / {} ({:.0} %)",
                k.calibrated,
                k.rigs,
                100.0 * k.calibrated_share
            );
            if k.figures.is_empty() {
                s += &format!("| {} | {cal} | (no calibrated rig) | | |\n", k.kind);
            }
            for (i, f) in k.figures.iter().enumerate() {
                s += &format!(
                    "| {} | {} | {} ({} rigs) | {:.3} | {:.3} ({}) |\n",
                    if i == 0 { k.kind.as_str() } else { "" },
                    if i == 0 { cal.as_str() } else { "" },
                    f.figure,
                    f.rigs,
                    f.median,
                    f.worst_5pct,
                    f.worst_rig
                );
            }
        }
        s += "\nFailures:\n";
        let mut any = false;
        for k in &self.kinds {
            for f in &k.failures {
                any = true;
                s += &format!("- {} {f}\n", k.kind);
            }
        }
        if !any {
            s += "- none\n";
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig(index: usize, f1: Option<f64>, failure: Option<&str>) -> RigOutcome {
        RigOutcome {
            kind: "flat".into(),
            index,
            seed: index as u64,
            description: String::new(),
            calibrated: failure.is_none(),
            failure: failure.map(String::from),
            calibration: None,
            figures: f1
                .map(|v| BTreeMap::from([("F1 seen fingertips".to_string(), v)]))
                .unwrap_or_default(),
            seconds: 0.0,
            calibration_seconds: 0.0,
        }
    }

    #[test]
    fn summaries_take_the_median_and_the_worst_from_the_bad_end() {
        let rigs = [
            rig(0, Some(0.9), None),
            rig(1, Some(0.5), None),
            rig(2, None, Some("calibration: no")),
            rig(3, Some(0.7), None),
        ];
        let refs: Vec<&RigOutcome> = rigs.iter().collect();
        let s = summarise("flat", &refs, &SURFACE_FIGURES);
        assert_eq!((s.rigs, s.calibrated), (4, 3));
        assert_eq!(s.failures, vec!["rig 2: calibration: no".to_string()]);
        let f = &s.figures[0];
        assert_eq!(f.figure, "F1 seen fingertips");
        assert!((f.median - 0.7).abs() < 1e-12);
        assert!((f.worst_5pct - 0.5).abs() < 1e-12 && f.worst_rig == 1);
        // Lower is better: the worst is the largest.
        let mut r = rig(4, None, None);
        r.figures.insert("error mean mm".into(), 9.0);
        let mut q = rig(5, None, None);
        q.figures.insert("error mean mm".into(), 2.0);
        let s = summarise("flat", &[&r, &q], &SURFACE_FIGURES);
        let f = &s.figures[0];
        assert_eq!(f.figure, "error mean mm");
        assert!((f.worst_5pct - 9.0).abs() < 1e-12 && (f.median - 5.5).abs() < 1e-12);
    }

    #[test]
    fn rig_seeds_differ_by_kind_and_index() {
        let a = rig_seed(1, "flat", 0);
        assert_ne!(a, rig_seed(1, "flat", 1));
        assert_ne!(a, rig_seed(1, "curved", 0));
        assert_ne!(a, rig_seed(2, "flat", 0));
        assert_eq!(a, rig_seed(1, "flat", 0));
    }
}
