//! The homography H from surface xy to display coordinates (normalised DLT).

use nalgebra::{DMatrix, Matrix3, Vector2, Vector3};
use omnisurf_core::geometry::{GeometryError, Homography};

use super::*;

// ---------------------------------------------------------------------------
// Homography
// ---------------------------------------------------------------------------

/// A point set is collinear when the ratio of the smaller to the larger
/// principal variance of its normalised coordinates is below this (a sine of
/// about 1e-5 in spread).
pub(super) const MIN_SPREAD_RATIO: f64 = 1e-10;

/// The DLT solution is not unique when the second smallest singular value of
/// the normalised system is below this fraction of the largest (three or more
/// of four points collinear, say).
pub(super) const MIN_NULLITY_GAP: f64 = 1e-8;

/// H[2][2] is scaled to 1 unless it is this small next to the whole matrix
/// (the line at infinity passes near the source origin); then H is scaled to
/// unit Frobenius norm instead.
pub(super) const MIN_H22: f64 = 1e-12;

/// Normalised DLT (Hartley): both point sets are normalised (centroid to the
/// origin, mean distance √2) so that the 2n × 9 system is well conditioned,
/// solved by SVD, denormalised, and scaled so H[2][2] = 1 when possible.
/// Returns H (mapping `src` to `dst` in homogeneous coordinates) and the RMS
/// reprojection error in destination units.
///
/// Errors: different numbers of source and destination points, collinear or
/// coincident source or destination points, correspondences that leave H
/// undetermined, or a fit that sends a source point to infinity
/// ([`FitError::Degenerate`]); fewer than 4 correspondences
/// ([`FitError::TooFewPoints`]); NaN or infinity ([`FitError::NotFinite`]).
pub fn fit_homography(
    src: &[Vector2<f64>],
    dst: &[Vector2<f64>],
) -> Result<(Matrix3<f64>, f64), FitError> {
    if src.len() != dst.len() {
        return Err(FitError::Degenerate(
            "homography fit: source and destination point counts differ",
        ));
    }
    if src.len() < 4 {
        return Err(FitError::TooFewPoints {
            needed: 4,
            got: src.len(),
        });
    }
    if !src
        .iter()
        .chain(dst)
        .all(|p| p.x.is_finite() && p.y.is_finite())
    {
        return Err(FitError::NotFinite);
    }
    let t_src = normalising_transform(src).ok_or(FitError::Degenerate(
        "homography fit: the source points coincide",
    ))?;
    let t_dst = normalising_transform(dst)
        .ok_or(FitError::Degenerate("homography fit: the targets coincide"))?;
    let src_n: Vec<Vector2<f64>> = src.iter().map(|p| transform_point(&t_src, p)).collect();
    let dst_n: Vec<Vector2<f64>> = dst.iter().map(|p| transform_point(&t_dst, p)).collect();
    if is_collinear_2d(&src_n) {
        return Err(FitError::Degenerate(
            "homography fit: the source points are collinear",
        ));
    }
    if is_collinear_2d(&dst_n) {
        return Err(FitError::Degenerate(
            "homography fit: the targets are collinear",
        ));
    }

    let h_n = solve_dlt(&src_n, &dst_n)?;
    // Singularity is judged in normalised coordinates, where a good H is
    // close to a similarity with entries of order one. In mm and pixels the
    // translation column is thousands of times larger than the rest, and a
    // determinant test on the raw matrix would refuse perfectly good fits.
    if !above(
        h_n.determinant().abs(),
        MIN_NULLITY_GAP * h_n.norm().powi(3),
    ) {
        return Err(FitError::Degenerate(
            "homography fit: the fitted homography is singular",
        ));
    }
    let t_dst_inv = t_dst.try_inverse().ok_or(FitError::Degenerate(
        "homography fit: the target normalisation is singular",
    ))?;
    let h = scale_homography(t_dst_inv * h_n * t_src)?;
    let rms = rms_reprojection_error(&h, src, dst)?;
    Ok((h, rms))
}

/// The similarity taking the points' centroid to the origin and their mean
/// distance from it to √2; `None` when all points coincide.
pub(super) fn normalising_transform(points: &[Vector2<f64>]) -> Option<Matrix3<f64>> {
    let n = points.len() as f64;
    let centroid = points.iter().fold(Vector2::zeros(), |s, p| s + p) / n;
    let mean_distance = points.iter().map(|p| (p - centroid).norm()).sum::<f64>() / n;
    if !above(mean_distance, 0.0) || !mean_distance.is_finite() {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / mean_distance;
    Some(Matrix3::new(
        s,
        0.0,
        -s * centroid.x,
        0.0,
        s,
        -s * centroid.y,
        0.0,
        0.0,
        1.0,
    ))
}

/// An affine 3x3 transform applied to a point (no perspective division).
pub(super) fn transform_point(t: &Matrix3<f64>, p: &Vector2<f64>) -> Vector2<f64> {
    (t * p.push(1.0)).xy()
}

/// The rank test: normalised points are collinear when their 2 × 2 scatter
/// matrix is (numerically) of rank one.
pub(super) fn is_collinear_2d(points: &[Vector2<f64>]) -> bool {
    let n = points.len().max(1) as f64;
    let centroid = points.iter().fold(Vector2::zeros(), |s, p| s + p) / n;
    let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
    for p in points {
        let d = p - centroid;
        a += d.x * d.x;
        b += d.x * d.y;
        c += d.y * d.y;
    }
    // Eigenvalues of [[a, b], [b, c]].
    let mean = (a + c) / 2.0;
    let radius = (((a - c) / 2.0).powi(2) + b * b).sqrt();
    let (large, small) = (mean + radius, mean - radius);
    !above(large, 0.0) || !above(small, MIN_SPREAD_RATIO * large)
}

/// The null vector of the DLT system of normalised correspondences, as a
/// 3x3 matrix.
pub(super) fn solve_dlt(
    src: &[Vector2<f64>],
    dst: &[Vector2<f64>],
) -> Result<Matrix3<f64>, FitError> {
    // Four points give 8 rows; pad with zero rows to 9 so that the SVD also
    // returns the ninth right singular vector, the solution.
    let rows = (2 * src.len()).max(9);
    let mut a = DMatrix::<f64>::zeros(rows, 9);
    for (k, (s, d)) in src.iter().zip(dst).enumerate() {
        let (x, y, u, v) = (s.x, s.y, d.x, d.y);
        let first = [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u];
        let second = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
        for (c, (p, q)) in first.iter().zip(&second).enumerate() {
            a[(2 * k, c)] = *p;
            a[(2 * k + 1, c)] = *q;
        }
    }
    let svd = nalgebra::SVD::try_new_unordered(a, false, true, f64::EPSILON, SVD_MAX_ITERATIONS)
        .ok_or(FitError::Degenerate("homography fit: SVD did not converge"))?;
    let v_t = svd.v_t.ok_or(FitError::Degenerate(
        "homography fit: SVD gave no singular vectors",
    ))?;
    let values = svd.singular_values.as_slice();
    let order = ascending_order(values);
    let (Some(&least), Some(&next), Some(&most)) = (order.first(), order.get(1), order.last())
    else {
        return Err(FitError::Degenerate(
            "homography fit: SVD gave too few singular values",
        ));
    };
    let value = |k: usize| values.get(k).copied().unwrap_or(0.0);
    if !above(value(next), MIN_NULLITY_GAP * value(most)) {
        return Err(FitError::Degenerate(
            "homography fit: the correspondences do not determine a unique homography (too many collinear)",
        ));
    }
    Ok(Matrix3::from_fn(|r, c| v_t[(least, 3 * r + c)]))
}

/// Scales H so that H[2][2] = 1, or to unit norm when H[2][2] is about zero,
/// and refuses a non-finite result.
pub(super) fn scale_homography(h: Matrix3<f64>) -> Result<Matrix3<f64>, FitError> {
    let norm = h.norm();
    if !norm.is_finite() {
        return Err(FitError::NotFinite);
    }
    if !above(norm, 0.0) {
        return Err(FitError::Degenerate("homography fit: the solution is zero"));
    }
    let h22 = h[(2, 2)];
    let scaled = if h22.abs() > MIN_H22 * norm {
        h / h22
    } else {
        h / norm
    };
    if !scaled.iter().all(|v| v.is_finite()) {
        return Err(FitError::NotFinite);
    }
    Ok(scaled)
}

/// Maps a point by a homography; `None` when it lands on the line at
/// infinity (or the result is not finite).
pub fn apply_homography(h: &Matrix3<f64>, p: &Vector2<f64>) -> Option<Vector2<f64>> {
    let q = h * p.push(1.0);
    let mapped = q.xy() / q.z;
    (q.z != 0.0 && mapped.x.is_finite() && mapped.y.is_finite()).then_some(mapped)
}

/// RMS distance between the mapped source points and the destinations.
pub(super) fn rms_reprojection_error(
    h: &Matrix3<f64>,
    src: &[Vector2<f64>],
    dst: &[Vector2<f64>],
) -> Result<f64, FitError> {
    let mut sum = 0.0;
    for (s, d) in src.iter().zip(dst) {
        let mapped = apply_homography(h, s).ok_or(FitError::Degenerate(
            "homography fit: a source point maps to the line at infinity",
        ))?;
        sum += (mapped - d).norm_squared();
    }
    let rms = (sum / src.len().max(1) as f64).sqrt();
    if rms.is_finite() {
        Ok(rms)
    } else {
        Err(FitError::NotFinite)
    }
}

/// The core's `f32` homography (checked by `Homography::new_checked`).
///
/// Note: the core's check compares the determinant of H divided by its
/// largest entry with 1e-9, which is not invariant to the units; an H from a
/// workspace over a metre from the surface origin to a full-HD display (a
/// translation column in the thousands) is refused as singular although
/// [`fit_homography`] judges it well conditioned.
pub fn homography_to_core(h: &Matrix3<f64>) -> Result<Homography, GeometryError> {
    Homography::new_checked(h.cast::<f32>())
}

/// Largest lean [`fit_leaned_homography`] searches, per component: 45°.
const MAX_LEAN: f64 = 1.0;
/// Grid steps of the lean search, coarse then fine around the best.
const LEAN_STEPS: [f64; 3] = [0.05, 0.005, 0.0005];

/// H fitted to surface points with their heights, where the display's
/// coordinates are constant along a direction that leans from the frame's
/// z axis: `dst = H (x + a z, y + b z)`. A display that is a parallel
/// projection onto a plane other than the frame's (the base a curved
/// surface stands on, say) is this; a plain H over xy leaves residuals of
/// the heights times the tilt between the two planes. Returns the lean
/// (a, b), H and its RMS error; the lean is searched on a grid within
/// ±[`MAX_LEAN`], coarse to fine. The smallest lean wins a tie (a flat
/// surface: every lean fits alike).
pub fn fit_leaned_homography(
    src: &[Vector3<f64>],
    dst: &[Vector2<f64>],
) -> Result<(Vector2<f64>, Matrix3<f64>, f64), FitError> {
    let fit = |lean: Vector2<f64>| {
        let leaned: Vec<Vector2<f64>> = src.iter().map(|p| p.xy() + lean * p.z).collect();
        fit_homography(&leaned, dst).map(|(h, rms)| (lean, h, rms))
    };
    let mut best = fit(Vector2::zeros())?;
    let mut span = MAX_LEAN;
    for step in LEAN_STEPS {
        let centre = best.0;
        let n = (span / step).round() as i32;
        for i in -n..=n {
            for j in -n..=n {
                let lean = centre + Vector2::new(f64::from(i), f64::from(j)) * step;
                if lean.amax() > MAX_LEAN {
                    continue;
                }
                if let Ok(candidate) = fit(lean) {
                    let better = candidate.2 < best.2
                        || (candidate.2 == best.2 && candidate.0.norm() < best.0.norm());
                    if better {
                        best = candidate;
                    }
                }
            }
        }
        span = 2.0 * step;
    }
    Ok(best)
}
