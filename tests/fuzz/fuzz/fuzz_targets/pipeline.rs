//! The whole lateral pipeline: an arbitrary calibration (intrinsics, zone,
//! rotation from a quaternion or a raw matrix, translation, homography,
//! workspace polygon, thresholds) through `LateralCalibration::new_checked`
//! and `Pipeline::new`, then up to 24 frames of arbitrary contents, sizes
//! and strides, with gaps, time going backwards and `source_lost`.
//!
//! Must never panic; the event stream must keep the invariants of
//! `omnisurf_fuzz::Invariants`. Input layout: `src/lib.rs`.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    omnisurf_fuzz::pipeline_case(data);
});
