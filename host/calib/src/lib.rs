//! Calibration of both methods, made once at setup time on the host: the
//! lateral method's plane P, frame {R, t}, homography H and workspace Q
//! (`calibrate`), the surface method's B-spline, noise model and thresholds
//! (`calibrate_surface`), both from a recording of an empty surface and
//! held targets; and the calibration file that carries them to `run`
//! (`calib_file`), checked before it is saved and when it is loaded.
pub mod bspline_fit;
pub mod calib_file;
pub mod calibrate;
pub mod calibrate_surface;
pub mod error;
pub mod fit;
pub mod sample_mask;
pub mod surface_region;
pub mod targets;

pub use error::CalibrateError;
