//! `omnisurf calibrate --live`: the guided calibration with prompts on the
//! terminal, for boards without a browser nearby. The same guide, frame
//! loop and fit as the console's page; Enter stands for its buttons.

use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::sync::mpsc;
use std::sync::Arc;
use std::time::Duration;

use omnisurf_runtime::spec::SourceSpec;

use crate::guide::{Guide, GuideCommand, GuideMethod, GuideOptions, GuideView, Step};
use crate::player::Shared;

/// How often the terminal looks at the guide.
const POLL: Duration = Duration::from_millis(50);
/// Step 1's progress line every this many frames.
const PROGRESS_FRAMES: usize = 30;

/// What `calibrate --live` was given.
#[derive(Debug, Clone)]
pub struct TerminalOptions {
    /// The sensor's source.
    pub source: SourceSpec,
    /// Seed of a `sim:` source.
    pub seed: u64,
    /// The guide's targets, output and dwell.
    pub guide: GuideOptions,
    /// The `sim:` source plays a user following the guide (tests only).
    pub sim_user: bool,
}

/// Runs steps 1–5 on the terminal: prompts and progress to stdout, Enter
/// (or `u` and Enter, for undo) from stdin. Returns the calibration file
/// written.
pub fn calibrate_live(options: &TerminalOptions) -> Result<PathBuf, LiveCalibrationError> {
    let (opened, shared) = crate::open_sources(
        std::slice::from_ref(&options.source),
        options.seed,
        options.sim_user,
    )
    .map_err(LiveCalibrationError::Source)?;
    let camera = opened.first().map(crate::Opened::camera);
    let guide = Guide::new(
        options.guide.clone(),
        camera.ok_or(LiveCalibrationError::NoSource)?,
    )
    .map_err(LiveCalibrationError::Options)?;
    let out = guide.files().calib.clone();
    shared.set_guide(guide);
    let (lines, input) = mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            if lines.send(line).is_err() {
                break;
            }
        }
    });
    let player = Arc::clone(&shared);
    let frames = std::thread::spawn(move || crate::play_all(opened, None, &player, false));
    let result = prompt(&shared, &input, &frames);
    // The frame loop ends with the source; a camera's is left to the exit.
    drop(frames);
    result.map(|()| out)
}

fn say(text: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{text}");
    let _ = out.flush();
}

/// Why [`calibrate_live`] stopped before the calibration was saved.
#[derive(Debug)]
#[non_exhaustive]
pub enum LiveCalibrationError {
    /// The source cannot be opened.
    Source(crate::SourceError),
    /// The guide's options are refused.
    Options(crate::guide::GuideOptionsError),
    /// The guide refused a command.
    Command(crate::guide::GuideError),
    /// The guide went away.
    NoGuide,
    /// No source was opened.
    NoSource,
    /// Standard input closed while step 1 waited for Enter.
    StdinClosed,
    /// The source failed; the frame loop's message.
    SourceFailed(String),
    /// The source ended before the calibration was saved, in this step.
    SourceEnded(Step),
}

impl std::fmt::Display for LiveCalibrationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Source(e) => write!(f, "{e}"),
            Self::Options(e) => write!(f, "{e}"),
            Self::Command(e) => write!(f, "{e}"),
            Self::SourceFailed(e) => f.write_str(e),
            Self::NoGuide => f.write_str("no guide"),
            Self::NoSource => f.write_str("no source"),
            Self::StdinClosed => f.write_str("stdin closed before step 1 was done"),
            Self::SourceEnded(step) => write!(f, "the source ended in step {step:?}"),
        }
    }
}

impl std::error::Error for LiveCalibrationError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Source(e) => Some(e),
            Self::Options(e) => Some(e),
            Self::Command(e) => Some(e),
            _ => None,
        }
    }
}

fn command(shared: &Shared, c: GuideCommand) -> Result<(), LiveCalibrationError> {
    match shared.guide().as_mut() {
        Some(g) => g.command(c).map_err(LiveCalibrationError::Command),
        None => Err(LiveCalibrationError::NoGuide),
    }
}

fn view(shared: &Shared) -> Option<GuideView> {
    shared.guide().as_ref().map(Guide::view)
}

/// The prompts, until saved or the source ends.
fn prompt(
    shared: &Shared,
    input: &mpsc::Receiver<String>,
    frames: &std::thread::JoinHandle<()>,
) -> Result<(), LiveCalibrationError> {
    command(shared, GuideCommand::Start)?;
    let mut said = String::new();
    let mut progress = 0;
    let mut quarter = 0;
    let mut empty_fit = Vec::new();
    loop {
        let g = view(shared).ok_or(LiveCalibrationError::NoGuide)?;
        // Surface: the empty surface's fit, once made (its error map is
        // the page's).
        if g.empty_fit != empty_fit {
            for line in &g.empty_fit {
                say(&format!("  {line}"));
            }
            empty_fit.clone_from(&g.empty_fit);
        }
        if g.message != said {
            say(&g.message);
            said.clone_from(&g.message);
            if g.step == Step::Surface && g.method == GuideMethod::Lateral {
                say("(press Enter when the whole surface is done)");
            }
            if g.step == Step::Fitted {
                if let Some(fit) = &g.fit {
                    for (k, c) in fit.checks.iter().enumerate() {
                        let r = c
                            .residual_px
                            .map_or("no touch".into(), |r| format!("{r:.2} px"));
                        let out = if c.outlier { " (left out)" } else { "" };
                        say(&format!(
                            "  target {:2} at ({:.0}, {:.0}), frames {}-{}: H residual {r}{out}",
                            k + 1,
                            c.target[0],
                            c.target[1],
                            c.frames[0],
                            c.frames[1]
                        ));
                    }
                    for line in &fit.report {
                        say(&format!("  {line}"));
                    }
                }
                say("(press Enter to save, or u and Enter to undo the last target)");
            }
        }
        match g.step {
            Step::Surface if g.frames >= progress + PROGRESS_FRAMES => {
                progress = g.frames;
                say(&format!("step 1: {} frames", g.frames));
            }
            Step::Targets => {
                let q = (g.dwell * 4.0) as usize;
                if q != quarter && q > 0 {
                    say(&format!(
                        "target {} of {}: ring {}",
                        g.held + 1,
                        g.targets.len(),
                        ["", "1/4", "2/4", "3/4", "full"].get(q).unwrap_or(&"")
                    ));
                }
                quarter = q;
            }
            Step::Saved => {
                if let Some(refit) = shared.guide().as_ref().map(Guide::refit_command) {
                    say(&format!("refit offline with: {refit}"));
                }
                return Ok(());
            }
            _ => {}
        }
        match input.try_recv() {
            Ok(line) => {
                let c = match (line.trim(), g.step) {
                    ("u", _) => Some(GuideCommand::Undo),
                    ("", Step::Surface) => Some(GuideCommand::Done),
                    ("", Step::Fitted) => Some(GuideCommand::Save),
                    _ => None,
                };
                if let Some(c) = c {
                    if let Err(e) = command(shared, c) {
                        say(&e.to_string());
                    }
                }
                // An undo that discarded the session: begin it again.
                if view(shared).is_some_and(|g| g.step == Step::Idle) {
                    command(shared, GuideCommand::Start)?;
                }
            }
            Err(mpsc::TryRecvError::Disconnected)
                if g.step == Step::Surface && g.method == GuideMethod::Lateral =>
            {
                return Err(LiveCalibrationError::StdinClosed)
            }
            Err(_) => {}
        }
        if frames.is_finished() {
            let error = shared.view().status.error.clone();
            return Err(match error {
                Some(e) => LiveCalibrationError::SourceFailed(e),
                None => LiveCalibrationError::SourceEnded(g.step),
            });
        }
        std::thread::sleep(POLL);
    }
}
