//! A lateral sensor's calibration, checked once so the per-frame path can
//! trust it: every field that can be wrong has its own error naming it.

use crate::blob::BlobThresholds;
use crate::camera::Intrinsics;
use crate::config::MAX_POLYGON;
use crate::geometry::{Homography, Polygon, RigidTransform};
use crate::tracker::TrackerConfig;
use crate::zone::{Zone, ZoneSpec};

/// Everything one lateral sensor needs at run time.
#[derive(Debug, Clone, PartialEq)]
pub struct LateralCalibration<const Q: usize = MAX_POLYGON> {
    /// Camera intrinsics.
    pub intrinsics: Intrinsics,
    /// Zone Z.
    pub zone: ZoneSpec,
    /// {R, t}: camera frame to surface frame (P is z = 0).
    pub to_surface: RigidTransform,
    /// H: surface xy (mm) to display (u, v).
    pub homography: Homography,
    /// Q: the workspace on P, mm.
    pub workspace: Polygon<Q>,
    /// τd: largest 3D distance between neighbouring points of one blob, mm.
    pub merge_distance_mm: f32,
    /// Blob thresholds (τs, τb, touch height).
    pub blobs: BlobThresholds,
    /// Tracker settings (τt, dwell, coast).
    pub tracker: TrackerConfig,
}

/// Which part of a calibration is unusable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CalibError {
    /// The named field holds a value out of its range or not finite.
    Field(&'static str),
}

impl core::fmt::Display for CalibError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Field(name) => write!(
                f,
                "calibration field `{name}` is out of range or not finite"
            ),
        }
    }
}

impl core::error::Error for CalibError {}

fn positive(v: f32) -> bool {
    v.is_finite() && v > 0.0
}

impl<const Q: usize> LateralCalibration<Q> {
    /// Checks the fields the constructors of the parts do not already check,
    /// and builds the zone.
    pub fn new_checked(self) -> Result<(Self, Zone), CalibError> {
        let intrinsics = self
            .intrinsics
            .new_checked()
            .map_err(|_| CalibError::Field("intrinsics"))?;
        let zone =
            Zone::new_checked(self.zone, &intrinsics).map_err(|_| CalibError::Field("zone"))?;
        RigidTransform::new_checked(self.to_surface.rotation, self.to_surface.translation)
            .map_err(|_| CalibError::Field("to_surface"))?;
        Homography::new_checked(*self.homography.matrix())
            .map_err(|_| CalibError::Field("homography"))?;
        Polygon::<Q>::new_checked(self.workspace.vertices())
            .map_err(|_| CalibError::Field("workspace"))?;
        if !positive(self.merge_distance_mm) {
            return Err(CalibError::Field("merge_distance_mm"));
        }
        let b = &self.blobs;
        if !(positive(b.min_width_mm)
            && positive(b.max_width_mm)
            && b.min_width_mm < b.max_width_mm)
        {
            return Err(CalibError::Field("width"));
        }
        if !b.touch_height_mm.is_finite() {
            return Err(CalibError::Field("touch_height_mm"));
        }
        if !(b.release_height_mm.is_finite() && b.release_height_mm >= b.touch_height_mm) {
            return Err(CalibError::Field("release_height_mm"));
        }
        if !positive(b.tip_band_mm) {
            return Err(CalibError::Field("tip_band_mm"));
        }
        let tracker = self
            .tracker
            .new_checked()
            .map_err(|_| CalibError::Field("tracker"))?;
        Ok((
            Self {
                intrinsics,
                tracker,
                ..self
            },
            zone,
        ))
    }
}
