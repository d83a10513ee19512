//! The surface frame {R, t}: P mapped to z = 0.

use nalgebra::{Matrix3, Vector3};
use omnisurf_core::geometry::{GeometryError, RigidTransform};

use super::*;

// ---------------------------------------------------------------------------
// Surface frame
// ---------------------------------------------------------------------------

/// A rigid transform in `f64`, `surface = rotation * camera + translation`:
/// the calibration keeps this precision while it maps target touches to the
/// surface, and rounds to the core's [`RigidTransform`] once, at the end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidTransform64 {
    /// Rotation R (rows are the surface axes in camera coordinates).
    pub rotation: Matrix3<f64>,
    /// Translation t.
    pub translation: Vector3<f64>,
}

impl RigidTransform64 {
    /// The point in the surface frame.
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }

    /// The core's `f32` transform (checked by `RigidTransform::new_checked`).
    pub fn to_core(&self) -> Result<RigidTransform, GeometryError> {
        RigidTransform::new_checked(self.rotation.cast::<f32>(), self.translation.cast::<f32>())
    }
}

/// Below this length the camera x axis projected on the plane has no usable
/// direction (the camera is rolled so its x axis is the plane normal).
pub(super) const MIN_PROJECTED_AXIS: f64 = 1e-3;

/// Largest departure from orthonormality / unit determinant accepted for R;
/// Gram-Schmidt in `f64` lands many orders of magnitude closer.
pub(super) const ROTATION_TOLERANCE: f64 = 1e-9;

/// The rigid transform {R, t} taking camera coordinates to the surface frame,
/// in the core's `f32` type. See [`surface_frame_f64`].
pub fn surface_frame(plane: &Plane) -> Result<RigidTransform, FitError> {
    Ok(surface_frame_f64(plane)?.to_core()?)
}

/// The rigid transform {R, t} taking camera coordinates to the surface frame:
/// the plane maps to z = 0 and the camera centre (origin) to z > 0 (the normal
/// is oriented toward the camera); the surface x axis is the camera's x axis
/// projected on the plane, so that it runs along the horizon of a lateral
/// camera (if the camera x axis is the plane normal, its y axis is used
/// instead); y = z × x; the surface origin is the foot of the perpendicular
/// from the camera centre, so `t = (0, 0, camera height)`.
///
/// Errors: the camera centre lies on the plane (no side is "toward the
/// camera"), a zero normal, or a frame that is not a proper rotation
/// ([`FitError::Degenerate`]); NaN or infinity ([`FitError::NotFinite`]).
pub fn surface_frame_f64(plane: &Plane) -> Result<RigidTransform64, FitError> {
    if !plane.normal.iter().all(|v| v.is_finite()) || !plane.offset.is_finite() {
        return Err(FitError::NotFinite);
    }
    let length = plane.normal.norm();
    if !above(length, 0.0) {
        return Err(FitError::Degenerate(
            "surface frame: the plane normal is zero",
        ));
    }
    // Re-normalise so that a plane read back from a file with a slightly
    // non-unit normal still gives distances in mm.
    let unit = Plane {
        normal: plane.normal / length,
        offset: plane.offset / length,
    }
    .facing_camera();
    let height = unit.offset;
    if !above(height, 0.0) {
        return Err(FitError::Degenerate(
            "surface frame: the camera centre lies on the plane",
        ));
    }
    let z = unit.normal;
    let x = projected_axis(&z, &Vector3::x())
        .or_else(|| projected_axis(&z, &Vector3::y()))
        .ok_or(FitError::Degenerate(
            "surface frame: no camera axis has a direction on the plane",
        ))?;
    let y = z.cross(&x);
    let rotation = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
    check_rotation(&rotation)?;
    // The foot of the perpendicular, -height * z, must map to the origin:
    // R * (-height * z) + t = 0 and R * z = (0, 0, 1).
    let translation = Vector3::new(0.0, 0.0, height);
    Ok(RigidTransform64 {
        rotation,
        translation,
    })
}

/// `axis` with its component along the unit `normal` removed, normalised
/// (Gram-Schmidt), or `None` when almost nothing is left.
pub(super) fn projected_axis(normal: &Vector3<f64>, axis: &Vector3<f64>) -> Option<Vector3<f64>> {
    let along = axis - normal * normal.dot(axis);
    let norm = along.norm();
    (norm > MIN_PROJECTED_AXIS).then(|| along / norm)
}

/// Refuses a frame that is not orthonormal with determinant +1: a reflected
/// frame would mirror every touch.
pub(super) fn check_rotation(r: &Matrix3<f64>) -> Result<(), FitError> {
    let orthonormal = (r.transpose() * r - Matrix3::identity()).abs().max() <= ROTATION_TOLERANCE;
    if !orthonormal || (r.determinant() - 1.0).abs() > ROTATION_TOLERANCE {
        return Err(FitError::Degenerate(
            "surface frame: the axes do not form a proper rotation",
        ));
    }
    Ok(())
}
