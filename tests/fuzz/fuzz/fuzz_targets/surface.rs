//! The surface method: an arbitrary B-spline, camera and frames through
//! `BSplineSurface::new_checked`, `fill_map` and `SurfacePipeline`. Must
//! never panic; touch phases stay in order. Input layout: `src/surface.rs`.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    omnisurf_fuzz::surface::surface_case(data);
});
