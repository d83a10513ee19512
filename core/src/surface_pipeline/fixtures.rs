//! What the tests of the surface pipeline share: a camera 1 m above a flat
//! surface, its map, and frames of a hand over it.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use heapless::Vec;
use nalgebra::{Matrix3, Vector2, Vector3};

use crate::bspline::BSplineSurface;
use crate::camera::Intrinsics;
use crate::frame::DepthFrame;
use crate::geometry::{Homography, Polygon, RigidTransform};
use crate::stats::FrameStats;
use crate::surface::{Band, DepthNoise, SurfaceDepth};
use crate::tracker::{Detection, TrackerConfig};

use super::{
    fill_map, SurfaceCalibration, SurfaceDetector, SurfaceMap, SurfaceModel, SurfaceThresholds,
};

pub(super) const W: u16 = 64;
pub(super) const H: u16 = 48;
pub(super) const N: usize = W as usize * H as usize;
/// Samples of the 2-pixel grid.
pub(super) const S: usize = (W as usize / 2) * (H as usize / 2);

/// A camera 1 m above a flat surface (a bicubic patch at z = 0), 1.67 mm a pixel.
pub(super) fn calibration() -> SurfaceCalibration<4> {
    let knots = [0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0];
    let mut control: Vec<Vector3<f32>, 16> = Vec::new();
    for i in 0..4 {
        for j in 0..4 {
            let g = |k: i32| -100.0 + 200.0 * k as f32 / 3.0;
            control.push(Vector3::new(g(i), g(j), 0.0)).unwrap();
        }
    }
    let surface = BSplineSurface::new_checked((3, 3), &knots, &knots, (4, 4), &control).unwrap();
    let down = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
    SurfaceCalibration {
        intrinsics: Intrinsics::pinhole(W, H, 600.0, 600.0, 31.5, 23.5),
        to_surface: RigidTransform::new_checked(down, Vector3::new(0.0, 0.0, 1000.0)).unwrap(),
        homography: Homography::new_checked(Matrix3::identity()).unwrap(),
        workspace: Polygon::new_checked(&[
            Vector2::new(-90.0, -90.0),
            Vector2::new(90.0, -90.0),
            Vector2::new(90.0, 90.0),
            Vector2::new(-90.0, 90.0),
        ])
        .unwrap(),
        model: SurfaceModel::BSpline(surface),
        noise: DepthNoise {
            a_mm: 0.2,
            b_per_mm: 0.0,
        },
        stride: 2,
        depth_unit_mm: 1.0,
        thresholds: SurfaceThresholds {
            finger_thickness_mm: 15.0,
            ..SurfaceThresholds::default()
        },
        tracker: TrackerConfig::default(),
    }
}

/// The empty surface at 1000 mm, a palm 75 mm up on rows 28.. and a
/// finger on rows 8..28 whose tip is `finger_mm` up, rising to the palm.
pub(super) fn frame(finger_mm: u16) -> [u16; N] {
    let mut px = [1000u16; N];
    for y in 0..H {
        for x in 0..W {
            let i = usize::from(y) * usize::from(W) + usize::from(x);
            if (28..48).contains(&y) && (12..52).contains(&x) {
                px[i] = 925;
            } else if (8..28).contains(&y) && (27..37).contains(&x) {
                // Rising from the tip (row 8) to the palm's height at row 28.
                let rise = (75 - finger_mm.min(75)) * (y - 8) / 20;
                px[i] = 1000 - finger_mm - rise;
            }
        }
    }
    px
}

/// The calibration of [`calibration`] with its filled map.
pub(super) struct Mapped {
    pub(super) calib: SurfaceCalibration<4>,
    pub(super) bands: [Band; S],
    pub(super) depths: [SurfaceDepth; S],
    /// The samples that see the surface.
    pub(super) seen: usize,
}

impl Mapped {
    pub(super) fn new() -> Self {
        Self::with(calibration())
    }

    /// The map of `calib`.
    pub(super) fn with(calib: SurfaceCalibration<4>) -> Self {
        let mut bands = [Band::EMPTY; S];
        let mut depths = [SurfaceDepth::default(); S];
        let seen = fill_map(&calib, None, &mut bands, &mut depths).unwrap();
        Self {
            calib,
            bands,
            depths,
            seen,
        }
    }

    pub(super) fn map(&self) -> SurfaceMap<'_> {
        SurfaceMap {
            bands: &self.bands,
            depths: &self.depths,
        }
    }

    pub(super) fn detector(&self) -> SurfaceDetector<'_, 1024, 8, 4> {
        SurfaceDetector::new(self.calib.clone(), self.map(), 0).unwrap()
    }
}

/// A hand 40 mm up over rows 10..40 and columns 10..30, and `patches`
/// (rows, columns, depth) beside it.
pub(super) fn hand_and(
    patches: &[(core::ops::Range<usize>, core::ops::Range<usize>, u16)],
) -> [u16; N] {
    let mut px = [1000u16; N];
    fill(&mut px, 10..40, 10..30, 960);
    for (ys, xs, depth) in patches {
        fill(&mut px, ys.clone(), xs.clone(), *depth);
    }
    px
}

/// Detections of one frame.
pub(super) fn detect_frame(
    d: &mut SurfaceDetector<'_, 1024, 8, 4>,
    px: &[u16; N],
) -> (Vec<Detection, 8>, FrameStats) {
    let f = DepthFrame::new_checked(px, W, H, usize::from(W), 1.0).unwrap();
    let mut out: Vec<Detection, 8> = Vec::new();
    let mut stats = FrameStats::default();
    d.detect(&f, &mut out, &mut stats).unwrap();
    (out, stats)
}

/// Sets the pixels of rows `ys` and columns `xs` to `depth`.
pub(super) fn fill(
    px: &mut [u16; N],
    ys: core::ops::Range<usize>,
    xs: core::ops::Range<usize>,
    depth: u16,
) {
    for y in ys {
        for x in xs.clone() {
            px[y * usize::from(W) + x] = depth;
        }
    }
}
