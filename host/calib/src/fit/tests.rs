//! Tests of the fits.

use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};
use proptest::prelude::*;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

use super::*;

fn v2(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}

/// Points on the plane through `origin` spanned by `u`, `w` (unit,
/// orthogonal) with uniform noise along the normal, plus outliers
/// uniform in a box around the region.
fn noisy_plane_points(
    rng: &mut SmallRng,
    origin: Vector3<f64>,
    u: Vector3<f64>,
    w: Vector3<f64>,
    inliers: usize,
    outliers: usize,
    noise: f64,
) -> Vec<Vector3<f64>> {
    let normal = u.cross(&w);
    let mut points: Vec<Vector3<f64>> = (0..inliers)
        .map(|_| {
            let (a, b, e) = (
                rng.gen_range(-500.0..500.0),
                rng.gen_range(-400.0..400.0),
                rng.gen_range(-noise..=noise),
            );
            origin + u * a + w * b + normal * e
        })
        .collect();
    points.extend((0..outliers).map(|_| {
        origin
            + Vector3::new(
                rng.gen_range(-600.0..600.0),
                rng.gen_range(-600.0..600.0),
                rng.gen_range(-300.0..300.0),
            )
    }));
    points
}

fn angle_between_axes(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b).abs())
}

#[test]
fn plane_with_40_percent_outliers_recovers_the_normal() {
    let mut rng = SmallRng::seed_from_u64(7);
    // A lateral camera 80 mm above the surface, looking along it.
    let u = Vector3::new(1.0, 0.05, 0.0).normalize();
    let w = Vector3::new(0.0, 0.1, 1.0);
    let w = (w - u * u.dot(&w)).normalize();
    let origin = Vector3::new(0.0, 80.0, 1200.0);
    let points = noisy_plane_points(&mut rng, origin, u, w, 300, 200, 1.0);
    let (plane, inliers) = fit_plane_ransac(&points, &RansacOptions::default()).unwrap();
    let truth = u.cross(&w);
    assert!(angle_between_axes(&plane.normal, &truth).to_degrees() < 0.5);
    assert!(inliers >= 300, "{inliers}");
    assert!(plane.offset > 0.0, "normal faces the camera");
    assert!((plane.normal.norm() - 1.0).abs() < 1e-12);
}

#[test]
fn plane_fit_is_deterministic_for_a_seed() {
    let mut rng = SmallRng::seed_from_u64(3);
    let points = noisy_plane_points(
        &mut rng,
        Vector3::new(0.0, 0.0, 900.0),
        Vector3::x(),
        Vector3::z(),
        100,
        60,
        2.0,
    );
    let options = RansacOptions {
        seed: 42,
        ..RansacOptions::default()
    };
    assert_eq!(
        fit_plane_ransac(&points, &options),
        fit_plane_ransac(&points, &options)
    );
}

#[test]
fn plane_errors() {
    let options = RansacOptions::default();
    let two = [Vector3::zeros(), Vector3::x()];
    assert_eq!(
        fit_plane_ransac(&two, &options),
        Err(FitError::TooFewPoints { needed: 3, got: 2 })
    );
    let line: Vec<Vector3<f64>> = (0..50)
        .map(|i| Vector3::new(1.0, 2.0, 3.0) * i as f64)
        .collect();
    assert!(matches!(
        fit_plane_ransac(&line, &options),
        Err(FitError::Degenerate(_))
    ));
    let mut with_nan = line.clone();
    with_nan.push(Vector3::new(f64::NAN, 0.0, 0.0));
    assert_eq!(
        fit_plane_ransac(&with_nan, &options),
        Err(FitError::NotFinite)
    );
    // Two planes 100 mm apart, 50/50: neither reaches a 0.9 fraction.
    let mut rng = SmallRng::seed_from_u64(1);
    let mut split = noisy_plane_points(
        &mut rng,
        Vector3::zeros(),
        Vector3::x(),
        Vector3::y(),
        50,
        0,
        0.0,
    );
    split.extend(noisy_plane_points(
        &mut rng,
        Vector3::new(0.0, 0.0, 100.0),
        Vector3::x(),
        Vector3::y(),
        50,
        0,
        0.0,
    ));
    let strict = RansacOptions {
        min_inlier_fraction: 0.9,
        ..options
    };
    assert_eq!(
        fit_plane_ransac(&split, &strict),
        Err(FitError::NoConsensus {
            inliers: 50,
            needed: 90
        })
    );
}

#[test]
fn surface_frame_maps_plane_to_z_zero_and_camera_above() {
    let normal = Vector3::new(0.1, -0.98, 0.15).normalize();
    let foot = Vector3::new(0.0, 75.0, 0.0);
    let plane = Plane {
        normal,
        offset: -normal.dot(&foot),
    };
    let frame = surface_frame_f64(&plane).unwrap();
    assert!((frame.rotation.determinant() - 1.0).abs() < 1e-12);
    let z_axis = if plane.offset > 0.0 { normal } else { -normal };
    // Points on the plane go to z = 0.
    let (a, b) = (
        normal.cross(&Vector3::x()).normalize(),
        normal.cross(&Vector3::z()).normalize(),
    );
    for (s, t) in [(0.0, 0.0), (300.0, -120.0), (-800.0, 950.0)] {
        let p = foot + a * s + b * t;
        assert!(plane.distance(&p).abs() < 1e-9);
        assert!(frame.apply(&p).z.abs() < 1e-9);
    }
    // The camera is above the surface, over the origin.
    let camera = frame.apply(&Vector3::zeros());
    assert!(camera.z > 0.0);
    assert!(camera.xy().norm() < 1e-9);
    assert!((camera.z - plane.offset.abs()).abs() < 1e-9);
    // x is the camera x axis projected: it has no z and points the same way.
    let x_axis = Vector3::from(frame.rotation.row(0).transpose());
    assert!(x_axis.dot(&z_axis).abs() < 1e-12);
    assert!(x_axis.x > 0.9);
    // The flipped plane is the same plane and gives the same frame.
    let flipped = Plane {
        normal: -plane.normal,
        offset: -plane.offset,
    };
    assert_eq!(surface_frame_f64(&flipped).unwrap(), frame);
    let core = surface_frame(&plane).unwrap();
    assert!((core.camera_position().z as f64 - camera.z).abs() < 1e-3);
}

#[test]
fn surface_frame_errors() {
    let through_camera = Plane {
        normal: Vector3::y(),
        offset: 0.0,
    };
    assert!(matches!(
        surface_frame(&through_camera),
        Err(FitError::Degenerate(_))
    ));
    let zero = Plane {
        normal: Vector3::zeros(),
        offset: 1.0,
    };
    assert!(matches!(surface_frame(&zero), Err(FitError::Degenerate(_))));
    let nan = Plane {
        normal: Vector3::new(f64::NAN, 0.0, 1.0),
        offset: 1.0,
    };
    assert_eq!(surface_frame(&nan), Err(FitError::NotFinite));
    // A camera rolled 90°: its x axis is the plane normal; y is used.
    let rolled = Plane {
        normal: Vector3::x(),
        offset: 50.0,
    };
    let frame = surface_frame_f64(&rolled).unwrap();
    assert!(frame.apply(&Vector3::new(-50.0, 10.0, 20.0)).z.abs() < 1e-12);
}

fn sample_h() -> Matrix3<f64> {
    Matrix3::new(1.3, 0.12, 40.0, -0.07, 0.92, 15.0, 2e-4, -1e-4, 1.0)
}

#[test]
fn homography_from_four_exact_points() {
    let h = sample_h();
    let src = [
        v2(0.0, 0.0),
        v2(800.0, 0.0),
        v2(800.0, 600.0),
        v2(0.0, 600.0),
    ];
    let dst: Vec<_> = src
        .iter()
        .map(|p| apply_homography(&h, p).unwrap())
        .collect();
    let (fitted, rms) = fit_homography(&src, &dst).unwrap();
    assert!((fitted - h).abs().max() < 1e-9 * h.abs().max(), "{fitted}");
    assert!(rms < 1e-9);
    assert!(homography_to_core(&fitted).is_ok());
}

/// A lateral workspace 0.6 to 1.6 m in front of the camera, mapped to a
/// 1920 x 1080 display: the translation column dwarfs the rest, which
/// once made a raw-determinant test call this H singular.
#[test]
fn homography_of_a_far_workspace_is_not_singular() {
    let src = [
        v2(-500.0, 600.0),
        v2(500.0, 600.0),
        v2(500.0, 1600.0),
        v2(-500.0, 1600.0),
    ];
    let dst = [
        v2(0.0, 1080.0),
        v2(1920.0, 1080.0),
        v2(1920.0, 0.0),
        v2(0.0, 0.0),
    ];
    let (h, rms) = fit_homography(&src, &dst).unwrap();
    assert!(rms < 1e-9);
    for (s, d) in src.iter().zip(&dst) {
        assert!((apply_homography(&h, s).unwrap() - d).norm() < 1e-9);
    }
}

#[test]
fn homography_rms_reports_noise() {
    let h = sample_h();
    let src: Vec<_> = (0..5)
        .flat_map(|i| (0..4).map(move |j| v2(i as f64 * 200.0, j as f64 * 150.0)))
        .collect();
    let mut dst: Vec<_> = src
        .iter()
        .map(|p| apply_homography(&h, p).unwrap())
        .collect();
    for (k, d) in dst.iter_mut().enumerate() {
        d.x += if k % 2 == 0 { 1.0 } else { -1.0 };
    }
    let (_, rms) = fit_homography(&src, &dst).unwrap();
    assert!(rms > 0.5 && rms < 1.0, "{rms}");
}

#[test]
fn homography_errors() {
    let square = [v2(0.0, 0.0), v2(1.0, 0.0), v2(1.0, 1.0), v2(0.0, 1.0)];
    assert_eq!(
        fit_homography(&square[..3], &square[..3]),
        Err(FitError::TooFewPoints { needed: 4, got: 3 })
    );
    let line = [v2(0.0, 0.0), v2(1.0, 1.0), v2(2.0, 2.0), v2(3.0, 3.0)];
    assert_eq!(
        fit_homography(&square, &line),
        Err(FitError::Degenerate(
            "homography fit: the targets are collinear"
        ))
    );
    assert_eq!(
        fit_homography(&line, &square),
        Err(FitError::Degenerate(
            "homography fit: the source points are collinear"
        ))
    );
    // Three of four collinear: H is not determined.
    let three_in_line = [v2(0.0, 0.0), v2(1.0, 0.0), v2(2.0, 0.0), v2(0.0, 1.0)];
    assert!(matches!(
        fit_homography(&three_in_line, &square),
        Err(FitError::Degenerate(_))
    ));
    assert!(matches!(
        fit_homography(&square, &square[..3]),
        Err(FitError::Degenerate(_))
    ));
    let mut bad = square;
    bad[2].y = f64::INFINITY;
    assert_eq!(fit_homography(&bad, &square), Err(FitError::NotFinite));
}

#[test]
fn hull_of_square_with_interior_points() {
    let mut points = vec![v2(0.0, 0.0), v2(10.0, 0.0), v2(10.0, 10.0), v2(0.0, 10.0)];
    points.extend([
        v2(5.0, 5.0),
        v2(1.0, 9.0),
        v2(5.0, 0.0),
        v2(10.0, 5.0),
        v2(0.0, 0.0),
        v2(3.0, 7.0),
    ]);
    let hull = convex_hull(&points).unwrap();
    assert_eq!(
        hull,
        vec![v2(0.0, 0.0), v2(10.0, 0.0), v2(10.0, 10.0), v2(0.0, 10.0)]
    );
    assert!(polygon_to_core::<16>(&hull).is_ok());
}

#[test]
fn hull_errors() {
    assert_eq!(
        convex_hull(&[v2(0.0, 0.0), v2(1.0, 1.0)]),
        Err(FitError::TooFewPoints { needed: 3, got: 2 })
    );
    let line = [v2(0.0, 0.0), v2(1.0, 1.0), v2(2.0, 2.0), v2(-3.0, -3.0)];
    assert!(matches!(convex_hull(&line), Err(FitError::Degenerate(_))));
    let same = [v2(1.0, 1.0), v2(1.0, 1.0), v2(1.0, 1.0)];
    assert!(matches!(convex_hull(&same), Err(FitError::Degenerate(_))));
    assert_eq!(
        convex_hull(&[v2(0.0, 0.0), v2(1.0, 0.0), v2(f64::NAN, 1.0)]),
        Err(FitError::NotFinite)
    );
}

#[test]
fn grow_square_by_ten() {
    let square = [
        v2(0.0, 0.0),
        v2(100.0, 0.0),
        v2(100.0, 100.0),
        v2(0.0, 100.0),
    ];
    let grown = grow_polygon(&square, 10.0, 16).unwrap();
    let expected = [
        v2(-10.0, -10.0),
        v2(110.0, -10.0),
        v2(110.0, 110.0),
        v2(-10.0, 110.0),
    ];
    assert_eq!(grown.len(), 4);
    for (g, e) in grown.iter().zip(&expected) {
        assert!((g - e).norm() < 1e-9, "{g} vs {e}");
    }
}

/// Whether `p` is inside or on the convex CCW polygon, to a tolerance
/// relative to the polygon's size.
fn contains(polygon: &[Vector2<f64>], p: &Vector2<f64>) -> bool {
    let scale = bounding_diagonal_squared(polygon).sqrt();
    edges(polygon).all(|(a, b)| cross(a, b, p) >= -1e-9 * scale * (b - a).norm())
}

#[test]
fn reduction_keeps_containment() {
    // A 40-gon approximating a circle of radius 500.
    let circle: Vec<_> = (0..40)
        .map(|k| {
            let t = k as f64 * std::f64::consts::TAU / 40.0;
            v2(500.0 * t.cos(), 500.0 * t.sin())
        })
        .collect();
    let reduced = grow_polygon(&circle, 5.0, 8).unwrap();
    assert_eq!(reduced.len(), 8);
    assert!(is_convex_ccw(&reduced));
    assert!(circle.iter().all(|p| contains(&reduced, p)));
    assert!(polygon_to_core::<8>(&reduced).is_ok());
    // A square cannot become a triangle by edge extension.
    let square = [v2(0.0, 0.0), v2(1.0, 0.0), v2(1.0, 1.0), v2(0.0, 1.0)];
    assert!(matches!(
        grow_polygon(&square, 1.0, 3),
        Err(FitError::Degenerate(_))
    ));
    // A trapezoid can.
    let trapezoid = [v2(0.0, 0.0), v2(4.0, 0.0), v2(3.0, 1.0), v2(1.0, 1.0)];
    let triangle = grow_polygon(&trapezoid, 0.0, 3).unwrap();
    assert_eq!(triangle.len(), 3);
    assert!(trapezoid.iter().all(|p| contains(&triangle, p)));
}

#[test]
fn hexagon_reduces_to_a_quadrilateral() {
    // Once a proptest failure (the extension corner's second parameter
    // had the wrong sign, so every edge looked unremovable).
    let points = [
        v2(989.2231095366293, 0.0),
        v2(0.0, -780.4467384201378),
        v2(-946.1177892387755, 233.41719320991376),
        v2(0.0, 576.5457154828468),
        v2(995.3060257567032, 393.1546281029053),
        v2(-797.8816329926622, 0.0),
    ];
    let hull = convex_hull(&points).unwrap();
    let reduced = grow_polygon(&hull, 0.0, 4).unwrap();
    assert_eq!(reduced.len(), 4);
    assert!(points.iter().all(|p| contains(&reduced, p)));
}

#[test]
fn grow_errors() {
    let square = [v2(0.0, 0.0), v2(1.0, 0.0), v2(1.0, 1.0), v2(0.0, 1.0)];
    let clockwise: Vec<_> = square.iter().rev().copied().collect();
    assert!(matches!(
        grow_polygon(&clockwise, 1.0, 8),
        Err(FitError::Degenerate(_))
    ));
    assert!(matches!(
        grow_polygon(&square, -1.0, 8),
        Err(FitError::Degenerate(_))
    ));
    assert!(matches!(
        grow_polygon(&square, 1.0, 2),
        Err(FitError::Degenerate(_))
    ));
    assert_eq!(grow_polygon(&square, f64::NAN, 8), Err(FitError::NotFinite));
    assert_eq!(
        grow_polygon(&square[..2], 1.0, 8),
        Err(FitError::TooFewPoints { needed: 3, got: 2 })
    );
}

#[test]
fn errors_say_what_failed() {
    let text = FitError::NoConsensus {
        inliers: 10,
        needed: 30,
    }
    .to_string();
    assert!(text.contains("plane fit") && text.contains("10") && text.contains("30"));
    let text = FitError::Degenerate("homography fit: the targets are collinear").to_string();
    assert!(text.contains("homography fit") && text.contains("collinear"));
    assert_eq!(
        FitError::from(GeometryError::NotFinite),
        FitError::NotFinite
    );
}

fn rotation_strategy() -> impl Strategy<Value = Rotation3<f64>> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -3.1..3.1f64).prop_map(|(x, y, z, angle)| {
        let axis = Vector3::new(x, y, z);
        let axis = if axis.norm() > 1e-3 {
            axis.normalize()
        } else {
            Vector3::z()
        };
        Rotation3::from_scaled_axis(axis * angle)
    })
}

fn translation_strategy() -> impl Strategy<Value = Vector3<f64>> {
    (-2000.0..2000.0f64, -2000.0..2000.0f64, -2000.0..2000.0f64)
        .prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

/// A well-conditioned homography: near a similarity, mild perspective.
fn homography_strategy() -> impl Strategy<Value = Matrix3<f64>> {
    (
        (0.5..2.0f64, -0.3..0.3f64, -200.0..200.0f64),
        (-0.3..0.3f64, 0.5..2.0f64, -200.0..200.0f64),
        (-2e-4..2e-4f64, -2e-4..2e-4f64),
    )
        .prop_map(|((a, b, c), (d, e, f), (g, h))| Matrix3::new(a, b, c, d, e, f, g, h, 1.0))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn homography_round_trip(
        h in homography_strategy(),
        corner in (-500.0..500.0f64, -500.0..500.0f64),
        size in (200.0..1000.0f64, 200.0..1000.0f64),
        inside in prop::collection::vec((0.0..1.0f64, 0.0..1.0f64), 0..16),
    ) {
        let (x0, y0, w, hgt) = (corner.0, corner.1, size.0, size.1);
        let mut src = vec![v2(x0, y0), v2(x0 + w, y0), v2(x0 + w, y0 + hgt), v2(x0, y0 + hgt)];
        src.extend(inside.iter().map(|(s, t)| v2(x0 + s * w, y0 + t * hgt)));
        let dst: Vec<_> = src.iter().map(|p| apply_homography(&h, p).unwrap()).collect();
        let (fitted, rms) = fit_homography(&src, &dst).unwrap();
        prop_assert!(rms < 1e-6);
        for s in 0..=4 {
            for t in 0..=4 {
                let p = v2(x0 + w * s as f64 / 4.0, y0 + hgt * t as f64 / 4.0);
                let (want, got) = (apply_homography(&h, &p).unwrap(), apply_homography(&fitted, &p).unwrap());
                prop_assert!((want - got).norm() <= 1e-6 * want.norm().max(1.0), "{want} vs {got}");
            }
        }
    }

    #[test]
    fn plane_fit_is_invariant_to_rigid_motion(
        place in (rotation_strategy(), translation_strategy()),
        motion in (rotation_strategy(), translation_strategy()),
        offsets in prop::collection::vec((-800.0..800.0f64, -800.0..800.0f64), 20..80),
        outliers in prop::collection::vec((-800.0..800.0f64, -800.0..800.0f64, 50.0..400.0f64), 0..12),
    ) {
        // Noise-free inliers on a placed plane, outliers well off it.
        let (rotation, shift) = place;
        let mut points: Vec<_> = offsets.iter().map(|(a, b)| rotation * Vector3::new(*a, *b, 0.0) + shift).collect();
        points.extend(outliers.iter().map(|(a, b, c)| rotation * Vector3::new(*a, *b, *c) + shift));
        let options = RansacOptions { seed: 11, ..RansacOptions::default() };
        let (first, count) = fit_plane_ransac(&points, &options).unwrap();
        prop_assert_eq!(count, offsets.len());

        let (q, s) = motion;
        let moved: Vec<_> = points.iter().map(|p| q * p + s).collect();
        let (second, moved_count) = fit_plane_ransac(&moved, &options).unwrap();
        prop_assert_eq!(moved_count, count);
        // The first plane, moved: n' = Q n, d' = d - n'·s.
        let normal = q * first.normal;
        let offset = first.offset - normal.dot(&s);
        let sign = if normal.dot(&second.normal) < 0.0 { -1.0 } else { 1.0 };
        prop_assert!(normal.cross(&second.normal).norm() < 1e-6);
        prop_assert!((sign * offset - second.offset).abs() < 1e-6, "{} vs {}", sign * offset, second.offset);
    }

    #[test]
    fn hull_contains_all_points(points in prop::collection::vec((-1000.0..1000.0f64, -1000.0..1000.0f64), 3..60)) {
        let points: Vec<_> = points.iter().map(|(x, y)| v2(*x, *y)).collect();
        let hull = convex_hull(&points).unwrap();
        prop_assert!(is_convex_ccw(&hull));
        prop_assert!(hull.iter().all(|v| points.contains(v)));
        prop_assert!(points.iter().all(|p| contains(&hull, p)));
    }

    #[test]
    fn grown_and_reduced_polygon_contains_all_points(
        points in prop::collection::vec((-1000.0..1000.0f64, -1000.0..1000.0f64), 3..60),
        margin in 0.0..50.0f64,
        max_vertices in 4usize..10,
    ) {
        let points: Vec<_> = points.iter().map(|(x, y)| v2(*x, *y)).collect();
        let hull = convex_hull(&points).unwrap();
        let grown = grow_polygon(&hull, margin, max_vertices).unwrap();
        prop_assert!(grown.len() <= max_vertices);
        prop_assert!(is_convex_ccw(&grown));
        prop_assert!(points.iter().all(|p| contains(&grown, p)));
    }
}

/// Nine targets on a cylinder panel (heights up to 110 mm) whose display
/// is a parallel projection along a direction leaning `lean` from the
/// frame's z.
fn cylinder_targets(
    lean: Vector2<f64>,
    rng: &mut SmallRng,
) -> (Vec<Vector3<f64>>, Vec<Vector2<f64>>) {
    let h = sample_h();
    let mut src = Vec::new();
    let mut dst = Vec::new();
    for i in 0..3 {
        for j in 0..3 {
            let (x, y) = (-220.0 + 220.0 * f64::from(i), -170.0 + 140.0 * f64::from(j));
            let z = 15.0 - 110.0 * (y + 170.0) / 280.0 + 20.0 * (x / 220.0).powi(2);
            let p = Vector2::new(x, y) + lean * z;
            let q = h * p.push(1.0);
            let noise = v2(rng.gen_range(-0.3..0.3), rng.gen_range(-0.3..0.3));
            src.push(Vector3::new(x, y, z));
            dst.push(q.xy() / q.z + noise);
        }
    }
    (src, dst)
}

#[test]
fn a_display_leaning_from_the_frame_is_found_and_fitted() {
    let mut rng = SmallRng::seed_from_u64(7);
    let lean = v2(0.05, -0.36);
    let (src, dst) = cylinder_targets(lean, &mut rng);
    let xy: Vec<Vector2<f64>> = src.iter().map(|p| p.xy()).collect();
    let (_, plain) = fit_homography(&xy, &dst).unwrap();
    let (found, _, rms) = fit_leaned_homography(&src, &dst).unwrap();
    assert!(
        (found - lean).norm() < 0.01,
        "lean {found:?}, true {lean:?}"
    );
    assert!(
        rms < 0.5 && plain > 10.0 * rms,
        "plain H {plain:.2}, leaned {rms:.2}"
    );
}

#[test]
fn a_flat_surface_has_no_lean() {
    let h = sample_h();
    let src: Vec<Vector3<f64>> = (0..9)
        .map(|k| Vector3::new(f64::from(k % 3) * 200.0, f64::from(k / 3) * 150.0, 0.0))
        .collect();
    let dst: Vec<Vector2<f64>> = src
        .iter()
        .map(|p| {
            let q = h * p.xy().push(1.0);
            q.xy() / q.z
        })
        .collect();
    let (lean, _, _) = fit_leaned_homography(&src, &dst).unwrap();
    assert_eq!(lean, Vector2::zeros());
}
