//! A surface sensor's map (the bands and surface depths per sample), and
//! a surface sensor's calibration file loaded with its map.

use std::path::{Path, PathBuf};

use omnisurf_core::surface::{BackgroundPixel, Band, SurfaceDepth};
use omnisurf_core::surface_pipeline::{fill_map, MapError, SurfaceCalibration, SurfaceMap};

use crate::calib_file::{BackgroundError, SensorCalibration, SensorError};
use crate::sample_mask::SampleMask;

/// Buffers of a surface map, owned, for [`SurfaceMap`] to borrow.
#[derive(Debug, Clone, Default)]
pub struct MapBuffers {
    /// Bands per sample.
    pub bands: Vec<Band>,
    /// Surface depths per sample.
    pub depths: Vec<SurfaceDepth>,
}

impl MapBuffers {
    /// Fills the buffers for `calib`, nothing detected where `mask` says.
    pub fn new(
        calib: &SurfaceCalibration,
        background: Option<&[BackgroundPixel]>,
        mask: &SampleMask,
    ) -> Result<Self, MapBuffersError> {
        let grid = calib.grid().ok_or(MapBuffersError::Stride)?;
        let mut b = Self {
            bands: vec![Band::EMPTY; grid.len()],
            depths: vec![SurfaceDepth::default(); grid.len()],
        };
        fill_map(calib, background, &mut b.bands, &mut b.depths).map_err(MapBuffersError::Map)?;
        mask.apply(&mut b.bands, grid.cols);
        Ok(b)
    }

    /// The map the detector reads.
    pub fn map(&self) -> SurfaceMap<'_> {
        SurfaceMap {
            bands: &self.bands,
            depths: &self.depths,
        }
    }
}

/// Why [`MapBuffers::new`] cannot fill a surface map.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum MapBuffersError {
    /// The calibration's stride is not positive: it has no sample grid.
    Stride,
    /// The core refused the calibration or the background.
    Map(MapError),
}

impl std::fmt::Display for MapBuffersError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Stride => f.write_str("surface: stride must be positive"),
            Self::Map(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for MapBuffersError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Stride => None,
            Self::Map(e) => Some(e),
        }
    }
}

/// A surface sensor's calibration and its filled map, from a loaded file.
pub fn load_surface(
    sensor: &SensorCalibration,
    path: &Path,
) -> Result<
    (
        omnisurf_core::surface_pipeline::SurfaceCalibration,
        MapBuffers,
    ),
    SurfaceLoadError,
> {
    let sensor_error = |error| SurfaceLoadError::Sensor {
        path: path.to_owned(),
        error,
    };
    let calib = sensor.to_surface_core().map_err(sensor_error)?;
    let background = sensor
        .load_background(path)
        .map_err(SurfaceLoadError::Background)?;
    let mask = sensor.sample_mask().map_err(sensor_error)?;
    let maps = MapBuffers::new(&calib, background.as_deref(), &mask).map_err(|error| {
        SurfaceLoadError::Map {
            path: path.to_owned(),
            error,
        }
    })?;
    Ok((calib, maps))
}

/// Why [`load_surface`] cannot use a surface sensor of a loaded file. All
/// but `Background` display as `<path>: <error>` (the background's error
/// names its own file).
#[derive(Debug)]
#[non_exhaustive]
pub enum SurfaceLoadError {
    /// The sensor's entry or its mask is refused.
    Sensor {
        /// The calibration file.
        path: PathBuf,
        /// The sensor's error.
        error: SensorError,
    },
    /// Its background file cannot be read or does not fit.
    Background(BackgroundError),
    /// The map cannot be filled from the calibration and background.
    Map {
        /// The calibration file.
        path: PathBuf,
        /// Why.
        error: MapBuffersError,
    },
}

impl std::fmt::Display for SurfaceLoadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Sensor { path, error } => write!(f, "{}: {error}", path.display()),
            Self::Background(e) => write!(f, "{e}"),
            Self::Map { path, error } => write!(f, "{}: {error}", path.display()),
        }
    }
}

impl std::error::Error for SurfaceLoadError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Sensor { error, .. } => Some(error),
            Self::Background(e) => Some(e),
            Self::Map { error, .. } => Some(error),
        }
    }
}
