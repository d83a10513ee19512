//! A simulated user for the closed-loop test of guided calibration: the
//! simulator's calibration scenario (lateral, or a surface one such as
//! `calibration-curved-above`) played as a person would follow the
//! console. What comes before its first hold plays when step 1 starts (the
//! lateral fingertip trace; the surface scenarios' empty frames); then, whenever
//! the console shows a target, the scenario's hold of the target at those
//! display coordinates plays (the finger comes down on the surface point
//! the simulator's true display mapping puts there, rests and lifts), and
//! the empty surface is shown while nothing is asked. Once the
//! calibration is saved, the user tries the touch feedback: the holds of
//! the targets again, one after another, round and round. The targets the
//! console shows reach it only through [`Shared`], a channel the page has
//! no part in; it is reached with the hidden `--sim-user` option.

use std::sync::Arc;

use omnisurf_camera::CameraInfo;
use omnisurf_frames::{BadFrame, FrameStream, Frames, Next};
use omnisurf_replay::Target;

use crate::guide::Step;
use crate::player::Shared;

/// Frames before a hold at which the hand comes into view, and after its
/// end at which it has left (the scenario lifts it over 10 frames after
/// coming down over 10 from out of view).
const BEFORE_HOLD: u32 = 12;
const AFTER_HOLD: u32 = 11;
/// Frame interval, µs (30 fps).
const INTERVAL_US: u64 = 33_333;
/// A shown target is the scenario's when this close, display pixels.
const SAME_TARGET_PX: f32 = 0.5;

/// What is played now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Playing {
    /// The empty surface, waiting for the console.
    Waiting,
    /// Scenario frames up to (not including) `end`.
    Frames { next: u32, end: u32 },
}

/// Why [`SimUser::new`] refused its scenario.
#[derive(Debug)]
#[non_exhaustive]
pub enum SimUserError {
    /// The scenario holds no targets to touch; its name.
    NoTargets(String),
}

impl std::fmt::Display for SimUserError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoTargets(name) => write!(f, "--sim-user: scenario `{name}` holds no targets"),
        }
    }
}

impl std::error::Error for SimUserError {}

/// The simulated user.
pub struct SimUser {
    frames: Box<dyn Frames + Send>,
    targets: Vec<Target>,
    shared: Arc<Shared>,
    playing: Playing,
    /// Played the trace already.
    traced: bool,
    /// The target whose hold was played last, while it is still shown.
    played: Option<usize>,
    /// Holds played after the save (the next is of target this modulo
    /// their number).
    tried: usize,
    emitted: u64,
}

impl SimUser {
    /// Plays `scenario` (a `calibration-*` scenario, lateral or surface)
    /// against the console's guide in `shared`.
    pub fn new(
        scenario: omnisurf_runtime::scenarios::Scenario,
        shared: Arc<Shared>,
    ) -> Result<Self, SimUserError> {
        if scenario.targets.is_empty() {
            return Err(SimUserError::NoTargets(scenario.name));
        }
        Ok(Self {
            frames: scenario.frames,
            targets: scenario.targets,
            shared,
            playing: Playing::Waiting,
            traced: false,
            played: None,
            tried: 0,
            emitted: 0,
        })
    }

    /// The frame of the empty surface: between step 1's frames and the
    /// first hold.
    fn empty_frame(&self) -> u32 {
        self.targets
            .first()
            .map_or(0, |t| t.frame_start.saturating_sub(BEFORE_HOLD))
    }

    /// What to play next, asked of the console while waiting.
    fn choose(&mut self) -> Playing {
        let guide = self.shared.guide();
        let Some(g) = guide.as_ref() else {
            return Playing::Waiting;
        };
        match (g.step(), g.shown()) {
            (Step::Surface, _) if !self.traced => {
                self.traced = true;
                Playing::Frames {
                    next: 0,
                    end: self.empty_frame(),
                }
            }
            (Step::Targets, Some((k, (u, v)))) if self.played != Some(k) => {
                let found = self
                    .targets
                    .iter()
                    .find(|t| (t.u - u).hypot(t.v - v) <= SAME_TARGET_PX);
                match found {
                    Some(t) => {
                        self.played = Some(k);
                        Playing::Frames {
                            next: t.frame_start.saturating_sub(BEFORE_HOLD),
                            end: t.frame_end + AFTER_HOLD,
                        }
                    }
                    // A target the scenario never touched: the user stays away.
                    None => Playing::Waiting,
                }
            }
            // Saved: touched again, to see the touches on the display.
            (Step::Saved, _) => {
                let t = self.targets[self.tried % self.targets.len()];
                self.tried += 1;
                Playing::Frames {
                    next: t.frame_start.saturating_sub(BEFORE_HOLD),
                    end: t.frame_end + AFTER_HOLD,
                }
            }
            // Shown again after a refusal or an undo: touched again.
            (Step::Targets, Some((k, _))) if self.played == Some(k) => {
                self.played = None;
                Playing::Waiting
            }
            _ => Playing::Waiting,
        }
    }
}

impl FrameStream for SimUser {
    fn camera(&self) -> &CameraInfo {
        self.frames.camera()
    }

    fn next(&mut self, buf: &mut Vec<u16>) -> Next {
        if self.playing == Playing::Waiting {
            self.playing = self.choose();
        }
        let index = match self.playing {
            Playing::Waiting => self.empty_frame(),
            Playing::Frames { next, end } => {
                self.playing = match next + 1 < end {
                    true => Playing::Frames {
                        next: next + 1,
                        end,
                    },
                    false => Playing::Waiting,
                };
                next
            }
        };
        let t_us = self.emitted * INTERVAL_US;
        self.emitted += 1;
        match self.frames.read(index as usize, buf) {
            Ok(mut info) => {
                info.index = (self.emitted - 1) as u32;
                info.t_us = t_us;
                Next::Frame(info)
            }
            Err(e) => Next::Bad(BadFrame::Read(e)),
        }
    }
}
