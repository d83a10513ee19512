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
//!
//! `fit`: the fits run off the frame loop and what they give the page;
//! `targets`: `--targets-at`; `error`: the guide's refusals.

use std::path::{Path, PathBuf};

use serde::Serialize;

use omnisurf_calib::calibrate::propose_horizon;
use omnisurf_calib::calibrate_surface::{ModelChoice, SurfaceOptions};
use omnisurf_camera::CameraInfo;
use omnisurf_replay::{Recording, RecordingWriter, Target};

mod error;
mod fit;
mod pixels;
mod targets;
#[cfg(test)]
mod tests;

pub use error::{GuideError, GuideOptionsError};
use fit::FitKind;
pub use fit::{EmptyFit, FitError, FitJob, FitResult, FitView, Fitted, TargetCheck};
use pixels::{hand_centre, median};
pub use targets::{parse_targets, TargetsError};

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
    /// Saved, and the frame loop has not yet taken the file for the touch
    /// feedback.
    feedback_pending: bool,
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
            feedback_pending: false,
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
        self.feedback_pending = true;
        Ok(())
    }

    /// The calibration file just saved, once: the console's frame loop
    /// takes it to detect touches with it from the next frame.
    pub fn take_saved(&mut self) -> Option<PathBuf> {
        std::mem::take(&mut self.feedback_pending).then(|| self.files.calib.clone())
    }

    /// Whether the saved calibration detects touches now (the frame loop
    /// made its detector), or why not; the message says it.
    pub fn feedback(&mut self, result: Result<(), &dyn std::error::Error>) {
        let saved = self.saved.join(", ");
        self.message = match result {
            Ok(()) => format!("saved {saved}; touches show on the display with it now"),
            Err(why) => format!("saved {saved}; but the touches cannot be shown with it: {why}"),
        };
    }
}
