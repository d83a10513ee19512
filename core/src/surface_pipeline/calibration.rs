//! A surface sensor's calibration and the thresholds of the surface method,
//! checked once so the per-frame path can trust them: every field that can
//! be wrong has its own error naming it.

use crate::bspline::BSplineSurface;
use crate::calib::{check_placement, CalibError};
use crate::camera::Intrinsics;
use crate::check::positive;
use crate::config::{MAX_POLYGON, MAX_TIP_POINTS};
use crate::geometry::{Homography, Polygon, RigidTransform};
use crate::surface::{BandSpec, DepthNoise, Grid};
use crate::tracker::TrackerConfig;

/// Thresholds of the surface method, mm unless named otherwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceThresholds {
    /// The candidate band above the surface.
    pub band: BandSpec,
    /// τd: largest 3D distance between neighbouring samples of one blob.
    pub merge_distance_mm: f32,
    /// Samples a blob needs to be a hand, or a part of one (a fingertip cut
    /// off from its finger by a depth jump is 3–10 samples). A smaller blob
    /// low in the band is a fingertip only when it sits on a patch of
    /// image pixels.
    pub min_hand_points: u16,
    /// Fingers are the parts of a hand at most this far above its lowest point.
    pub finger_band_mm: f32,
    /// Samples a finger needs.
    pub min_finger_points: u16,
    /// Samples furthest along the finger that make its tip (1..=16); the
    /// pixels around them give its lowest part.
    pub tip_points: u16,
    /// τ: distance of a touching fingertip's lowest part from the surface.
    pub finger_thickness_mm: f32,
    /// z to start a contact: d* ≤ τ + this. Half of the 10 mm a hover
    /// must be to be told from a touch.
    pub touch_margin_mm: f32,
    /// z to keep a contact (≥ `touch_margin_mm`): the hysteresis.
    pub release_margin_mm: f32,
}

impl Default for SurfaceThresholds {
    fn default() -> Self {
        Self {
            band: BandSpec::default(),
            merge_distance_mm: 15.0,
            min_hand_points: 3,
            finger_band_mm: 18.0,
            min_finger_points: 2,
            tip_points: 6,
            finger_thickness_mm: 7.0,
            touch_margin_mm: 5.0,
            release_margin_mm: 7.0,
        }
    }
}

/// How the distance of a fingertip to the surface is measured.
// The B-spline is 3 KB and the background variant holds nothing; made once
// per calibration, so boxing would buy nothing (and the core never allocates).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum SurfaceModel {
    /// The fitted B-spline: the exact closest-point distance.
    BSpline(BSplineSurface),
    /// The per-pixel background (the baseline): depth difference at the
    /// tip's sample converted to height.
    Background,
}

/// Everything one surface sensor needs at run time, besides the per-sample
/// buffers.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceCalibration<const Q: usize = MAX_POLYGON> {
    /// Camera intrinsics.
    pub intrinsics: Intrinsics,
    /// Camera frame to surface frame (a plane fitted to the empty surface is z = 0).
    pub to_surface: RigidTransform,
    /// H: surface xy (mm) to display (u, v).
    pub homography: Homography,
    /// Q: the workspace in surface xy, mm.
    pub workspace: Polygon<Q>,
    /// The surface model.
    pub model: SurfaceModel,
    /// Sensor noise σ(z), for the band.
    pub noise: DepthNoise,
    /// Image pixels between samples.
    pub stride: u16,
    /// Depth unit of the frames, mm.
    pub depth_unit_mm: f32,
    /// Thresholds.
    pub thresholds: SurfaceThresholds,
    /// Tracker settings.
    pub tracker: TrackerConfig,
}

impl<const Q: usize> SurfaceCalibration<Q> {
    /// Checks every field; the error names the first bad one.
    pub fn new_checked(self) -> Result<Self, CalibError> {
        let intrinsics = self
            .intrinsics
            .new_checked()
            .map_err(CalibError::part("intrinsics"))?;
        check_placement(&self.to_surface, &self.homography, &self.workspace)?;
        if !(self.noise.a_mm.is_finite()
            && self.noise.b_per_mm.is_finite()
            && self.noise.a_mm >= 0.0
            && self.noise.b_per_mm >= 0.0)
        {
            return Err(CalibError::Field("noise"));
        }
        if self.stride == 0 || self.stride > 8 {
            return Err(CalibError::Field("stride"));
        }
        if !positive(self.depth_unit_mm) {
            return Err(CalibError::Field("depth_unit_mm"));
        }
        let t = &self.thresholds;
        if !(t.band.low_mm.is_finite() && t.band.low_mm >= 0.0) {
            return Err(CalibError::Field("band_low_mm"));
        }
        if !(t.band.high_mm.is_finite() && t.band.high_mm > t.band.low_mm) {
            return Err(CalibError::Field("band_high_mm"));
        }
        if !(t.band.noise_sigmas.is_finite() && t.band.noise_sigmas >= 0.0) {
            return Err(CalibError::Field("noise_sigmas"));
        }
        if !positive(t.merge_distance_mm) {
            return Err(CalibError::Field("merge_distance_mm"));
        }
        if !positive(t.finger_band_mm) {
            return Err(CalibError::Field("finger_band_mm"));
        }
        if !(1..=MAX_TIP_POINTS as u16).contains(&t.tip_points) {
            return Err(CalibError::Field("tip_points"));
        }
        if !(t.finger_thickness_mm.is_finite() && t.finger_thickness_mm >= 0.0) {
            return Err(CalibError::Field("finger_thickness_mm"));
        }
        if !positive(t.touch_margin_mm) {
            return Err(CalibError::Field("touch_margin_mm"));
        }
        if !(t.release_margin_mm.is_finite() && t.release_margin_mm >= t.touch_margin_mm) {
            return Err(CalibError::Field("release_margin_mm"));
        }
        let tracker = self
            .tracker
            .new_checked()
            .map_err(CalibError::part("tracker"))?;
        Ok(Self {
            intrinsics,
            tracker,
            ..self
        })
    }

    /// The sample grid of this calibration.
    pub fn grid(&self) -> Option<Grid> {
        Grid::new(self.intrinsics.width, self.intrinsics.height, self.stride)
    }
}
