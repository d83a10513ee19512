//! A lateral sensor's calibration, checked once so the per-frame path can
//! trust it: every field that can be wrong has its own error naming it.

use crate::blob::BlobThresholds;
use crate::camera::{Intrinsics, IntrinsicsError};
use crate::check::positive;
use crate::config::{MAX_MASKED_PLACES, MAX_POLYGON};
use crate::geometry::{GeometryError, Homography, Polygon, RigidTransform};
use crate::tracker::{TrackerConfig, TrackerConfigError};
use crate::zone::{Zone, ZoneError, ZoneSpec};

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
    /// Places on P where nothing is a touch: things that lay in the zone
    /// while the targets were touched (a cable, a mug's foot), which would
    /// otherwise be touches that never end.
    pub masked: heapless::Vec<MaskedPlace, MAX_MASKED_PLACES>,
}

/// A disc on the surface where nothing is detected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaskedPlace {
    /// Centre on P, mm.
    pub x_mm: f32,
    /// Centre on P, mm.
    pub y_mm: f32,
    /// Radius, mm.
    pub radius_mm: f32,
}

impl MaskedPlace {
    /// Whether (x, y) on P lies inside.
    pub fn contains(&self, x_mm: f32, y_mm: f32) -> bool {
        let (dx, dy) = (x_mm - self.x_mm, y_mm - self.y_mm);
        dx * dx + dy * dy <= self.radius_mm * self.radius_mm
    }
}

/// Which part of a calibration is unusable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CalibError {
    /// The named field holds a value out of its range or not finite.
    Field(&'static str),
    /// The named field was refused by its own type's check, for the reason
    /// it gave.
    Part(&'static str, PartError),
}

/// Why a part of a calibration with its own check (intrinsics, zone,
/// geometry, tracker settings) refused its value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PartError {
    /// The camera intrinsics.
    Intrinsics(IntrinsicsError),
    /// The lateral zone.
    Zone(ZoneError),
    /// A transform, homography or polygon.
    Geometry(GeometryError),
    /// The tracker settings.
    Tracker(TrackerConfigError),
}

/// `From` each part's error, for [`CalibError::part`].
macro_rules! part_error_from {
    ($($variant:ident($error:ty)),* $(,)?) => {
        $(impl From<$error> for PartError {
            fn from(e: $error) -> Self {
                Self::$variant(e)
            }
        })*
    };
}

part_error_from!(
    Intrinsics(IntrinsicsError),
    Zone(ZoneError),
    Geometry(GeometryError),
    Tracker(TrackerConfigError),
);

impl CalibError {
    /// For `map_err`: field `name` was refused by its own check with `e`.
    pub(crate) fn part<E: Into<PartError>>(name: &'static str) -> impl FnOnce(E) -> Self {
        move |e| Self::Part(name, e.into())
    }
}

impl core::fmt::Display for PartError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Intrinsics(e) => write!(f, "{e}"),
            Self::Zone(e) => write!(f, "{e}"),
            Self::Geometry(e) => write!(f, "{e}"),
            Self::Tracker(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for PartError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        Some(match self {
            Self::Intrinsics(e) => e,
            Self::Zone(e) => e,
            Self::Geometry(e) => e,
            Self::Tracker(e) => e,
        })
    }
}

impl core::fmt::Display for CalibError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Field(name) => write!(
                f,
                "calibration field `{name}` is out of range or not finite"
            ),
            Self::Part(name, e) => write!(f, "calibration field `{name}` is refused: {e}"),
        }
    }
}

impl core::error::Error for CalibError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Field(_) => None,
            Self::Part(_, e) => Some(e),
        }
    }
}

/// Checks the placement every calibration has: the camera-to-surface
/// transform, the homography and the workspace polygon, in that order.
pub(crate) fn check_placement<const Q: usize>(
    to_surface: &RigidTransform,
    homography: &Homography,
    workspace: &Polygon<Q>,
) -> Result<(), CalibError> {
    RigidTransform::new_checked(to_surface.rotation, to_surface.translation)
        .map_err(CalibError::part("to_surface"))?;
    Homography::new_checked(*homography.matrix()).map_err(CalibError::part("homography"))?;
    Polygon::<Q>::new_checked(workspace.vertices()).map_err(CalibError::part("workspace"))?;
    Ok(())
}

impl<const Q: usize> LateralCalibration<Q> {
    /// Checks the fields the constructors of the parts do not already check,
    /// and builds the zone.
    pub fn new_checked(self) -> Result<(Self, Zone), CalibError> {
        let intrinsics = self
            .intrinsics
            .new_checked()
            .map_err(CalibError::part("intrinsics"))?;
        let zone = Zone::new_checked(self.zone, &intrinsics).map_err(CalibError::part("zone"))?;
        check_placement(&self.to_surface, &self.homography, &self.workspace)?;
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
        if !self.masked.iter().all(|m| {
            m.x_mm.is_finite()
                && m.y_mm.is_finite()
                && positive(m.radius_mm)
                && m.radius_mm <= 1000.0
        }) {
            return Err(CalibError::Field("masked"));
        }
        let tracker = self
            .tracker
            .new_checked()
            .map_err(CalibError::part("tracker"))?;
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

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use core::error::Error;
    use core::fmt::Write;

    #[test]
    fn a_part_refused_by_its_own_check_keeps_the_reason_and_names_the_field() {
        let e = CalibError::part("zone")(ZoneError::NoRows);
        assert_eq!(
            e,
            CalibError::Part("zone", PartError::Zone(ZoneError::NoRows))
        );
        let mut text = heapless::String::<128>::new();
        write!(text, "{e}").unwrap();
        assert_eq!(
            text,
            "calibration field `zone` is refused: zone must have at least one row"
        );
        assert!(e.source().is_some_and(|s| s.source().is_some()));
        let bad = TrackerConfig {
            gate: f32::NAN,
            ..TrackerConfig::default()
        };
        assert_eq!(
            bad.new_checked().map_err(CalibError::part("tracker")),
            Err(CalibError::Part(
                "tracker",
                PartError::Tracker(TrackerConfigError::BadGate)
            ))
        );
    }
}
