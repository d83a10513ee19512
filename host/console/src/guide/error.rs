//! Why the guide refused its options or a command.

use std::path::PathBuf;

use super::{GuideCommand, Step};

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
