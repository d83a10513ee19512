//! Where a run's events go: the JSONL stream, lines for people, the
//! robot-controller and network sinks, gestures; opened from the sinks'
//! specs.

use std::io::Write;
use std::path::PathBuf;

use omnisurf_core::config::MAX_EVENTS;
use omnisurf_core::event::TouchEvent;
use omnisurf_core::gesture::{GestureConfig, GestureEvent, Recogniser};
use omnisurf_core::io::FrameInfo;
use omnisurf_core::wire::{self, Heartbeat};
use omnisurf_sinks::{Output, Sinks};

use crate::gestures::{command_line, gesture_line, GestureMap};
use crate::jsonl::{JsonlWriter, Status};
use crate::spec::SinkSpec;

/// Heartbeats to the sinks, every 100 ms of frame time.
pub const HEARTBEAT_INTERVAL_US: u64 = 100_000;

/// Where a run's events go. The JSONL and human-readable writers are
/// synchronous (a file or the terminal: nothing is dropped); the sinks each
/// sit behind their own bounded queue and never block the frame loop.
#[derive(Default)]
pub struct Outputs {
    /// JSONL events and status lines.
    pub jsonl: Option<JsonlWriter<Box<dyn Write>>>,
    /// One line per event, for people.
    pub human: Option<Box<dyn Write>>,
    /// Serial, CAN and TUIO sinks.
    pub sinks: Sinks,
    /// Zenoh sinks: the JSONL stream's objects, published.
    #[cfg(feature = "zenoh")]
    pub zenoh: crate::zenoh_out::ZenohOutputs,
    /// Gesture recognition, if asked for: gestures and the commands they are
    /// bound to go to every output as their own events.
    pub gestures: Option<Gestures>,
    /// A progress line for people (frames, frames per second, touches down,
    /// frames dropped), updated every few steps.
    pub progress: Option<indicatif::ProgressBar>,
}

/// The gesture recogniser of a run and the commands its gestures map to.
pub struct Gestures {
    /// The recogniser.
    pub recogniser: Box<Recogniser>,
    /// Gesture-to-command bindings (empty: gestures only, command 0).
    pub map: GestureMap,
    next_id: u16,
}

impl Gestures {
    /// A recogniser with the default thresholds and `map`'s bindings.
    pub fn new(map: GestureMap) -> Self {
        Self {
            recogniser: Box::new(Recogniser::new(GestureConfig::default())),
            map,
            next_id: 0,
        }
    }
}

impl Outputs {
    pub(crate) fn event(&mut self, e: &TouchEvent, fingers: u16) -> std::io::Result<()> {
        if let Some(j) = self.jsonl.as_mut() {
            j.event(e, fingers)?;
        }
        if let Some(h) = self.human.as_mut() {
            writeln!(
                h,
                "frame {:6}  t {:9.3} s  touch {:3} {:6}  u {:7.1} v {:7.1}  ({:7.1}, {:7.1}) mm  fingers {}",
                e.frame,
                e.t_us as f64 / 1e6,
                e.id,
                e.phase.as_str(),
                e.u,
                e.v,
                e.x_mm,
                e.y_mm,
                fingers
            )?;
        }
        self.sinks.push(Output::Touch { event: *e, fingers });
        #[cfg(feature = "zenoh")]
        self.zenoh.touch(e, fingers);
        Ok(())
    }

    /// Feeds a frame's touch events to the recogniser (or, at the end, flushes
    /// it) and sends what it recognised.
    pub(crate) fn gestures(
        &mut self,
        info: FrameInfo,
        events: &[TouchEvent],
        end: bool,
    ) -> std::io::Result<()> {
        let Some(g) = self.gestures.as_mut() else {
            return Ok(());
        };
        let mut found: heapless::Vec<GestureEvent, MAX_EVENTS> = heapless::Vec::new();
        if end {
            g.recogniser.finish(info, &mut found);
        } else {
            g.recogniser.update(info, events, &mut found);
        }
        for e in &found {
            let command = g.map.command_for(e);
            if let Some(j) = self.jsonl.as_mut() {
                j.line(|seq| gesture_line(seq, e))?;
                if let Some(c) = &command {
                    j.line(|seq| command_line(seq, c, &g.map))?;
                }
            }
            #[cfg(feature = "zenoh")]
            {
                self.zenoh.gesture(|seq| gesture_line(seq, e));
                if let Some(c) = &command {
                    self.zenoh.gesture(|seq| command_line(seq, c, &g.map));
                }
            }
            if let Some(h) = self.human.as_mut() {
                let bound =
                    command.map_or(String::new(), |c| format!("  -> command {}", c.command));
                writeln!(
                    h,
                    "frame {:6}  gesture {} with {} finger(s) at u {:7.1} v {:7.1}{bound}",
                    e.frame,
                    e.kind().as_str(),
                    e.fingers.count,
                    e.u,
                    e.v
                )?;
            }
            let gesture = wire::Gesture::from_event(e, g.next_id, command.map_or(0, |c| c.command));
            g.next_id = g.next_id.wrapping_add(1);
            self.sinks.push(Output::Gesture {
                t_us: e.t_us,
                gesture,
            });
        }
        Ok(())
    }

    pub(crate) fn status(&mut self, status: &Status) -> std::io::Result<()> {
        match self.jsonl.as_mut() {
            Some(j) => j.status(status),
            None => Ok(()),
        }
    }

    pub(crate) fn heartbeat(&mut self, status: &Status, calibration_id: u32) {
        let sat = |v: u64| u32::try_from(v).unwrap_or(u32::MAX);
        let heartbeat = Heartbeat {
            frame: status.frame,
            sensor: status.sensor,
            health: status.health,
            fps_centi: (status.fps * 100.0).clamp(0.0, f32::from(u16::MAX)) as u16,
            calibration_id,
            frames_dropped: sat(status.frames_dropped),
            points_dropped: sat(status.points_dropped),
            events_dropped: sat(status.events_dropped),
            sink_dropped: 0,
            touches: status.touches,
            interval_ms: (HEARTBEAT_INTERVAL_US / 1000) as u16,
        };
        self.sinks.push(Output::Heartbeat {
            t_us: status.t_us,
            heartbeat,
        });
        #[cfg(feature = "zenoh")]
        self.zenoh.status(status);
    }

    pub(crate) fn flush(&mut self) -> std::io::Result<()> {
        if let Some(j) = self.jsonl.as_mut() {
            j.flush()?;
        }
        if let Some(h) = self.human.as_mut() {
            h.flush()?;
        }
        Ok(())
    }
}

/// A sink that cannot be opened; the error names the sink.
#[derive(Debug)]
#[non_exhaustive]
pub enum OutputsError {
    /// A second `jsonl` sink (there is one JSONL stream).
    SecondJsonl(Option<PathBuf>),
    /// A `jsonl:FILE` that cannot be created; displays as `<path>: <why>`.
    Create {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// A `serial:` sink's settings do not parse.
    Serial(omnisurf_serial::SerialSpecError),
    /// A `tuio:` sink's settings do not parse, or the display size is not
    /// one it can normalise to.
    Tuio(omnisurf_tuio::TuioSpecError),
    /// A `uinput:` sink's name or display size is one the kernel refuses.
    Uinput(omnisurf_uinput::UinputSpecError),
    /// A sink could not start; displays as `<sink>: <why>`.
    Start {
        /// The sink as given, `serial:...`, `tuio:...` or `uinput:...`.
        sink: String,
        /// Why.
        error: std::io::Error,
    },
    /// A `can:` sink's settings do not parse, or it could not start.
    Can(omnisurf_can::CanSpecError),
    /// A `zenoh:` sink's settings do not parse, or it could not start.
    #[cfg(feature = "zenoh")]
    Zenoh(crate::zenoh_out::ZenohSinkError),
    /// A `ros2:` sink's settings do not parse.
    #[cfg(feature = "zenoh")]
    Ros2Spec(omnisurf_zenoh::Error),
    /// A `ros2:` sink could not start; displays as `ros2:<rest>: <why>`.
    #[cfg(feature = "zenoh")]
    Ros2 {
        /// What follows `ros2:`.
        rest: String,
        /// Why.
        error: omnisurf_zenoh::Error,
    },
    /// A `zenoh:` or `ros2:` sink in a build without Zenoh.
    NoZenoh {
        /// `zenoh` or `ros2`.
        scheme: &'static str,
        /// What follows the scheme.
        rest: String,
    },
}

impl std::fmt::Display for OutputsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::SecondJsonl(path) => {
                write!(f, "only one jsonl sink is allowed (a second one: {path:?})")
            }
            Self::Create { path, error } => write!(f, "{}: {error}", path.display()),
            Self::Serial(e) => write!(f, "{e}"),
            Self::Tuio(e) => write!(f, "{e}"),
            Self::Uinput(e) => write!(f, "{e}"),
            Self::Start { sink, error } => write!(f, "{sink}: {error}"),
            Self::Can(e) => write!(f, "{e}"),
            #[cfg(feature = "zenoh")]
            Self::Zenoh(e) => write!(f, "{e}"),
            #[cfg(feature = "zenoh")]
            Self::Ros2Spec(e) => write!(f, "{e}"),
            #[cfg(feature = "zenoh")]
            Self::Ros2 { rest, error } => write!(f, "ros2:{rest}: {error}"),
            Self::NoZenoh { scheme, rest } => write!(
                f,
                "{scheme}:{rest}: this build has no Zenoh (build with --features zenoh)"
            ),
        }
    }
}

impl std::error::Error for OutputsError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Create { error, .. } | Self::Start { error, .. } => Some(error),
            Self::Serial(e) => Some(e),
            Self::Tuio(e) => Some(e),
            Self::Uinput(e) => Some(e),
            Self::Can(e) => Some(e),
            #[cfg(feature = "zenoh")]
            Self::Zenoh(e) => Some(e),
            #[cfg(feature = "zenoh")]
            Self::Ros2Spec(e) | Self::Ros2 { error: e, .. } => Some(e),
            Self::SecondJsonl(_) | Self::NoZenoh { .. } => None,
        }
    }
}

impl Outputs {
    /// Opens every sink named by `specs`; TUIO positions and the uinput screen
    /// take the display's size.
    pub fn open(specs: &[SinkSpec], (width, height): (u32, u32)) -> Result<Self, OutputsError> {
        let mut out = Self::default();
        let start = |sink: String| move |error: std::io::Error| OutputsError::Start { sink, error };
        for spec in specs {
            match spec {
                SinkSpec::Jsonl(path) if out.jsonl.is_some() => {
                    return Err(OutputsError::SecondJsonl(path.clone()))
                }
                SinkSpec::Jsonl(None) => {
                    out.jsonl = Some(JsonlWriter::new(Box::new(std::io::stdout())))
                }
                SinkSpec::Jsonl(Some(path)) => {
                    let file =
                        std::fs::File::create(path).map_err(|error| OutputsError::Create {
                            path: path.clone(),
                            error,
                        })?;
                    out.jsonl = Some(JsonlWriter::new(Box::new(std::io::BufWriter::new(file))));
                }
                SinkSpec::Stdout => out.human = Some(Box::new(std::io::stdout())),
                SinkSpec::Serial(rest) => {
                    let config = omnisurf_serial::SerialConfig::from_spec(rest)
                        .map_err(OutputsError::Serial)?;
                    out.sinks.add(
                        omnisurf_serial::spawn(config).map_err(start(format!("serial:{rest}")))?,
                    );
                }
                SinkSpec::Can(rest) => out
                    .sinks
                    .add(omnisurf_can::spawn_spec(rest).map_err(OutputsError::Can)?),
                SinkSpec::Tuio(rest) => {
                    let config =
                        omnisurf_tuio::TuioConfig::from_spec(rest, width as f32, height as f32)
                            .map_err(OutputsError::Tuio)?;
                    out.sinks
                        .add(omnisurf_tuio::spawn(config).map_err(start(format!("tuio:{rest}")))?);
                }
                SinkSpec::Uinput(name) => {
                    let config = omnisurf_uinput::UinputConfig::from_spec(name, width, height)
                        .map_err(OutputsError::Uinput)?;
                    out.sinks.add(
                        omnisurf_uinput::spawn(config).map_err(start(format!("uinput:{name}")))?,
                    );
                }
                #[cfg(feature = "zenoh")]
                SinkSpec::Zenoh(rest) => out.zenoh.add(rest).map_err(OutputsError::Zenoh)?,
                #[cfg(feature = "zenoh")]
                SinkSpec::Ros2(rest) => {
                    let spec =
                        omnisurf_zenoh::Ros2Spec::parse(rest).map_err(OutputsError::Ros2Spec)?;
                    let (sink, _) =
                        omnisurf_zenoh::spawn_ros2(&spec, omnisurf_sinks::DEFAULT_CAPACITY)
                            .map_err(|error| OutputsError::Ros2 {
                                rest: rest.clone(),
                                error,
                            })?;
                    out.sinks.add(sink);
                }
                #[cfg(not(feature = "zenoh"))]
                SinkSpec::Zenoh(rest) => return Err(no_zenoh("zenoh", rest)),
                #[cfg(not(feature = "zenoh"))]
                SinkSpec::Ros2(rest) => return Err(no_zenoh("ros2", rest)),
            }
        }
        Ok(out)
    }
}

#[cfg(not(feature = "zenoh"))]
fn no_zenoh(scheme: &'static str, rest: &str) -> OutputsError {
    OutputsError::NoZenoh {
        scheme,
        rest: rest.into(),
    }
}
