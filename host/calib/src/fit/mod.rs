//! Geometric fitting for lateral calibration (TR-459, section 3.1).
//!
//! Calibration estimates, once and at setup time, the entities the runtime
//! uses: the plane P (a RANSAC plane fit of points traced by a fingertip), the
//! rigid transform {R, t} that maps P to z = 0, the homography H from surface
//! xy to display coordinates (fitted from touched targets), and the workspace
//! polygon Q (the convex hull of a traced region, grown by a margin and reduced
//! to the number of vertices the core can hold).
//!
//! Everything here is `std` and `f64`: calibration runs once on the host, so it
//! can afford SVDs and allocation, and double precision keeps the fits from
//! losing accuracy before the results are rounded once, at the end, into the
//! core's `f32` types by the `to_core` conversions.

use std::fmt;

use omnisurf_core::geometry::GeometryError;

mod frame;
mod homography;
mod hull;
mod plane;
#[cfg(test)]
mod tests;

pub use frame::*;
pub use homography::*;
pub use hull::*;
pub use plane::*;

/// Why a fit could not be made.
#[derive(Debug, Clone, PartialEq)]
pub enum FitError {
    /// The fit needs at least `needed` points and was given `got`.
    TooFewPoints {
        /// Minimum number of points (or correspondences) the fit needs.
        needed: usize,
        /// Number given.
        got: usize,
    },
    /// The input does not determine the result; the text names the step and
    /// the reason, e.g. `"homography fit: targets are collinear"`.
    Degenerate(&'static str),
    /// RANSAC found no model that enough points agree with.
    NoConsensus {
        /// Inliers of the best model found.
        inliers: usize,
        /// Inliers required by `RansacOptions::min_inlier_fraction`.
        needed: usize,
    },
    /// An input or a result holds NaN or infinity.
    NotFinite,
}

impl fmt::Display for FitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooFewPoints { needed, got } => {
                write!(f, "too few points to fit: needed at least {needed}, got {got}")
            }
            Self::Degenerate(why) => write!(f, "degenerate input: {why}"),
            Self::NoConsensus { inliers, needed } => write!(
                f,
                "plane fit: no consensus: the best plane has {inliers} inliers, {needed} are needed \
                 (raise the inlier threshold or collect cleaner points)"
            ),
            Self::NotFinite => f.write_str("a value is not finite (NaN or infinity)"),
        }
    }
}

impl std::error::Error for FitError {}

/// Lets a caller use `?` on the `to_core` conversions inside a fitting step.
impl From<GeometryError> for FitError {
    fn from(e: GeometryError) -> Self {
        match e {
            GeometryError::NotFinite => Self::NotFinite,
            GeometryError::NotARotation => {
                Self::Degenerate("core conversion: rotation is not proper")
            }
            GeometryError::SingularHomography => {
                Self::Degenerate("core conversion: homography is singular")
            }
            GeometryError::TooFewVertices => {
                Self::Degenerate("core conversion: polygon has fewer than 3 vertices")
            }
            GeometryError::TooManyVertices => {
                Self::Degenerate("core conversion: polygon has more vertices than the core holds")
            }
            GeometryError::SelfIntersecting => {
                Self::Degenerate("core conversion: polygon edges cross")
            }
            GeometryError::Degenerate => Self::Degenerate("core conversion: polygon has no area"),
        }
    }
}

/// `value > bound`, false when either is NaN: written as a call so that a
/// check `!above(x, limit)` visibly rejects NaN along with small values.
pub(super) fn above(value: f64, bound: f64) -> bool {
    value > bound
}

/// The median of `values` (sorted in place); `None` when empty.
pub(crate) fn median(values: &mut [f32]) -> Option<f32> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f32::total_cmp);
    Some(values[values.len() / 2])
}
