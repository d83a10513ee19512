//! The surface method under arbitrary input: a B-spline from arbitrary
//! degrees, knots and control points through `BSplineSurface::new_checked`;
//! evaluation, closest points and ray hits at arbitrary points; then a
//! camera over it, `fill_map` and the surface pipeline over frames of
//! arbitrary depths, with `source_lost`. Nothing may panic, and the events
//! keep their phases in order per touch id.

use heapless::Vec;
use omnisurf_core::bspline::BSplineSurface;
use omnisurf_core::camera::Intrinsics;
use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::geometry::{Homography, Polygon, RigidTransform};
use omnisurf_core::io::FrameInfo;
use omnisurf_core::nalgebra::{Matrix3, Vector2, Vector3};
use omnisurf_core::surface::{Band, DepthNoise, SurfaceDepth};
use omnisurf_core::surface_pipeline::{
    fill_map, SurfaceCalibration, SurfaceMap, SurfaceModel, SurfacePipeline, SurfaceThresholds,
    TouchPipeline,
};
use omnisurf_core::tracker::TrackerConfig;

use crate::Reader;

/// A value near `typical`, or (one byte value in 256) an arbitrary float.
fn near(r: &mut Reader<'_>, typical: f32, spread: f32) -> f32 {
    let b = r.u8();
    if b == 255 {
        r.f32()
    } else {
        typical + spread * (f32::from(b) / 127.5 - 1.0)
    }
}

/// Cases that reached the pipeline (for the test that they do).
pub static REACHED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// One fuzz case (see the module docs).
pub fn surface_case(data: &[u8]) {
    let mut r = Reader::new(data);
    let degree = (usize::from(r.u8() % 5), usize::from(r.u8() % 5));
    let grid = (usize::from(r.u8() % 20), usize::from(r.u8() % 20));
    let knots = |r: &mut Reader<'_>, d: usize, n: usize| -> std::vec::Vec<f32> {
        let len = (n + d + 1).min(40);
        let inner = n.saturating_sub(d).max(1);
        let perturb = r.u8().is_multiple_of(4);
        (0..len)
            .map(|i| {
                let base = (i.saturating_sub(d) as f32 / inner as f32).clamp(0.0, 1.0);
                if perturb {
                    base + near(r, 0.0, 0.3)
                } else {
                    base
                }
            })
            .collect()
    };
    let ku = knots(&mut r, degree.0, grid.0);
    let kv = knots(&mut r, degree.1, grid.1);
    let mut control = std::vec::Vec::new();
    for i in 0..grid.0 * grid.1 {
        let (a, b) = ((i / grid.1.max(1)) as f32, (i % grid.1.max(1)) as f32);
        control.push(Vector3::new(50.0 * a, 40.0 * b, near(&mut r, 0.0, 30.0)));
    }
    let Ok(surface) = BSplineSurface::new_checked(degree, &ku, &kv, grid, &control) else {
        return;
    };
    for _ in 0..4 {
        let p = Vector3::new(
            near(&mut r, 100.0, 300.0),
            near(&mut r, 100.0, 300.0),
            near(&mut r, 10.0, 50.0),
        );
        let c = surface.closest(&p, surface.guess(&p.xy()));
        let _ = (c.distance, surface.normal(c.params.x, c.params.y));
        let _ = surface.ray_hit(
            &Vector3::new(p.x, p.y, 1000.0),
            &Vector3::new(0.01, -0.02, -1.0),
            0.0,
        );
    }
    // A camera looking down at the patch.
    let (w, h) = (u16::from(r.u8() % 48) + 1, u16::from(r.u8() % 36) + 1);
    let f = near(&mut r, 40.0, 30.0);
    let intrinsics = Intrinsics::pinhole(w, h, f, f, f32::from(w) / 2.0, f32::from(h) / 2.0);
    let down = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
    let Ok(to_surface) = RigidTransform::new_checked(
        down,
        Vector3::new(
            near(&mut r, 200.0, 200.0),
            near(&mut r, 150.0, 150.0),
            near(&mut r, 900.0, 500.0),
        ),
    ) else {
        return;
    };
    let Ok(workspace) = Polygon::new_checked(&[
        Vector2::new(-1e4, -1e4),
        Vector2::new(1e4, -1e4),
        Vector2::new(1e4, 1e4),
        Vector2::new(-1e4, 1e4),
    ]) else {
        return;
    };
    let Ok(homography) = Homography::new_checked(Matrix3::identity()) else {
        return;
    };
    let calib = SurfaceCalibration {
        intrinsics,
        to_surface,
        homography,
        workspace,
        model: SurfaceModel::BSpline(surface),
        noise: DepthNoise {
            a_mm: near(&mut r, 0.5, 0.5),
            b_per_mm: 1.5e-6,
        },
        stride: u16::from(r.u8() % 4),
        depth_unit_mm: 1.0,
        thresholds: SurfaceThresholds {
            tip_points: u16::from(r.u8() % 18),
            finger_thickness_mm: near(&mut r, 15.0, 10.0),
            ..SurfaceThresholds::default()
        },
        tracker: TrackerConfig {
            dwell_frames: r.u8() % 4,
            ..TrackerConfig::default()
        },
    };
    let Some(grid) = calib.clone().new_checked().ok().and_then(|c| c.grid()) else {
        return;
    };
    let mut bands = std::vec![Band::EMPTY; grid.len()];
    let mut depths = std::vec![SurfaceDepth::default(); grid.len()];
    if fill_map(&calib, None, &mut bands, &mut depths).is_err() {
        return;
    }
    let map = SurfaceMap {
        bands: &bands,
        depths: &depths,
    };
    let Ok(mut pipeline) = SurfacePipeline::<'_, 512, 8, 4>::new(calib, map, 0) else {
        return;
    };
    REACHED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let n = usize::from(w) * usize::from(h);
    let mut down: std::collections::BTreeMap<u16, Phase> = Default::default();
    let mut check = |events: &[TouchEvent]| {
        for e in events {
            let before = down.get(&e.id).copied();
            match e.phase {
                Phase::Start => assert!(before.is_none(), "{e:?} after {before:?}"),
                Phase::Move => assert!(before.is_some(), "{e:?} without a start"),
                Phase::End | Phase::Cancel => assert!(before.is_some(), "{e:?} without a start"),
            }
            if matches!(e.phase, Phase::End | Phase::Cancel) {
                down.remove(&e.id);
            } else {
                down.insert(e.id, e.phase);
            }
        }
    };
    for index in 0..8u32 {
        if r.is_empty() {
            break;
        }
        let base = r.u16();
        let pixels: std::vec::Vec<u16> = (0..n)
            .map(|_| base.wrapping_add(u16::from(r.u8())))
            .collect();
        let Ok(frame) = DepthFrame::new_checked(&pixels, w, h, usize::from(w), 1.0) else {
            continue;
        };
        let mut events: Vec<TouchEvent, 32> = Vec::new();
        let info = FrameInfo {
            index,
            t_us: u64::from(index) * 33_333,
        };
        let _ = pipeline.process(&frame, info, &mut events);
        check(&events);
    }
    let mut events: Vec<TouchEvent, 32> = Vec::new();
    pipeline.source_lost(
        FrameInfo {
            index: 9,
            t_us: 400_000,
        },
        &mut events,
    );
    check(&events);
    assert!(
        down.is_empty(),
        "touches left down after source_lost: {down:?}"
    );
}
