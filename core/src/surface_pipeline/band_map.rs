//! The surface map: per grid sample, the candidate band above the surface
//! and the surface's depth, filled once per calibration from its model into
//! the caller's buffers.

use crate::calib::CalibError;
use crate::geometry::Region;
use crate::surface::{self, BackgroundPixel, Band, MapSetup, SurfaceDepth};

use super::calibration::{SurfaceCalibration, SurfaceModel};

/// The caller's per-sample buffers, filled from the calibration's model.
#[derive(Debug)]
pub struct SurfaceMap<'a> {
    /// Candidate bands, one per grid sample.
    pub bands: &'a [Band],
    /// Surface depths, one per grid sample.
    pub depths: &'a [SurfaceDepth],
}

/// Why a surface map could not be made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum MapError {
    /// The calibration is unusable.
    Calib(CalibError),
    /// A buffer is not one entry per grid sample.
    BufferSize,
    /// The background model is needed (the calibration's model is the
    /// background) and was not given, or the B-spline given for a
    /// background calibration.
    WrongModel,
    /// No sample sees the surface inside the workspace.
    NothingVisible,
}

impl core::fmt::Display for MapError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Calib(e) => write!(f, "{e}"),
            Self::BufferSize => write!(f, "surface map buffers are not one entry per grid sample"),
            Self::WrongModel => write!(f, "the background model is missing or not expected"),
            Self::NothingVisible => write!(f, "no sample sees the surface inside the workspace"),
        }
    }
}

impl core::error::Error for MapError {}

/// Fills the caller's buffers for `calib` (with `background` when the
/// model is the background). Returns the samples that see the surface in Q.
pub fn fill_map<const Q: usize>(
    calib: &SurfaceCalibration<Q>,
    background: Option<&[BackgroundPixel]>,
    bands: &mut [Band],
    depths: &mut [SurfaceDepth],
) -> Result<usize, MapError> {
    let calib = calib.clone().new_checked().map_err(MapError::Calib)?;
    let grid = calib
        .grid()
        .ok_or(MapError::Calib(CalibError::Field("stride")))?;
    if bands.len() != grid.len() || depths.len() != grid.len() {
        return Err(MapError::BufferSize);
    }
    let region = Region::new(calib.workspace.clone());
    let setup = MapSetup {
        intrinsics: &calib.intrinsics,
        to_surface: &calib.to_surface,
        workspace: &region,
        grid,
        band: calib.thresholds.band,
        depth_unit_mm: calib.depth_unit_mm,
    };
    let seen = match (&calib.model, background) {
        (SurfaceModel::BSpline(s), None) => {
            surface::fill_from_bspline(&setup, s, &calib.noise, bands, depths)
        }
        (SurfaceModel::Background, Some(bg)) if bg.len() == grid.len() => {
            surface::fill_from_background(&setup, bg, bands, depths)
        }
        _ => return Err(MapError::WrongModel),
    };
    if seen == 0 {
        return Err(MapError::NothingVisible);
    }
    Ok(seen)
}
