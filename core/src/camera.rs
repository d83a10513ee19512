//! Pinhole intrinsics with optional Brown-Conrady distortion, and the
//! deprojection of a pixel and depth to a 3D point in the camera frame.
//!
//! Camera frame: x right, y down, z along the optical axis, millimetres.

use nalgebra::Vector3;

/// Brown-Conrady distortion coefficients (OpenCV order k1 k2 p1 p2 k3).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Distortion {
    /// Radial r² coefficient.
    pub k1: f32,
    /// Radial r⁴ coefficient.
    pub k2: f32,
    /// Tangential coefficient 1.
    pub p1: f32,
    /// Tangential coefficient 2.
    pub p2: f32,
    /// Radial r⁶ coefficient.
    pub k3: f32,
}

/// Camera intrinsics in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Image width in pixels.
    pub width: u16,
    /// Image height in pixels.
    pub height: u16,
    /// Focal length along x, pixels.
    pub fx: f32,
    /// Focal length along y, pixels.
    pub fy: f32,
    /// Principal point x, pixels.
    pub cx: f32,
    /// Principal point y, pixels.
    pub cy: f32,
    /// Lens distortion, if the depth image is not rectified.
    pub distortion: Option<Distortion>,
}

/// Why a set of intrinsics was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum IntrinsicsError {
    /// Width or height is zero.
    EmptyImage,
    /// A focal length is not finite and positive.
    BadFocalLength,
    /// The principal point is not finite.
    BadPrincipalPoint,
    /// A distortion coefficient is not finite.
    BadDistortion,
}

impl core::fmt::Display for IntrinsicsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::EmptyImage => "image width and height must be non-zero",
            Self::BadFocalLength => "focal lengths fx, fy must be finite and positive",
            Self::BadPrincipalPoint => "principal point cx, cy must be finite",
            Self::BadDistortion => "distortion coefficients must be finite",
        })
    }
}

impl core::error::Error for IntrinsicsError {}

/// Fixed-point iterations used to undo distortion; enough for the
/// distortions of depth cameras (|k1| < 0.3) to converge below 0.01 px.
const UNDISTORT_ITERATIONS: usize = 8;

impl Intrinsics {
    /// Intrinsics of an ideal pinhole camera without distortion.
    pub const fn pinhole(width: u16, height: u16, fx: f32, fy: f32, cx: f32, cy: f32) -> Self {
        Self {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            distortion: None,
        }
    }

    /// Intrinsics of a `width` x `height` pinhole camera with the given
    /// horizontal and vertical field of view (radians) and a centred
    /// principal point: what a live source that reports only its field of
    /// view (OpenNI2, a V4L2 camera's data sheet) gives.
    pub fn from_fov(
        width: u16,
        height: u16,
        hfov_rad: f32,
        vfov_rad: f32,
    ) -> Result<Self, IntrinsicsError> {
        let focal = |pixels: u16, fov: f32| {
            if fov.is_finite() && fov > 0.0 && fov < core::f32::consts::PI {
                f32::from(pixels) / 2.0 / libm::tanf(fov / 2.0)
            } else {
                f32::NAN
            }
        };
        Self::pinhole(
            width,
            height,
            focal(width, hfov_rad),
            focal(height, vfov_rad),
            (f32::from(width) - 1.0) / 2.0,
            (f32::from(height) - 1.0) / 2.0,
        )
        .new_checked()
    }

    /// Checks that every field is usable, so later arithmetic cannot go wrong.
    pub fn new_checked(self) -> Result<Self, IntrinsicsError> {
        if self.width == 0 || self.height == 0 {
            return Err(IntrinsicsError::EmptyImage);
        }
        if !(self.fx.is_finite() && self.fy.is_finite() && self.fx > 0.0 && self.fy > 0.0) {
            return Err(IntrinsicsError::BadFocalLength);
        }
        if !(self.cx.is_finite() && self.cy.is_finite()) {
            return Err(IntrinsicsError::BadPrincipalPoint);
        }
        if let Some(d) = self.distortion {
            if ![d.k1, d.k2, d.p1, d.p2, d.k3].iter().all(|c| c.is_finite()) {
                return Err(IntrinsicsError::BadDistortion);
            }
        }
        Ok(self)
    }

    /// Normalised image coordinates (x/z, y/z) of the ray through pixel (u, v).
    pub fn ray(&self, u: f32, v: f32) -> (f32, f32) {
        let xd = (u - self.cx) / self.fx;
        let yd = (v - self.cy) / self.fy;
        match self.distortion {
            None => (xd, yd),
            Some(d) => undistort(&d, xd, yd),
        }
    }

    /// The 3D point (mm, camera frame) seen at pixel (u, v) with depth `z_mm`.
    ///
    /// Depth is the distance along the optical axis (as depth cameras report),
    /// not along the ray.
    pub fn deproject(&self, u: f32, v: f32, z_mm: f32) -> Vector3<f32> {
        let (x, y) = self.ray(u, v);
        Vector3::new(x * z_mm, y * z_mm, z_mm)
    }

    /// The pixel (u, v) where a camera-frame point is imaged, or `None` when
    /// the point is not in front of the camera.
    pub fn project(&self, p: &Vector3<f32>) -> Option<(f32, f32)> {
        if p.z <= 0.0 || !p.z.is_finite() {
            return None;
        }
        let (mut x, mut y) = (p.x / p.z, p.y / p.z);
        if let Some(d) = self.distortion {
            (x, y) = distort(&d, x, y);
        }
        Some((self.fx * x + self.cx, self.fy * y + self.cy))
    }
}

fn distort(d: &Distortion, x: f32, y: f32) -> (f32, f32) {
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
    let xd = x * radial + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x);
    let yd = y * radial + d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y;
    (xd, yd)
}

/// Inverts [`distort`] by fixed-point iteration (bounded, so it cannot hang).
fn undistort(d: &Distortion, xd: f32, yd: f32) -> (f32, f32) {
    let (mut x, mut y) = (xd, yd);
    for _ in 0..UNDISTORT_ITERATIONS {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
        let dx = 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x);
        let dy = d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y;
        if radial.abs() < 1e-6 {
            break;
        }
        x = (xd - dx) / radial;
        y = (yd - dy) / radial;
    }
    (x, y)
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;

    fn xtion() -> Intrinsics {
        Intrinsics::pinhole(640, 480, 570.3, 570.3, 319.5, 239.5)
    }

    #[test]
    fn deproject_then_project_is_identity() {
        let cam = xtion();
        let p = cam.deproject(100.0, 400.0, 1234.0);
        let (u, v) = cam.project(&p).unwrap_or((f32::NAN, f32::NAN));
        assert!((u - 100.0).abs() < 1e-3 && (v - 400.0).abs() < 1e-3);
        assert!((p.z - 1234.0).abs() < 1e-3);
    }

    #[test]
    fn distortion_round_trips_to_a_hundredth_of_a_pixel() {
        let mut cam = xtion();
        cam.distortion = Some(Distortion {
            k1: 0.12,
            k2: -0.2,
            p1: 0.001,
            p2: -0.002,
            k3: 0.05,
        });
        for &(u, v) in &[(0.0, 0.0), (639.0, 479.0), (320.0, 10.0), (50.0, 300.0)] {
            let p = cam.deproject(u, v, 1000.0);
            let (u2, v2) = cam.project(&p).unwrap_or((f32::NAN, f32::NAN));
            assert!(
                (u2 - u).abs() < 0.01 && (v2 - v).abs() < 0.01,
                "{u},{v} -> {u2},{v2}"
            );
        }
    }

    #[test]
    fn bad_intrinsics_are_refused() {
        let mut cam = xtion();
        cam.fx = 0.0;
        assert_eq!(cam.new_checked(), Err(IntrinsicsError::BadFocalLength));
        let mut cam = xtion();
        cam.width = 0;
        assert_eq!(cam.new_checked(), Err(IntrinsicsError::EmptyImage));
        let mut cam = xtion();
        cam.cy = f32::NAN;
        assert_eq!(cam.new_checked(), Err(IntrinsicsError::BadPrincipalPoint));
        assert!(xtion().new_checked().is_ok());
    }

    #[test]
    fn points_behind_the_camera_do_not_project() {
        assert_eq!(xtion().project(&Vector3::new(0.0, 0.0, -5.0)), None);
    }
}
