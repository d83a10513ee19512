//! The errors of the calibration file: which file, which sensor, which
//! field, and the core's own error as the `source()` where there is one.
//!
//! Every message reads as before these were types: `<file>: sensor <id>:
//! <field>: <why>`, because the person reading it has to go and fix that
//! field of that file.

use std::fmt;
use std::io;
use std::path::PathBuf;

use omnisurf_core::bspline::SurfaceError;
use omnisurf_core::calib::CalibError;
use omnisurf_core::camera::IntrinsicsError;
use omnisurf_core::config::MAX_MASKED_PLACES;
use omnisurf_core::geometry::GeometryError;

use crate::sample_mask::MaskError;

/// A problem with one calibration file.
///
/// Displays as `<path>: <what>`, e.g.
/// `calib.toml: sensor 0: homography.matrix: ...`.
#[derive(Debug)]
pub struct CalibFileError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong, naming the field.
    pub kind: CalibFileErrorKind,
}

/// What is wrong with a calibration file (or its text).
#[derive(Debug)]
#[non_exhaustive]
pub enum CalibFileErrorKind {
    /// The file could not be read.
    Read(io::Error),
    /// The text is not valid TOML or does not fit the format (serde's
    /// message, on one line: it names the missing or mistyped key).
    Toml(String),
    /// The file is of another version.
    Version {
        /// The version found in the file.
        found: u32,
    },
    /// The file calibrates no sensor.
    NoSensor,
    /// One sensor's entry is refused.
    Sensor(SensorError),
    /// The file could not be turned into TOML (the serialiser's error).
    Serialize(toml::ser::Error),
    /// The file would be refused when loaded again, so it is not written.
    WouldNotLoad(Box<CalibFileErrorKind>),
    /// Writing the file (or its temporary file, or renaming it) failed.
    Write(io::Error),
}

impl CalibFileError {
    /// An error about `path`.
    pub fn new(path: impl Into<PathBuf>, kind: CalibFileErrorKind) -> Self {
        Self {
            path: path.into(),
            kind,
        }
    }
}

impl fmt::Display for CalibFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.kind)
    }
}

impl std::error::Error for CalibFileError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.kind.source()
    }
}

impl fmt::Display for CalibFileErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read(e) => write!(f, "cannot read: {e}"),
            Self::Toml(message) => f.write_str(message),
            Self::Version { found } => write!(
                f,
                "field `version`: this program reads version {}, found {found}",
                super::VERSION
            ),
            Self::NoSensor => f.write_str("field `sensor`: no sensor calibrated"),
            Self::Sensor(e) => write!(f, "{e}"),
            Self::Serialize(e) => write!(f, "{e}"),
            Self::WouldNotLoad(e) => write!(f, "not written: it would not load again: {e}"),
            Self::Write(e) => write!(f, "cannot write: {e}"),
        }
    }
}

impl std::error::Error for CalibFileErrorKind {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Read(e) | Self::Write(e) => Some(e),
            Self::Sensor(e) => Some(e),
            Self::Serialize(e) => Some(e),
            Self::WouldNotLoad(e) => Some(e.as_ref()),
            _ => None,
        }
    }
}

impl From<SensorError> for CalibFileErrorKind {
    fn from(e: SensorError) -> Self {
        Self::Sensor(e)
    }
}

/// One sensor's entry that the program cannot use.
///
/// Displays as `sensor <id>: <what>`.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorError {
    /// The sensor's number.
    pub sensor: u8,
    /// What is wrong, naming the field.
    pub kind: SensorErrorKind,
}

/// What is wrong with a sensor's entry.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum SensorErrorKind {
    /// The entry is of the other mode than the one asked for
    /// (`"lateral"` or `"surface"`).
    NotMode(&'static str),
    /// A section the sensor's mode needs is absent.
    MissingField {
        /// The field (`zone`, `surface.background_file`...).
        field: &'static str,
        /// Who needs it (`a lateral sensor`, `the background model`).
        needed_by: &'static str,
    },
    /// `camera` was refused.
    Camera(IntrinsicsError),
    /// A transform, homography or polygon was refused; `field` names it.
    Geometry {
        /// `to_surface`, `homography.matrix` or `workspace.polygon_mm`.
        field: &'static str,
        /// The core's reason.
        error: GeometryError,
    },
    /// `zone.masked` holds more places than the core keeps.
    TooManyMasked {
        /// Places found.
        found: usize,
    },
    /// The lateral calibration as a whole was refused.
    Lateral(CalibError),
    /// `surface` (the B-spline) was refused.
    Spline(SurfaceError),
    /// `surface.stride` is zero.
    Stride,
    /// `surface.masked` does not fit the sample grid.
    Masked(MaskError),
    /// The surface calibration as a whole was refused.
    Surface(CalibError),
}

impl SensorError {
    /// The error of sensor `sensor`.
    pub fn new(sensor: u8, kind: SensorErrorKind) -> Self {
        Self { sensor, kind }
    }
}

impl fmt::Display for SensorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "sensor {}: {}", self.sensor, self.kind)
    }
}

impl std::error::Error for SensorError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            SensorErrorKind::Camera(e) => Some(e),
            SensorErrorKind::Geometry { error, .. } => Some(error),
            SensorErrorKind::Lateral(e) | SensorErrorKind::Surface(e) => Some(e),
            SensorErrorKind::Spline(e) => Some(e),
            SensorErrorKind::Masked(e) => Some(e),
            _ => None,
        }
    }
}

impl fmt::Display for SensorErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotMode(mode) => write!(f, "field `mode`: not a {mode} sensor"),
            Self::MissingField { field, needed_by } => {
                write!(f, "missing field `{field}` ({needed_by} needs it)")
            }
            Self::Camera(e) => write!(f, "camera: {e}"),
            Self::Geometry { field, error } => write!(f, "{field}: {error}"),
            Self::TooManyMasked { found } => write!(
                f,
                "zone.masked holds {found} places, at most {MAX_MASKED_PLACES}"
            ),
            Self::Lateral(e) => write!(f, "{e}"),
            Self::Spline(e) => write!(f, "surface: {e}"),
            Self::Stride => f.write_str("field `surface.stride`: must be positive"),
            Self::Masked(e) => write!(f, "field `surface.masked`: {e}"),
            Self::Surface(e) => write!(f, "surface.{e}"),
        }
    }
}

/// A problem with a surface sensor's background file (or with the sensor
/// whose background it is).
#[derive(Debug)]
#[non_exhaustive]
pub enum BackgroundError {
    /// The sensor's entry is refused, so its background cannot be read.
    Sensor(SensorError),
    /// The background file itself: displays as `<path>: <what>`.
    File {
        /// The background file.
        path: PathBuf,
        /// What is wrong with it.
        kind: BackgroundFileError,
    },
}

/// What is wrong with a background file.
#[derive(Debug)]
#[non_exhaustive]
pub enum BackgroundFileError {
    /// Reading it failed.
    Read(io::Error),
    /// Writing it failed.
    Write(io::Error),
    /// It does not start with the magic `OSBG`.
    NotBackground,
    /// It is of another version.
    Version,
    /// Its sample count differs from the calibration's grid (or its length
    /// from its count).
    Samples {
        /// The count in the file.
        found: usize,
        /// The samples of the calibration's grid.
        grid: usize,
    },
    /// A sample's mean or spread is negative or not finite.
    BadSample(usize),
}

impl From<SensorError> for BackgroundError {
    fn from(e: SensorError) -> Self {
        Self::Sensor(e)
    }
}

impl fmt::Display for BackgroundError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Sensor(e) => write!(f, "{e}"),
            Self::File { path, kind } => write!(f, "{}: {kind}", path.display()),
        }
    }
}

impl std::error::Error for BackgroundError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Sensor(e) => Some(e),
            Self::File {
                kind: BackgroundFileError::Read(e) | BackgroundFileError::Write(e),
                ..
            } => Some(e),
            Self::File { .. } => None,
        }
    }
}

impl fmt::Display for BackgroundFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read(e) => write!(f, "cannot read: {e}"),
            Self::Write(e) => write!(f, "cannot write: {e}"),
            Self::NotBackground => f.write_str("not an omnisurf background file"),
            Self::Version => f.write_str("field `version`: this program reads version 1"),
            Self::Samples { found, grid } => write!(
                f,
                "field `samples`: {found}, the calibration's grid has {grid}"
            ),
            Self::BadSample(k) => write!(f, "sample {k}: mean or spread is not a finite depth"),
        }
    }
}
