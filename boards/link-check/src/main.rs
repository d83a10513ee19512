//! A bare-metal binary around the lateral pipeline, with its own panic
//! handler and no allocator: if omnisurf-core used `std` or `alloc`, this
//! would not compile or link for `thumbv7em-none-eabihf`.
#![no_std]
#![no_main]

use core::panic::PanicInfo;

use omnisurf_core::blob::BlobThresholds;
use omnisurf_core::calib::LateralCalibration;
use omnisurf_core::camera::Intrinsics;
use omnisurf_core::config::MAX_EVENTS;
use omnisurf_core::event::TouchEvent;
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::geometry::{Homography, Polygon, RigidTransform};
use omnisurf_core::io::FrameInfo;
use omnisurf_core::nalgebra::{Matrix3, Vector2, Vector3};
use omnisurf_core::pipeline::Pipeline;
use omnisurf_core::tracker::TrackerConfig;
use omnisurf_core::zone::ZoneSpec;

const WIDTH: u16 = 64;
const HEIGHT: u16 = 8;

#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    loop {}
}

fn run_one_frame() -> Option<usize> {
    let intrinsics = Intrinsics::pinhole(WIDTH, HEIGHT, 60.0, 60.0, 31.5, 3.5);
    let level = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0);
    let square = [Vector2::new(-500.0, 0.0), Vector2::new(500.0, 0.0), Vector2::new(500.0, 2000.0), Vector2::new(-500.0, 2000.0)];
    let calib = LateralCalibration {
        intrinsics,
        zone: ZoneSpec { line: [(0.0, 6.0), (63.0, 6.0)], rows: 4, min_depth_mm: 500.0, max_depth_mm: 2000.0, band_low_mm: -10.0, band_high_mm: 25.0 },
        to_surface: RigidTransform::new_checked(level, Vector3::new(0.0, 0.0, 30.0)).ok()?,
        homography: Homography::new_checked(Matrix3::identity()).ok()?,
        workspace: Polygon::new_checked(&square).ok()?,
        merge_distance_mm: 15.0,
        blobs: BlobThresholds::default(),
        tracker: TrackerConfig::default(),
        masked: heapless::Vec::new(),
    };
    let mut pipeline: Pipeline<256, 8, 4, 8> = Pipeline::new(calib, 0).ok()?;
    let pixels = [1000u16; (WIDTH as usize) * (HEIGHT as usize)];
    let frame = DepthFrame::new_checked(&pixels, WIDTH, HEIGHT, usize::from(WIDTH), 1.0).ok()?;
    let mut events: heapless::Vec<TouchEvent, MAX_EVENTS> = heapless::Vec::new();
    let stats = pipeline.process(&frame, FrameInfo { index: 0, t_us: 0 }, &mut events).ok()?;
    Some(stats.points_kept as usize + events.len())
}

/// The entry point. `no_mangle` is the one unsafe attribute here: it only
/// exports the symbol the linker looks for, and nothing else has that name.
#[allow(unsafe_code)]
#[no_mangle]
pub extern "C" fn _start() -> ! {
    let _ = core::hint::black_box(run_one_frame());
    loop {}
}
