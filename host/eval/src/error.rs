//! The error of an evaluation, a benchmark or the demo: the error it met,
//! kept as the `source()`, and displayed as that error says it (a file's
//! error names the file).

use std::path::{Path, PathBuf};

/// Why an evaluation, a benchmark or the demo stopped.
#[derive(Debug)]
#[non_exhaustive]
pub enum EvalError {
    /// A directory or file cannot be made, written or read; displays as
    /// `<path>: <why>`.
    Io {
        /// The file or directory.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// A scenario cannot be simulated or written.
    Scenario(omnisurf_runtime::scenarios::ScenarioError),
    /// A recording or a targets file cannot be read or written.
    Replay(omnisurf_replay::ReplayError),
    /// The calibration refused the session.
    Calibration(omnisurf_calib::CalibrateError),
    /// A calibration file cannot be written or read back.
    CalibFile(omnisurf_calib::calib_file::CalibFileError),
    /// The calibration cannot make a detector.
    Detector(omnisurf_core::calib::CalibError),
    /// The sensors cannot be set up from the calibrations.
    Sensors(omnisurf_runtime::sensors::SensorsError),
    /// The run loop stopped early.
    Run(omnisurf_runtime::run::RunError),
    /// A picture cannot be written.
    Picture(omnisurf_picture::SaveError),
    /// Another library's error (a frame, a map, a serial port, a Zenoh
    /// link, a JSON report, an io error with no file to name).
    Other(Box<dyn std::error::Error + Send + Sync>),
    /// What the harness found wrong, in its own words (a session with no
    /// frame to measure, a worker that panicked, an option it refuses).
    Failed(String),
    /// One of these, met while doing `what`; displays as `<what>: <error>`.
    Context {
        /// What was being done (a rig, a frame, a step).
        what: String,
        /// The error met.
        error: Box<EvalError>,
    },
}

impl EvalError {
    /// An io error on `path`.
    pub fn io(path: &Path, error: std::io::Error) -> Self {
        Self::Io {
            path: path.to_owned(),
            error,
        }
    }

    /// Another library's error.
    pub fn other(error: impl std::error::Error + Send + Sync + 'static) -> Self {
        Self::Other(Box::new(error))
    }

    /// This error, met while doing `what`.
    pub fn context(self, what: impl Into<String>) -> Self {
        Self::Context {
            what: what.into(),
            error: Box::new(self),
        }
    }
}

impl std::fmt::Display for EvalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io { path, error } => write!(f, "{}: {error}", path.display()),
            Self::Scenario(e) => write!(f, "{e}"),
            Self::Replay(e) => write!(f, "{e}"),
            Self::Calibration(e) => write!(f, "{e}"),
            Self::CalibFile(e) => write!(f, "{e}"),
            Self::Detector(e) => write!(f, "{e}"),
            Self::Sensors(e) => write!(f, "{e}"),
            Self::Run(e) => write!(f, "{e}"),
            Self::Picture(e) => write!(f, "{e}"),
            Self::Other(e) => write!(f, "{e}"),
            Self::Failed(words) => f.write_str(words),
            Self::Context { what, error } => write!(f, "{what}: {error}"),
        }
    }
}

impl std::error::Error for EvalError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io { error, .. } => Some(error),
            Self::Scenario(e) => Some(e),
            Self::Replay(e) => Some(e),
            Self::Calibration(e) => Some(e),
            Self::CalibFile(e) => Some(e),
            Self::Detector(e) => Some(e),
            Self::Sensors(e) => Some(e),
            Self::Run(e) => Some(e),
            Self::Picture(e) => Some(e),
            Self::Other(e) => Some(e.as_ref()),
            Self::Failed(_) => None,
            Self::Context { error, .. } => Some(error.as_ref()),
        }
    }
}

macro_rules! from {
    ($($variant:ident($t:ty)),* $(,)?) => {
        $(impl From<$t> for EvalError {
            fn from(e: $t) -> Self {
                Self::$variant(e)
            }
        })*
    };
}

from!(
    Scenario(omnisurf_runtime::scenarios::ScenarioError),
    Replay(omnisurf_replay::ReplayError),
    Calibration(omnisurf_calib::CalibrateError),
    CalibFile(omnisurf_calib::calib_file::CalibFileError),
    Detector(omnisurf_core::calib::CalibError),
    Sensors(omnisurf_runtime::sensors::SensorsError),
    Run(omnisurf_runtime::run::RunError),
    Picture(omnisurf_picture::SaveError),
    Failed(String),
);

macro_rules! other {
    ($($(#[$cfg:meta])* $t:ty),* $(,)?) => {
        $($(#[$cfg])* impl From<$t> for EvalError {
            fn from(e: $t) -> Self {
                Self::other(e)
            }
        })*
    };
}

other!(
    std::io::Error,
    serde_json::Error,
    serialport::Error,
    omnisurf_core::frame::FrameError,
    omnisurf_core::geometry::GeometryError,
    omnisurf_core::surface_pipeline::MapError,
    omnisurf_frames::ReadError,
    omnisurf_calib::calib_file::SensorError,
    omnisurf_calib::calibrate_surface::MapBuffersError,
    #[cfg(feature = "zenoh")]
    omnisurf_zenoh::Error,
    #[cfg(feature = "zenoh")]
    omnisurf_runtime::remote::PublishError,
    #[cfg(feature = "zenoh")]
    omnisurf_runtime::zenoh_out::ZenohSinkError,
);

impl From<&str> for EvalError {
    fn from(words: &str) -> Self {
        Self::Failed(words.into())
    }
}
