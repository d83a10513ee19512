//! Guided calibration: the steps a user goes through on the page, one at
//! a time, with an undo. The console does not calibrate: it records every
//! frame of the session to disk as `omnisurf record` would and decides
//! which frames are the holds of the targets; at the end it calls the
//! calibration library's `calibrate_lateral` or `calibrate_surface` on that
//! recording, exactly as `omnisurf calibrate` does, and saves the file with
//! the recording and the targets CSV beside it, so the offline command
//! refits the same file.
//!
//! Step 1 differs by method: lateral, a fingertip moves over the surface
//! (for P and L) until Done; surface, the first `empty_frames` frames of
//! the empty surface are recorded (the recording's empty frames that
//! `calibrate_surface` reads), step 2 follows by itself and the empty
//! surface is fitted at once by the library's `fit_empty_surface` (what
//! `calibrate_surface` begins with), its error map served to the page.
//! Step 2 and on are the same for both.
//!
//! A hold is found from the depth alone (there is no calibration yet): a
//! hand is down when enough pixels are nearer than the empty surface
//! (the per-pixel median of step 1), and it dwells while the centre of
//! those pixels (surface method: and their mean height) stay still.
//! `dwell_frames` still frames in a row are a
//! hold; a hand that moves or lifts before is refused as too short. Whether
//! the touch was on the target can only be judged once H is fitted: the
//! fit's residual per target says it, and undo takes a bad one back.

use std::path::{Path, PathBuf};

use serde::Serialize;

use omnisurf_calib::bspline_fit::FitOptions;
use omnisurf_calib::calib_file::CalibrationFile;
use omnisurf_calib::calibrate::{calibrate_lateral, propose_horizon, LateralOptions};
use omnisurf_calib::calibrate_surface::{
    calibrate_surface, fit_empty_surface, ModelChoice, SurfaceOptions,
};
use omnisurf_calib::targets::{TargetTouch, TouchList};
use omnisurf_camera::CameraInfo;
use omnisurf_replay::{Recording, RecordingWriter, Target};

/// A hand is this much nearer than the empty surface (mm) where it is.
const NEAR_MM: f32 = 40.0;
/// Fewest such pixels that are a hand rather than noise.
const MIN_HAND_PIXELS: usize = 300;
/// The hand's centre moving less than this (pixels a frame) is still...
const STILL_PX: f32 = 1.0;
/// ... and, surface method, its mean height over the surface changing less
/// than this (mm a frame): a hand coming down straight under the camera
/// keeps its centre. (A lateral camera looks along the surface: the
/// hand's depth there is no height, and coming down moves its centre.)
const STILL_MM: f32 = 2.0;
/// A still run this long that ends before the dwell is said to be too short
/// (shorter ones are a hand passing by).
const MIN_REFUSED: usize = 3;
/// Frames of step 1 kept for the median of the surface without the hand.
const REFERENCE_FRAMES: usize = 31;

/// The detection method calibrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum GuideMethod {
    /// TR-459: the camera looks along a flat surface.
    Lateral,
    /// Omni-surface: the camera looks at a surface of any shape.
    Surface,
}

impl GuideMethod {
    /// As `--mode` spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lateral => "lateral",
            Self::Surface => "surface",
        }
    }
}

/// What the guide was given on the command line.
#[derive(Debug, Clone)]
pub struct GuideOptions {
    /// The method calibrated.
    pub method: GuideMethod,
    /// Surface: frames of the empty surface recorded in step 1 (as
    /// `calibrate --empty-frames`).
    pub empty_frames: usize,
    /// The targets, display pixels, in the order they are shown.
    pub targets: Vec<(f32, f32)>,
    /// The calibration file to write; the recording and targets CSV go beside it.
    pub out: PathBuf,
    /// Still frames that make a hold.
    pub dwell_frames: usize,
    /// τa, τc: usable depth range, mm (as `calibrate --depth-range`).
    pub depth_range_mm: (f32, f32),
    /// Surface: E, the RMS error the B-spline fit must reach, mm (as
    /// `calibrate --max-rms`).
    pub max_rms_mm: f64,
    /// Surface: the model kept (as `calibrate --model`).
    pub model: ModelChoice,
}

/// Parses `--targets-at`: display points `u,v;u,v;...`, or `@FILE`, a
/// file of them (one or more per line, `;` between; `#` starts a comment),
/// for the marks of a robot cell measured once.
pub fn parse_targets(s: &str) -> Result<Vec<(f32, f32)>, TargetsError> {
    let Some(path) = s.strip_prefix('@') else {
        return points(s).map_err(|p| TargetsError::Point(p.to_owned()));
    };
    let text = std::fs::read_to_string(path).map_err(|error| TargetsError::Read {
        path: path.to_owned(),
        error,
    })?;
    let mut all = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("");
        all.extend(points(line).map_err(|p| TargetsError::Line {
            path: path.to_owned(),
            line: i + 1,
            point: p.to_owned(),
        })?);
    }
    if all.is_empty() {
        return Err(TargetsError::Empty(path.to_owned()));
    }
    Ok(all)
}

/// Why [`parse_targets`] refused `--targets-at`.
#[derive(Debug)]
#[non_exhaustive]
pub enum TargetsError {
    /// A point given inline is not `u,v`; the point.
    Point(String),
    /// The file of targets cannot be read.
    Read {
        /// The file, as given.
        path: String,
        /// Why.
        error: std::io::Error,
    },
    /// A point in the file is not `u,v`; displays as
    /// `<path>:<line>: ...`.
    Line {
        /// The file, as given.
        path: String,
        /// The line, from 1.
        line: usize,
        /// The point.
        point: String,
    },
    /// The file holds no targets; the file.
    Empty(String),
}

impl std::fmt::Display for TargetsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Point(p) => write!(f, "--targets-at: `{p}` is not u,v (display pixels)"),
            Self::Read { path, error } => write!(f, "--targets-at: cannot read {path}: {error}"),
            Self::Line { path, line, point } => {
                write!(f, "{path}:{line}: `{point}` is not u,v (display pixels)")
            }
            Self::Empty(path) => write!(f, "{path}: no targets (u,v per line)"),
        }
    }
}

impl std::error::Error for TargetsError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Read { error, .. } => Some(error),
            _ => None,
        }
    }
}

/// `u,v;u,v;...`: display points; the first that is not one is refused.
fn points(s: &str) -> Result<Vec<(f32, f32)>, &str> {
    s.split(';')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .map(|p| {
            let number = |x: &str| {
                x.trim()
                    .parse::<f32>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or(p)
            };
            match p.split(',').collect::<Vec<_>>().as_slice() {
                [u, v] => Ok((number(u)?, number(v)?)),
                _ => Err(p),
            }
        })
        .collect()
}

/// The files of a session, all named from `--out`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionFiles {
    /// The calibration file.
    pub calib: PathBuf,
    /// The session's recording directory.
    pub recording: PathBuf,
    /// The targets CSV.
    pub targets: PathBuf,
}

impl SessionFiles {
    /// `DIR/NAME.toml` gives `DIR/NAME-session/` and `DIR/NAME-targets.csv`.
    pub fn of(out: &Path) -> Self {
        let stem = out
            .file_stem()
            .map_or("calib".into(), |s| s.to_string_lossy().into_owned());
        Self {
            calib: out.to_path_buf(),
            recording: out.with_file_name(format!("{stem}-session")),
            targets: out.with_file_name(format!("{stem}-targets.csv")),
        }
    }
}

/// Where the session is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Step {
    /// Not started.
    Idle,
    /// Step 1: lateral, the fingertip moves over the surface (for P and
    /// L); surface, the empty surface is recorded.
    Surface,
    /// Step 2: the targets, one at a time.
    Targets,
    /// Step 4: fitting (in the background).
    Fitting,
    /// Step 4: fitted, the checks shown.
    Fitted,
    /// Step 5: saved.
    Saved,
}

/// What the page asks of the guide.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GuideCommand {
    /// Start a session (step 1).
    Start,
    /// Step 1 is done.
    Done,
    /// Take the last step back.
    Undo,
    /// Save the fitted calibration (step 5).
    Save,
    /// Lateral, step 2 or fitted: L and τh moved on the page (dragged or
    /// moved a row with the arrow keys), used for the fit in place of the
    /// proposal (a fit made already is made again).
    Horizon {
        /// Rows of L at the image's first and last columns (inside the
        /// image: the message's parser checked).
        line: [f32; 2],
        /// τh.
        rows: u16,
    },
}

/// One target's check after the fit.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TargetCheck {
    /// The target, display pixels.
    pub target: [f32; 2],
    /// Its hold, frames of the session's recording.
    pub frames: [u32; 2],
    /// |H(touch) - target|, display pixels (none: no touch found).
    pub residual_px: Option<f32>,
    /// Left out of H.
    pub outlier: bool,
}

/// The fit's figures, as the page shows them.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FitView {
    /// RMS of H over the targets used, display pixels.
    pub homography_rms_px: f32,
    /// Targets used of those given.
    pub targets_used: usize,
    /// Per target.
    pub checks: Vec<TargetCheck>,
    /// The rest of the fit's report, lines as `omnisurf calibrate` prints
    /// them (lateral: the zone, P and Q; surface: the region, the fit, the
    /// noise, τ, H and Q).
    pub report: Vec<String>,
}

/// The guide's state for the page.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct GuideView {
    /// The method calibrated.
    pub method: GuideMethod,
    /// Surface: the empty frames step 1 records.
    pub empty_frames: usize,
    /// Surface: the fit of the empty surface after step 1, as lines (or
    /// why it failed).
    pub empty_fit: Vec<String>,
    /// Surface: the number of the fit's error map served at
    /// `/api/fit.png` (a new number, a new picture), none before step 1's fit.
    pub picture: Option<u32>,
    /// The step.
    pub step: Step,
    /// Frames recorded in this session.
    pub frames: usize,
    /// All targets, display pixels.
    pub targets: Vec<[f32; 2]>,
    /// Targets held.
    pub held: usize,
    /// The ring: share of the dwell done.
    pub dwell: f32,
    /// Whether the hand must lift before the next hold counts.
    pub lift: bool,
    /// What the page says now.
    pub message: String,
    /// L and τh proposed at the end of step 1, or as moved on the page.
    pub proposed: Option<([[f32; 2]; 2], u16)>,
    /// Whether L and τh were moved on the page (then the fit uses them,
    /// not a proposal from the whole recording).
    pub horizon_moved: bool,
    /// The fit, once made.
    pub fit: Option<FitView>,
    /// File names written (names only, never paths).
    pub saved: Vec<String>,
}

/// A fitted calibration, kept until it is saved.
pub struct Fitted {
    file: CalibrationFile,
    view: FitView,
    /// Lateral: the L and τh it used.
    horizon: Option<([[f32; 2]; 2], u16)>,
}

/// Surface: the fit of the empty surface after step 1.
pub struct EmptyFit {
    /// As the page shows it.
    lines: Vec<String>,
    /// Its error map, PNG.
    picture: Vec<u8>,
}

/// Surface: where the fit of the empty surface is.
enum EmptyFitState {
    /// Not asked for (lateral, or step 1 not done).
    None,
    /// Step 1 is done: to be fitted.
    Wanted,
    /// Being fitted.
    Running,
    /// Fitted (its number), or failed.
    Done(u32, Result<EmptyFit, FitError>),
}

/// What a fit job gives back.
pub enum FitResult {
    /// The empty surface, after step 1.
    EmptySurface(Result<EmptyFit, FitError>),
    /// The calibration, after the last target.
    Calibration(Result<Fitted, FitError>),
}

/// The session: recording, holds and the step.
pub struct Guide {
    options: GuideOptions,
    files: SessionFiles,
    camera: CameraInfo,
    step: Step,
    writer: Option<RecordingWriter>,
    recorded: usize,
    /// Frames of step 1 sampled for the reference, then the reference.
    samples: Vec<Vec<u16>>,
    reference: Vec<u16>,
    holds: Vec<Target>,
    dwell: Dwell,
    message: String,
    proposed: Option<([[f32; 2]; 2], u16)>,
    /// L and τh were moved on the page.
    horizon_moved: bool,
    fitted: Option<Fitted>,
    fit_running: bool,
    empty_fit: EmptyFitState,
    /// Empty surfaces fitted in this run (numbers their pictures).
    empty_fits: u32,
    saved: Vec<String>,
}

/// The hold being made.
#[derive(Debug, Default, Clone, Copy)]
struct Dwell {
    /// Still frames in a row so far, and the first of them.
    run: usize,
    start: usize,
    /// The hand's centre and mean height in the last frame it was seen.
    centre: Option<(f32, f32, f32)>,
    /// The hand must be lifted first (after a hold).
    lift: bool,
}

/// Why [`Guide::new`] refused its options.
#[derive(Debug)]
#[non_exhaustive]
pub enum GuideOptionsError {
    /// Fewer than the 5 targets H needs; the number given.
    TooFewTargets(usize),
    /// The surface method with no frame of the empty surface.
    NoEmptyFrames,
}

impl std::fmt::Display for GuideOptionsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::TooFewTargets(n) => {
                write!(f, "--targets-at: {n} targets given; H needs 5 at least")
            }
            Self::NoEmptyFrames => {
                f.write_str("--empty-frames: the surface method needs one at least")
            }
        }
    }
}

impl std::error::Error for GuideOptionsError {}

impl Guide {
    /// A guide for `camera`; nothing is written until the session starts.
    pub fn new(options: GuideOptions, camera: &CameraInfo) -> Result<Self, GuideOptionsError> {
        if options.targets.len() < 5 {
            return Err(GuideOptionsError::TooFewTargets(options.targets.len()));
        }
        if options.method == GuideMethod::Surface && options.empty_frames == 0 {
            return Err(GuideOptionsError::NoEmptyFrames);
        }
        let files = SessionFiles::of(&options.out);
        let method = options.method;
        Ok(Self {
            options,
            files,
            camera: camera.clone(),
            step: Step::Idle,
            writer: None,
            recorded: 0,
            samples: Vec::new(),
            reference: Vec::new(),
            holds: Vec::new(),
            dwell: Dwell::default(),
            message: match method {
                GuideMethod::Lateral => {
                    "press Start: step 1, move a fingertip over the whole surface, touching it"
                        .into()
                }
                GuideMethod::Surface => {
                    "clear the surface, then press Start: step 1 records it empty".into()
                }
            },
            proposed: None,
            horizon_moved: false,
            fitted: None,
            fit_running: false,
            empty_fit: EmptyFitState::None,
            empty_fits: 0,
            saved: Vec::new(),
        })
    }

    /// The step.
    pub fn step(&self) -> Step {
        self.step
    }

    /// The target shown now (index, display pixels), in step 2.
    pub fn shown(&self) -> Option<(usize, (f32, f32))> {
        let k = self.holds.len();
        match self.step {
            Step::Targets => self.options.targets.get(k).map(|&t| (k, t)),
            _ => None,
        }
    }

    /// The files this session writes.
    pub fn files(&self) -> &SessionFiles {
        &self.files
    }

    /// The state for the page.
    pub fn view(&self) -> GuideView {
        GuideView {
            method: self.options.method,
            empty_frames: self.options.empty_frames,
            empty_fit: match &self.empty_fit {
                EmptyFitState::None => Vec::new(),
                EmptyFitState::Wanted | EmptyFitState::Running => {
                    vec!["fitting the empty surface".into()]
                }
                EmptyFitState::Done(_, Ok(fit)) => fit.lines.clone(),
                EmptyFitState::Done(_, Err(e)) => vec![format!(
                    "the empty surface cannot be fitted: {e}; Undo to record it again"
                )],
            },
            picture: match &self.empty_fit {
                EmptyFitState::Done(n, Ok(_)) => Some(*n),
                _ => None,
            },
            step: self.step,
            frames: self.recorded,
            targets: self.options.targets.iter().map(|&(u, v)| [u, v]).collect(),
            held: self.holds.len(),
            dwell: self.dwell.run as f32 / self.options.dwell_frames.max(1) as f32,
            lift: self.dwell.lift,
            message: self.message.clone(),
            proposed: self.proposed,
            horizon_moved: self.horizon_moved,
            fit: self.fitted.as_ref().map(|f| f.view.clone()),
            saved: self.saved.clone(),
        }
    }

    /// Surface: the error map (PNG) of the empty surface's fit, once made.
    pub fn picture(&self) -> Option<&[u8]> {
        match &self.empty_fit {
            EmptyFitState::Done(_, Ok(fit)) => Some(&fit.picture),
            _ => None,
        }
    }

    /// The offline command that refits the saved session to the same file.
    pub fn refit_command(&self) -> String {
        let f = &self.files;
        let o = &self.options;
        let empty = match o.method {
            GuideMethod::Lateral => String::new(),
            GuideMethod::Surface => {
                let defaults = SurfaceOptions::default();
                let mut s = format!(" --empty-frames {}", o.empty_frames);
                if o.max_rms_mm != defaults.fit.max_rms_mm {
                    s += &format!(" --max-rms {}", o.max_rms_mm);
                }
                if o.model == ModelChoice::Background {
                    s += " --model background";
                }
                s
            }
        };
        let [near, far] = [self.options.depth_range_mm.0, self.options.depth_range_mm.1];
        let mut range = match self.options.method {
            GuideMethod::Lateral if (near, far) != (500.0, 2000.0) => {
                format!(" --depth-range {near},{far}")
            }
            _ => String::new(),
        };
        if let Some(([[u1, v1], [u2, v2]], rows)) = self.moved_horizon() {
            range += &format!(" --horizon {u1},{v1},{u2},{v2} --zone-rows {rows}");
        }
        format!(
            "omnisurf calibrate --mode {} --source replay:{} --targets {}{empty}{range} --out FILE",
            self.options.method.name(),
            f.recording.display(),
            f.targets.display()
        )
    }

    /// L and τh as moved on the page, if they were.
    fn moved_horizon(&self) -> Option<([[f32; 2]; 2], u16)> {
        self.proposed.filter(|_| self.horizon_moved)
    }

    /// One frame of the source: recorded while a session runs, and looked
    /// at for a hold in step 2.
    pub fn frame(&mut self, pixels: &[u16], t_us: u64) -> Result<(), GuideError> {
        let Some(writer) = self.writer.as_mut() else {
            return Ok(());
        };
        if matches!(self.step, Step::Fitting | Step::Fitted | Step::Saved) {
            return Ok(());
        }
        writer
            .write_frame(pixels, t_us)
            .map_err(GuideError::Recording)?;
        let index = self.recorded;
        self.recorded += 1;
        match (self.step, self.options.method) {
            // Every fourth frame, so the median spans the last four seconds
            // of the step, a moving hand in few of them.
            (Step::Surface, GuideMethod::Lateral) if index.is_multiple_of(4) => {
                if self.samples.len() == REFERENCE_FRAMES {
                    self.samples.remove(0);
                }
                self.samples.push(pixels.to_vec());
            }
            // The empty frames, every one; step 2 follows the last.
            (Step::Surface, GuideMethod::Surface) => {
                if index.is_multiple_of(self.options.empty_frames.div_ceil(REFERENCE_FRAMES)) {
                    self.samples.push(pixels.to_vec());
                }
                if self.recorded >= self.options.empty_frames {
                    let reference = median(&self.samples).ok_or(GuideError::NoFrames)?;
                    self.begin_targets(reference);
                    self.empty_fit = EmptyFitState::Wanted;
                }
            }
            (Step::Targets, _) => self.look(index, pixels),
            _ => {}
        }
        Ok(())
    }

    /// Step 2 begins, the hand compared with `reference`.
    fn begin_targets(&mut self, reference: Vec<u16>) {
        self.reference = reference;
        self.samples.clear();
        self.step = Step::Targets;
        self.dwell = Dwell {
            lift: true,
            ..Dwell::default()
        };
        self.message = format!(
            "step 2: touch target 1 of {} and hold still until the ring is full",
            self.options.targets.len()
        );
    }

    /// Step 2: the dwell on the shown target.
    fn look(&mut self, index: usize, pixels: &[u16]) {
        let Some((k, (u, v))) = self.shown() else {
            return;
        };
        let hand = hand_centre(
            pixels,
            &self.reference,
            usize::from(self.camera.intrinsics.width),
            NEAR_MM / self.camera.depth_unit_mm,
        );
        let d = &mut self.dwell;
        let Some(centre) = hand else {
            if d.run >= MIN_REFUSED && !d.lift {
                self.message = format!(
                    "too short: target {} held {} of {} frames; touch it again and hold still",
                    k + 1,
                    d.run,
                    self.options.dwell_frames
                );
            } else if d.lift {
                self.message = format!(
                    "touch target {} of {} and hold still",
                    k + 1,
                    self.options.targets.len()
                );
            }
            *d = Dwell::default();
            return;
        };
        if d.lift {
            return;
        }
        let still_height = match self.options.method {
            GuideMethod::Lateral => f32::INFINITY,
            GuideMethod::Surface => STILL_MM / self.camera.depth_unit_mm,
        };
        let still = d.centre.is_some_and(|c| {
            (c.0 - centre.0).hypot(c.1 - centre.1) < STILL_PX
                && (c.2 - centre.2).abs() < still_height
        });
        d.centre = Some(centre);
        if !still {
            if d.run >= MIN_REFUSED {
                self.message = format!(
                    "too short: the touch moved after {} of {} frames; hold still on target {}",
                    d.run,
                    self.options.dwell_frames,
                    k + 1
                );
            }
            d.run = 0;
            return;
        }
        if d.run == 0 {
            d.start = index;
        }
        d.run += 1;
        if d.run < self.options.dwell_frames {
            return;
        }
        self.holds.push(Target {
            frame_start: d.start as u32,
            frame_end: index as u32,
            u,
            v,
        });
        *d = Dwell {
            lift: true,
            ..Dwell::default()
        };
        self.message = match self.shown() {
            Some((next, _)) => format!(
                "target {} held; lift the finger, then touch target {} of {}",
                k + 1,
                next + 1,
                self.options.targets.len()
            ),
            None => "all targets held; fitting".into(),
        };
        if self.shown().is_none() {
            self.step = Step::Fitting;
        }
    }

    /// Applies a command from the page.
    pub fn command(&mut self, c: GuideCommand) -> Result<(), GuideError> {
        match (c, self.step) {
            (GuideCommand::Start, Step::Idle) => {
                let writer = RecordingWriter::create(&self.files.recording, &self.camera)
                    .map_err(GuideError::Create)?;
                self.writer = Some(writer);
                self.recorded = 0;
                self.step = Step::Surface;
                self.message = match self.options.method {
                    GuideMethod::Lateral => {
                        "step 1: move a fingertip over the whole surface, touching it, \
                         edges too; then press Done"
                            .into()
                    }
                    GuideMethod::Surface => format!(
                        "step 1: keep the surface clear: {} frames of it empty",
                        self.options.empty_frames
                    ),
                };
                Ok(())
            }
            (GuideCommand::Done, Step::Surface) if self.options.method == GuideMethod::Surface => {
                Err(GuideError::EndsItself(self.options.empty_frames))
            }
            (GuideCommand::Done, Step::Surface) => {
                let reference = median(&self.samples).ok_or(GuideError::NoFrames)?;
                let recording =
                    Recording::open(&self.files.recording).map_err(GuideError::Recording)?;
                let mut frames = recording;
                let p = propose_horizon(&mut frames, self.options.depth_range_mm)
                    .map_err(GuideError::Horizon)?;
                self.proposed = Some((
                    [[p.line[0].0, p.line[0].1], [p.line[1].0, p.line[1].1]],
                    p.rows,
                ));
                self.begin_targets(reference);
                Ok(())
            }
            (GuideCommand::Horizon { line, rows }, Step::Targets | Step::Fitted)
                if self.options.method == GuideMethod::Lateral =>
            {
                let Some(([[u1, _], [u2, _]], _)) = self.proposed else {
                    return Err(GuideError::NoHorizon);
                };
                self.proposed = Some(([[u1, line[0]], [u2, line[1]]], rows));
                self.horizon_moved = true;
                let moved = format!(
                    "L moved to rows {:.1} to {:.1}, τh {rows} rows",
                    line[0], line[1]
                );
                self.message = if self.step == Step::Fitted {
                    // Fitted again with them.
                    self.fitted = None;
                    self.step = Step::Fitting;
                    format!("{moved}; fitting again")
                } else {
                    format!(
                        "{moved}: the fit uses them; touch target {} of {}",
                        self.holds.len() + 1,
                        self.options.targets.len()
                    )
                };
                Ok(())
            }
            (GuideCommand::Horizon { .. }, _) => Err(GuideError::NoHorizon),
            (GuideCommand::Undo, Step::Targets) if !self.holds.is_empty() => {
                self.holds.pop();
                self.dwell = Dwell {
                    lift: true,
                    ..Dwell::default()
                };
                self.message = format!("target {} again", self.holds.len() + 1);
                Ok(())
            }
            (GuideCommand::Undo, Step::Surface | Step::Targets) => {
                // Back to the start: the recording is begun again.
                self.writer = None;
                std::fs::remove_dir_all(&self.files.recording).map_err(|error| {
                    GuideError::Discard {
                        path: self.files.recording.clone(),
                        error,
                    }
                })?;
                self.step = Step::Idle;
                self.samples.clear();
                self.proposed = None;
                self.horizon_moved = false;
                self.empty_fit = EmptyFitState::None;
                self.message = "session discarded; press Start to begin again".into();
                Ok(())
            }
            (GuideCommand::Undo, Step::Fitted) => {
                self.fitted = None;
                self.holds.pop();
                self.step = Step::Targets;
                self.dwell = Dwell {
                    lift: true,
                    ..Dwell::default()
                };
                self.message = format!("target {} again", self.holds.len() + 1);
                Ok(())
            }
            (GuideCommand::Save, Step::Fitted) => self.save(),
            (command, step) => Err(GuideError::NotNow { command, step }),
        }
    }

    /// What a fit needs, taken while the guide is locked; the fit itself
    /// runs without the lock.
    pub fn fit_job(&self) -> Option<FitJob> {
        let job = |kind| FitJob {
            kind,
            method: self.options.method,
            recording: self.files.recording.clone(),
            targets: self.holds.clone(),
            depth_range_mm: self.options.depth_range_mm,
            empty_frames: self.options.empty_frames,
            max_rms_mm: self.options.max_rms_mm,
            model: self.options.model,
            horizon: self
                .moved_horizon()
                .map(|([[u1, v1], [u2, v2]], rows)| ([(u1, v1), (u2, v2)], rows)),
        };
        if matches!(self.empty_fit, EmptyFitState::Wanted) {
            return Some(job(FitKind::EmptySurface));
        }
        (self.step == Step::Fitting && !self.fit_running).then(|| job(FitKind::Calibration))
    }

    /// The fit of [`Guide::fit_job`] has been started.
    pub fn fitting(&mut self, job: &FitJob) {
        match job.kind {
            FitKind::EmptySurface => self.empty_fit = EmptyFitState::Running,
            FitKind::Calibration => self.fit_running = true,
        }
    }

    /// A fit's outcome.
    pub fn fitted(&mut self, result: FitResult) {
        let result = match result {
            FitResult::EmptySurface(fit) => {
                // Unless the session was discarded meanwhile.
                if matches!(self.empty_fit, EmptyFitState::Running) {
                    self.empty_fits += 1;
                    self.empty_fit = EmptyFitState::Done(self.empty_fits, fit);
                }
                return;
            }
            FitResult::Calibration(result) => result,
        };
        self.fit_running = false;
        if self.step != Step::Fitting {
            return;
        }
        match result {
            Ok(fitted) => {
                self.message = format!(
                    "fitted: H from {} of {} targets, RMS {:.2} px; Save, or Undo to hold the last target again",
                    fitted.view.targets_used,
                    self.holds.len(),
                    fitted.view.homography_rms_px
                );
                // L and τh shown are those the fit used (proposed from the
                // whole recording, unless moved on the page).
                if fitted.horizon.is_some() {
                    self.proposed = fitted.horizon;
                }
                self.fitted = Some(fitted);
                self.step = Step::Fitted;
            }
            Err(e) => {
                self.holds.pop();
                self.step = Step::Targets;
                self.dwell = Dwell {
                    lift: true,
                    ..Dwell::default()
                };
                self.message = format!("the fit failed: {e}; hold the last target again, or Undo");
            }
        }
    }

    fn save(&mut self) -> Result<(), GuideError> {
        let fitted = self.fitted.as_ref().ok_or(GuideError::NothingFitted)?;
        if let Some(w) = self.writer.take() {
            w.finish().map_err(GuideError::Recording)?;
        }
        omnisurf_replay::write_targets(&self.files.targets, &self.holds)
            .map_err(GuideError::Recording)?;
        fitted
            .file
            .save(&self.files.calib)
            .map_err(GuideError::Save)?;
        let name = |p: &Path| {
            p.file_name()
                .map_or(String::new(), |n| n.to_string_lossy().into_owned())
        };
        self.saved = vec![
            name(&self.files.calib),
            name(&self.files.recording),
            name(&self.files.targets),
        ];
        self.step = Step::Saved;
        self.message = format!("saved {}", self.saved.join(", "));
        Ok(())
    }
}

/// Why the guide refused a command or a frame. Its text is the refusal
/// shown to the user.
#[derive(Debug)]
#[non_exhaustive]
pub enum GuideError {
    /// The session's recording cannot be begun (one is there already,
    /// say).
    Create(omnisurf_replay::ReplayError),
    /// The session's recording cannot be written, read or finished, or the
    /// targets written.
    Recording(omnisurf_replay::ReplayError),
    /// Done in the surface method's step 1, which ends by itself after
    /// this many frames.
    EndsItself(usize),
    /// No frame of step 1 was recorded yet.
    NoFrames,
    /// No zone can be proposed from step 1's recording.
    Horizon(omnisurf_calib::CalibrateError),
    /// The discarded session's recording cannot be removed; displays as
    /// `<path>: <error>`.
    Discard {
        /// The recording.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// Save with nothing fitted.
    NothingFitted,
    /// L moved while there is none to move: not the lateral method's step
    /// 2 or its fit's checks.
    NoHorizon,
    /// The calibration file cannot be written.
    Save(omnisurf_calib::calib_file::CalibFileError),
    /// The command does not belong to the step the session is in.
    NotNow {
        /// The command.
        command: GuideCommand,
        /// The step.
        step: Step,
    },
}

impl std::fmt::Display for GuideError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Create(e) => write!(
                f,
                "{e} (the session's recording goes beside --out; move the old one away)"
            ),
            Self::Recording(e) => write!(f, "{e}"),
            Self::EndsItself(n) => write!(
                f,
                "step 1 ends by itself after {n} frames of the empty surface"
            ),
            Self::NoFrames => f.write_str("no frames recorded yet"),
            Self::Horizon(e) => write!(f, "step 1 again: {e}"),
            Self::Discard { path, error } => write!(f, "{}: {error}", path.display()),
            Self::NothingFitted => f.write_str("nothing fitted"),
            Self::NoHorizon => f.write_str(
                "L can be moved only in the lateral method's step 2 (once step 1 proposed it) \
                 or after its fit (which is then made again), not while fitting",
            ),
            Self::Save(e) => write!(f, "{e}"),
            Self::NotNow { command, step } => {
                write!(f, "{command:?} cannot be done in step {step:?}")
            }
        }
    }
}

impl std::error::Error for GuideError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Create(e) | Self::Recording(e) => Some(e),
            Self::Horizon(e) => Some(e),
            Self::Discard { error, .. } => Some(error),
            Self::Save(e) => Some(e),
            Self::EndsItself(_)
            | Self::NoFrames
            | Self::NothingFitted
            | Self::NoHorizon
            | Self::NotNow { .. } => None,
        }
    }
}

/// Why a fit of the session failed. Its text is shown to the user.
#[derive(Debug)]
#[non_exhaustive]
pub enum FitError {
    /// The session's recording cannot be read.
    Recording(omnisurf_replay::ReplayError),
    /// The calibration refused the recording and the holds.
    Fit(omnisurf_calib::CalibrateError),
    /// The empty surface's error map cannot be encoded; the encoder's
    /// message.
    Picture(String),
}

impl std::fmt::Display for FitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Recording(e) => write!(f, "{e}"),
            Self::Fit(e) => write!(f, "{e}"),
            Self::Picture(e) => f.write_str(e),
        }
    }
}

impl std::error::Error for FitError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Recording(e) => Some(e),
            Self::Fit(e) => Some(e),
            Self::Picture(_) => None,
        }
    }
}

/// Which fit a job makes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FitKind {
    /// Surface: the empty surface, after step 1.
    EmptySurface,
    /// The calibration, after the last target.
    Calibration,
}

/// The recording and holds a fit reads.
pub struct FitJob {
    kind: FitKind,
    method: GuideMethod,
    recording: PathBuf,
    targets: Vec<Target>,
    depth_range_mm: (f32, f32),
    empty_frames: usize,
    max_rms_mm: f64,
    model: ModelChoice,
    /// L and τh as moved on the page, else proposed from the recording.
    horizon: Option<([(f32, f32); 2], u16)>,
}

impl FitJob {
    /// `omnisurf calibrate` on the session so far, with its default
    /// options but what the guide was given.
    pub fn run(&self) -> FitResult {
        let frames = Recording::open(&self.recording).map_err(FitError::Recording);
        match self.kind {
            FitKind::EmptySurface => {
                FitResult::EmptySurface(frames.and_then(|mut f| self.empty_surface(&mut f)))
            }
            FitKind::Calibration => {
                FitResult::Calibration(frames.and_then(|mut f| match self.method {
                    GuideMethod::Lateral => self.lateral(&mut f),
                    GuideMethod::Surface => self.surface(&mut f),
                }))
            }
        }
    }

    /// `calibrate --mode surface`'s options, with what the guide was given.
    fn surface_options(&self) -> SurfaceOptions {
        SurfaceOptions {
            empty_frames: self.empty_frames,
            fit: FitOptions {
                max_rms_mm: self.max_rms_mm,
                ..FitOptions::default()
            },
            model: self.model,
            ..SurfaceOptions::default()
        }
    }

    /// The empty surface fitted as `calibrate_surface` begins, no target
    /// touched yet, and its error map.
    fn empty_surface(&self, frames: &mut Recording) -> Result<EmptyFit, FitError> {
        let e = fit_empty_surface(frames, &[], &self.surface_options()).map_err(FitError::Fit)?;
        let f = &e.fitted;
        let lines = vec![
            format!(
                "empty surface fit: RMS {:.2} mm, max {:.2} mm, {g}x{g} control points, \
                 {} of {} samples that read the empty surface ({} valid pixels)",
                f.rms_mm,
                f.max_mm,
                e.region.len(),
                e.region.valid,
                e.valid,
                g = f.grid
            ),
            format!(
                "depth noise with the fit RMS: {:.2} mm at 1 m",
                e.noise.sigma_mm(1000.0)
            ),
        ];
        Ok(EmptyFit {
            lines,
            picture: e.error_picture().png().map_err(FitError::Picture)?,
        })
    }

    /// `--mode lateral`: L and τh as moved on the page (as `--horizon` and
    /// `--zone-rows`), else proposed from the whole recording.
    fn lateral(&self, frames: &mut Recording) -> Result<Fitted, FitError> {
        let (line, rows, how) = match self.horizon {
            Some((line, rows)) => (line, rows, "moved on the page"),
            None => {
                let p = propose_horizon(frames, self.depth_range_mm).map_err(FitError::Fit)?;
                (p.line, p.rows, "proposed")
            }
        };
        let options = LateralOptions {
            horizon: line,
            zone_rows: rows,
            depth_range_mm: self.depth_range_mm,
            workspace_uv: None,
            ..LateralOptions::default()
        };
        let unit = frames.camera().depth_unit_mm;
        let (calib, plane, report) =
            calibrate_lateral(frames, &self.targets, &options).map_err(FitError::Fit)?;
        let [(u1, v1), (u2, v2)] = line;
        let (near, far) = self.depth_range_mm;
        let view = FitView {
            homography_rms_px: report.homography_rms_px,
            targets_used: report.targets_used,
            checks: checks(&report.touches),
            report: vec![
                format!(
                    "zone: L ({u1:.1}, {v1:.1}) to ({u2:.1}, {v2:.1}), τh {rows} rows ({how}), \
                     depth {near}-{far} mm"
                ),
                format!(
                    "plane: {} of {} fingertip samples are inliers",
                    report.plane_inliers, report.plane_samples
                ),
                format!("workspace: {} vertices", report.workspace_vertices),
            ],
        };
        let file = CalibrationFile::of_lateral(&calib, plane, &report, unit);
        Ok(Fitted {
            file,
            view,
            horizon: Some(([[u1, v1], [u2, v2]], rows)),
        })
    }

    /// `--mode surface`: the recording's first `empty_frames` frames are
    /// the empty surface; the B-spline model and Q the hull of the touches.
    fn surface(&self, frames: &mut Recording) -> Result<Fitted, FitError> {
        let cal = calibrate_surface(frames, &self.targets, &self.surface_options())
            .map_err(FitError::Fit)?;
        let r = &cal.report;
        let full = r.to_string();
        let list = TouchList(&r.touches).to_string();
        let view = FitView {
            homography_rms_px: r.homography_rms_px,
            targets_used: r.targets.0,
            checks: checks(&r.touches),
            report: full
                .strip_suffix(&list)
                .unwrap_or(&full)
                .lines()
                .map(str::to_owned)
                .collect(),
        };
        Ok(Fitted {
            file: CalibrationFile::of_surface(&cal, None),
            view,
            horizon: None,
        })
    }
}

/// Each target's check from the fit's touches.
fn checks(touches: &[TargetTouch]) -> Vec<TargetCheck> {
    touches
        .iter()
        .map(|t| TargetCheck {
            target: [t.target.u, t.target.v],
            frames: [t.target.frame_start, t.target.frame_end],
            residual_px: t.residual,
            outlier: t.outlier || t.above_tips,
        })
        .collect()
}

/// Per-pixel median of `frames` (0 where most frames have no reading).
fn median(frames: &[Vec<u16>]) -> Option<Vec<u16>> {
    let n = frames.first()?.len();
    let mut column = Vec::with_capacity(frames.len());
    Some(
        (0..n)
            .map(|i| {
                column.clear();
                column.extend(frames.iter().filter_map(|f| f.get(i).copied()));
                column.sort_unstable();
                column.get(column.len() / 2).copied().unwrap_or(0)
            })
            .collect(),
    )
}

/// The centre (column, row) of the pixels `near` depth units nearer than
/// `reference`, and their mean height over it (depth units), if there are
/// enough of them to be a hand.
fn hand_centre(
    pixels: &[u16],
    reference: &[u16],
    width: usize,
    near: f32,
) -> Option<(f32, f32, f32)> {
    let (mut n, mut sc, mut sr, mut sh) = (0usize, 0f64, 0f64, 0f64);
    for (i, (&d, &r)) in pixels.iter().zip(reference).enumerate() {
        let height = f32::from(r) - f32::from(d);
        if d > 0 && r > 0 && height > near {
            n += 1;
            sc += (i % width.max(1)) as f64;
            sr += (i / width.max(1)) as f64;
            sh += f64::from(height);
        }
    }
    let n64 = n as f64;
    (n >= MIN_HAND_PIXELS).then(|| ((sc / n64) as f32, (sr / n64) as f32, (sh / n64) as f32))
}

#[cfg(test)]
mod tests {
    use super::*;
    use omnisurf_core::camera::Intrinsics;

    fn camera() -> CameraInfo {
        CameraInfo {
            intrinsics: Intrinsics::pinhole(40, 40, 50.0, 50.0, 20.0, 20.0),
            depth_unit_mm: 1.0,
            name: None,
        }
    }

    /// A 40x40 surface at 1000 mm with, if given, a 20x20 hand at (c, r).
    fn frame(hand: Option<(usize, usize)>) -> Vec<u16> {
        let mut f = vec![1000u16; 1600];
        if let Some((c, r)) = hand {
            for y in r..r + 20 {
                for x in c..c + 20 {
                    f[y * 40 + x] = 900;
                }
            }
        }
        f
    }

    fn guide(dir: &Path) -> Guide {
        guide_of(dir, GuideMethod::Lateral)
    }

    fn guide_of(dir: &Path, method: GuideMethod) -> Guide {
        let options = GuideOptions {
            method,
            empty_frames: 30,
            targets: (0..5).map(|k| (k as f32 * 10.0, 5.0)).collect(),
            out: dir.join("calib.toml"),
            dwell_frames: 5,
            depth_range_mm: (500.0, 2000.0),
            max_rms_mm: 1.5,
            model: ModelChoice::BSpline,
        };
        Guide::new(options, &camera()).unwrap()
    }

    fn started(dir: &Path) -> Guide {
        let mut g = guide(dir);
        g.command(GuideCommand::Start).unwrap();
        for _ in 0..8 {
            g.frame(&frame(None), 0).unwrap();
        }
        // Done needs a proposal from fingertips; set step 2 up as Done would.
        g.reference = median(&g.samples).unwrap();
        g.step = Step::Targets;
        g.dwell.lift = true;
        g
    }

    #[test]
    fn a_still_hand_is_a_hold_and_the_next_target_waits_for_a_lift() {
        let dir = tempfile::tempdir().unwrap();
        let mut g = started(dir.path());
        assert_eq!(g.shown(), Some((0, (0.0, 5.0))));
        g.frame(&frame(None), 0).unwrap();
        // Coming down (moving), then still for the dwell.
        g.frame(&frame(Some((0, 0))), 0).unwrap();
        g.frame(&frame(Some((5, 5))), 0).unwrap();
        for _ in 0..6 {
            g.frame(&frame(Some((10, 10))), 0).unwrap();
        }
        assert_eq!(g.holds.len(), 1, "{}", g.message);
        let h = g.holds[0];
        assert_eq!((h.frame_start, h.frame_end), (12, 16));
        assert_eq!(g.shown(), Some((1, (10.0, 5.0))));
        // Still on the old target: not a hold of the new one.
        for _ in 0..10 {
            g.frame(&frame(Some((10, 10))), 0).unwrap();
        }
        assert_eq!(g.holds.len(), 1);
        g.frame(&frame(None), 0).unwrap();
        for _ in 0..6 {
            g.frame(&frame(Some((3, 3))), 0).unwrap();
        }
        assert_eq!(g.holds.len(), 2);
        // Undo takes the last hold back.
        g.command(GuideCommand::Undo).unwrap();
        assert_eq!(g.holds.len(), 1);
        assert_eq!(g.shown(), Some((1, (10.0, 5.0))));
    }

    #[test]
    fn a_moved_horizon_is_what_the_fit_and_the_refit_use() {
        let dir = tempfile::tempdir().unwrap();
        let mut g = started(dir.path());
        let moved = GuideCommand::Horizon {
            line: [12.5, 13.5],
            rows: 7,
        };
        assert!(g.command(moved).is_err(), "nothing proposed yet");
        g.proposed = Some(([[0.0, 10.0], [39.0, 11.0]], 5));
        assert!(!g.refit_command().contains("--horizon"));
        g.command(moved).unwrap();
        let view = g.view();
        assert!(view.horizon_moved);
        assert_eq!(view.proposed, Some(([[0.0, 12.5], [39.0, 13.5]], 7)));
        assert!(
            g.refit_command()
                .ends_with(" --horizon 0,12.5,39,13.5 --zone-rows 7 --out FILE"),
            "{}",
            g.refit_command()
        );
        g.step = Step::Fitting;
        let job = g.fit_job().unwrap();
        assert_eq!(job.horizon, Some(([(0.0, 12.5), (39.0, 13.5)], 7)));
        assert!(g.command(moved).is_err(), "not while fitting");
        // Moved after the fit: fitted again.
        g.step = Step::Fitted;
        g.command(GuideCommand::Horizon {
            line: [14.0, 15.0],
            rows: 8,
        })
        .unwrap();
        assert_eq!(g.step(), Step::Fitting);
        let job = g.fit_job().unwrap();
        assert_eq!(job.horizon, Some(([(0.0, 14.0), (39.0, 15.0)], 8)));
        let mut surface = guide_of(dir.path(), GuideMethod::Surface);
        surface.step = Step::Targets;
        surface.proposed = Some(([[0.0, 10.0], [39.0, 11.0]], 5));
        assert!(
            surface.command(moved).is_err(),
            "the surface method has no L"
        );
    }

    #[test]
    fn a_touch_that_lifts_early_is_refused_as_too_short() {
        let dir = tempfile::tempdir().unwrap();
        let mut g = started(dir.path());
        g.frame(&frame(None), 0).unwrap();
        for _ in 0..4 {
            g.frame(&frame(Some((10, 10))), 0).unwrap();
        }
        g.frame(&frame(None), 0).unwrap();
        assert!(g.holds.is_empty());
        assert!(g.message.starts_with("too short"), "{}", g.message);
    }

    #[test]
    fn nothing_is_saved_before_a_fit_and_commands_out_of_turn_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut g = guide(dir.path());
        assert!(g.command(GuideCommand::Save).is_err());
        assert!(g.command(GuideCommand::Done).is_err());
        g.command(GuideCommand::Start).unwrap();
        assert!(g.command(GuideCommand::Start).is_err());
        // Undo in step 1: the session is discarded.
        g.command(GuideCommand::Undo).unwrap();
        assert_eq!(g.step(), Step::Idle);
        assert!(!g.files().recording.exists());
    }

    #[test]
    fn surface_step_1_records_the_empty_surface_then_step_2_follows() {
        let dir = tempfile::tempdir().unwrap();
        let mut g = guide_of(dir.path(), GuideMethod::Surface);
        g.command(GuideCommand::Start).unwrap();
        for _ in 0..29 {
            g.frame(&frame(None), 0).unwrap();
        }
        assert_eq!(g.step(), Step::Surface);
        // It ends by itself, not by Done.
        assert!(g.command(GuideCommand::Done).is_err());
        g.frame(&frame(None), 0).unwrap();
        assert_eq!(g.step(), Step::Targets, "{}", g.message);
        assert_eq!(g.reference, frame(None));
        // Then the targets as for the lateral method.
        g.frame(&frame(None), 0).unwrap();
        for _ in 0..6 {
            g.frame(&frame(Some((10, 10))), 0).unwrap();
        }
        assert_eq!(g.holds.len(), 1, "{}", g.message);
        assert_eq!(
            g.refit_command(),
            format!(
                "omnisurf calibrate --mode surface --source replay:{} --targets {} \
                 --empty-frames 30 --out FILE",
                g.files().recording.display(),
                g.files().targets.display()
            )
        );
    }

    #[test]
    fn session_files_sit_beside_the_calibration_file() {
        let f = SessionFiles::of(Path::new("/x/wall.toml"));
        assert_eq!(f.recording, Path::new("/x/wall-session"));
        assert_eq!(f.targets, Path::new("/x/wall-targets.csv"));
    }

    #[test]
    fn targets_parse_as_points_and_bad_ones_are_named() {
        assert_eq!(
            parse_targets("1,2; 3.5,4;").unwrap(),
            vec![(1.0, 2.0), (3.5, 4.0)]
        );
        for bad in ["1", "1,2,3", "a,2", "1,NaN"] {
            let e = parse_targets(bad).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }

    #[test]
    fn targets_come_from_a_file_and_a_bad_line_is_named() {
        let dir = std::env::temp_dir().join(format!("omnisurf-targets-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("marks.txt");
        std::fs::write(&good, "# cell marks, mm\n100,200\n300,200; 500,200\n\n").unwrap();
        let at = format!("@{}", good.display());
        assert_eq!(
            parse_targets(&at).unwrap(),
            vec![(100.0, 200.0), (300.0, 200.0), (500.0, 200.0)]
        );
        let bad = dir.join("bad.txt");
        std::fs::write(&bad, "100,200\n300;200\n").unwrap();
        let e = parse_targets(&format!("@{}", bad.display()))
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.txt:2") && e.contains("`300`"), "{e}");
        let e = parse_targets(&format!("@{}", dir.join("none.txt").display()))
            .unwrap_err()
            .to_string();
        assert!(e.contains("none.txt"), "{e}");
        std::fs::write(&bad, "# nothing\n").unwrap();
        assert!(parse_targets(&format!("@{}", bad.display())).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The fit the guide makes is the one it tells to refit with.
    #[test]
    fn a_surface_guide_fits_and_says_the_model_and_e_it_was_given() {
        let dir = tempfile::tempdir().unwrap();
        let mut g = guide_of(dir.path(), GuideMethod::Surface);
        g.options.max_rms_mm = 2.5;
        g.options.model = ModelChoice::Background;
        assert!(
            g.refit_command()
                .ends_with("--empty-frames 30 --max-rms 2.5 --model background --out FILE"),
            "{}",
            g.refit_command()
        );
        g.empty_fit = EmptyFitState::Wanted;
        let job = g.fit_job().unwrap();
        let options = job.surface_options();
        assert_eq!(
            (options.fit.max_rms_mm, options.model),
            (2.5, ModelChoice::Background)
        );
    }

    #[test]
    fn fewer_than_five_targets_are_refused() {
        let options = GuideOptions {
            method: GuideMethod::Lateral,
            empty_frames: 30,
            targets: vec![(0.0, 0.0); 4],
            out: "c.toml".into(),
            dwell_frames: 5,
            depth_range_mm: (500.0, 2000.0),
            max_rms_mm: 1.5,
            model: ModelChoice::BSpline,
        };
        assert!(Guide::new(options, &camera()).is_err());
    }
}
