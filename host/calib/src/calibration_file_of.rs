//! The calibration file a lateral calibration makes, in one place, so that
//! `omnisurf calibrate` and the console's guided calibration write the same
//! file from the same fit.

use omnisurf_core::calib::LateralCalibration;

use crate::calib_file::{CalibrationFile, PlaneSection, SensorCalibration, VERSION};
use crate::calibrate::LateralReport;

/// The file of one lateral sensor (id 0), its figures from `report`.
pub fn lateral_file(
    calib: &LateralCalibration,
    plane: PlaneSection,
    report: &LateralReport,
    depth_unit_mm: f32,
) -> CalibrationFile {
    let sensor = SensorCalibration::from_core(
        0,
        depth_unit_mm,
        calib,
        plane,
        report.homography_rms_px,
        report.targets_used as u32,
    );
    CalibrationFile {
        version: VERSION,
        sensor: vec![sensor],
    }
}
