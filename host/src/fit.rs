//! Geometric fitting for lateral calibration (TR-459, section 3.1).
//!
//! Calibration estimates, once and at setup time, the entities the runtime
//! uses: the plane P (a RANSAC plane fit of points traced by a fingertip), the
//! rigid transform {R, t} that maps P to z = 0, the homography H from surface
//! xy to display coordinates (fitted from touched targets), and the workspace
//! polygon Q (the convex hull of a traced region, grown by a margin and reduced
//! to the number of vertices the core can hold).
//!
//! Everything here is `std` and `f64`: calibration runs once on the host, so it
//! can afford SVDs and allocation, and double precision keeps the fits from
//! losing accuracy before the results are rounded once, at the end, into the
//! core's `f32` types by the `to_core` conversions.

use std::fmt;

use nalgebra::{DMatrix, Matrix3, Vector2, Vector3};
use omnisurf_core::geometry::{GeometryError, Homography, Polygon, RigidTransform};
use rand::rngs::SmallRng;
use rand::SeedableRng;

/// Why a fit could not be made.
#[derive(Debug, Clone, PartialEq)]
pub enum FitError {
    /// The fit needs at least `needed` points and was given `got`.
    TooFewPoints {
        /// Minimum number of points (or correspondences) the fit needs.
        needed: usize,
        /// Number given.
        got: usize,
    },
    /// The input does not determine the result; the text names the step and
    /// the reason, e.g. `"homography fit: targets are collinear"`.
    Degenerate(&'static str),
    /// RANSAC found no model that enough points agree with.
    NoConsensus {
        /// Inliers of the best model found.
        inliers: usize,
        /// Inliers required by `RansacOptions::min_inlier_fraction`.
        needed: usize,
    },
    /// An input or a result holds NaN or infinity.
    NotFinite,
}

impl fmt::Display for FitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooFewPoints { needed, got } => {
                write!(f, "too few points to fit: needed at least {needed}, got {got}")
            }
            Self::Degenerate(why) => write!(f, "degenerate input: {why}"),
            Self::NoConsensus { inliers, needed } => write!(
                f,
                "plane fit: no consensus: the best plane has {inliers} inliers, {needed} are needed \
                 (raise the inlier threshold or collect cleaner points)"
            ),
            Self::NotFinite => f.write_str("a value is not finite (NaN or infinity)"),
        }
    }
}

impl std::error::Error for FitError {}

/// Lets a caller use `?` on the `to_core` conversions inside a fitting step.
impl From<GeometryError> for FitError {
    fn from(e: GeometryError) -> Self {
        match e {
            GeometryError::NotFinite => Self::NotFinite,
            GeometryError::NotARotation => {
                Self::Degenerate("core conversion: rotation is not proper")
            }
            GeometryError::SingularHomography => {
                Self::Degenerate("core conversion: homography is singular")
            }
            GeometryError::TooFewVertices => {
                Self::Degenerate("core conversion: polygon has fewer than 3 vertices")
            }
            GeometryError::TooManyVertices => {
                Self::Degenerate("core conversion: polygon has more vertices than the core holds")
            }
            GeometryError::SelfIntersecting => {
                Self::Degenerate("core conversion: polygon edges cross")
            }
            GeometryError::Degenerate => Self::Degenerate("core conversion: polygon has no area"),
        }
    }
}

/// `value > bound`, false when either is NaN: written as a call so that a
/// check `!above(x, limit)` visibly rejects NaN along with small values.
fn above(value: f64, bound: f64) -> bool {
    value > bound
}

// ---------------------------------------------------------------------------
// Plane
// ---------------------------------------------------------------------------

/// A plane in camera coordinates (mm): the points `p` with `normal·p + offset = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3<f64>,
    /// Offset: `normal·p + offset = 0` on the plane.
    pub offset: f64,
}

impl Plane {
    /// Signed distance of `p` from the plane, positive on the side the normal
    /// points to.
    pub fn distance(&self, p: &Vector3<f64>) -> f64 {
        self.normal.dot(p) + self.offset
    }

    /// The same plane with its normal flipped if needed so that the camera
    /// centre (the origin) is on the positive side; planes through the origin
    /// are returned unchanged.
    fn facing_camera(self) -> Self {
        if self.offset < 0.0 {
            Self {
                normal: -self.normal,
                offset: -self.offset,
            }
        } else {
            self
        }
    }
}

/// Settings of [`fit_plane_ransac`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacOptions {
    /// A point is an inlier when its distance from the plane is at most this
    /// (mm). Also the scale below which a spread of points is called a line.
    pub threshold_mm: f64,
    /// Number of 3-point samples drawn (at least one is always drawn).
    pub iterations: usize,
    /// The fit fails unless at least this fraction of the points are inliers.
    pub min_inlier_fraction: f64,
    /// Seed of the sampler: the same points and seed give the same plane.
    pub seed: u64,
}

impl Default for RansacOptions {
    fn default() -> Self {
        Self {
            threshold_mm: 3.0,
            iterations: 500,
            min_inlier_fraction: 0.3,
            seed: 0,
        }
    }
}

/// A sample whose triangle has a sine of its angle at the first point below
/// this is treated as collinear and skipped: its normal is mostly rounding.
const MIN_SAMPLE_SINE: f64 = 1e-6;

/// Passes of "re-select inliers, re-fit" after the first least-squares fit;
/// the inlier set normally settles in one or two.
const REFINE_ROUNDS: usize = 3;

/// Iteration cap for nalgebra's SVD; it converges in far fewer on real data,
/// and a cap turns a pathological input into an error instead of a hang.
const SVD_MAX_ITERATIONS: usize = 10_000;

/// RANSAC over 3-point samples, then least-squares refinement on the inliers
/// (SVD of the centred inliers: the normal is the right singular vector of the
/// smallest singular value), re-selecting the inliers with the refined plane
/// until they settle. Returns the plane, oriented so that the camera centre
/// (the origin) is on its positive side, and the number of points within
/// `threshold_mm` of it.
///
/// Deterministic for a seed. Errors: fewer than 3 points
/// ([`FitError::TooFewPoints`]); the points, or the inliers, lie within
/// `threshold_mm` of a line, so that every plane through that line fits them
/// equally well ([`FitError::Degenerate`]); fewer inliers than
/// `min_inlier_fraction` ([`FitError::NoConsensus`]); NaN or infinity in the
/// points or options ([`FitError::NotFinite`]).
pub fn fit_plane_ransac(
    points: &[Vector3<f64>],
    options: &RansacOptions,
) -> Result<(Plane, usize), FitError> {
    if points.len() < 3 {
        return Err(FitError::TooFewPoints {
            needed: 3,
            got: points.len(),
        });
    }
    if !points.iter().all(|p| p.iter().all(|v| v.is_finite()))
        || !options.threshold_mm.is_finite()
        || !options.min_inlier_fraction.is_finite()
    {
        return Err(FitError::NotFinite);
    }
    let threshold = options.threshold_mm.max(0.0);
    let all: Vec<usize> = (0..points.len()).collect();
    if is_line_like(points, &all, threshold)? {
        return Err(FitError::Degenerate(
            "plane fit: the points are (nearly) collinear",
        ));
    }

    let needed = inliers_needed(points.len(), options.min_inlier_fraction);
    let best = ransac_best_plane(points, threshold, options.iterations, options.seed).ok_or(
        FitError::Degenerate("plane fit: every sampled triple of points was collinear"),
    )?;
    let found = inliers_of(points, &best, threshold);
    if found.len() < needed {
        return Err(FitError::NoConsensus {
            inliers: found.len(),
            needed,
        });
    }

    let plane = refine_plane(points, found, threshold)?;
    let count = inliers_of(points, &plane, threshold).len();
    if count < needed {
        return Err(FitError::NoConsensus {
            inliers: count,
            needed,
        });
    }
    Ok((plane.facing_camera(), count))
}

/// The inlier count `min_inlier_fraction` asks for, never below the three
/// points a plane needs.
fn inliers_needed(n: usize, fraction: f64) -> usize {
    let wanted = (fraction.clamp(0.0, 1.0) * n as f64).ceil() as usize;
    wanted.clamp(3, n)
}

/// Draws `iterations` 3-point samples and returns the plane with the most
/// inliers (ties go to the smaller sum of squared inlier distances), or `None`
/// when every sample was collinear.
fn ransac_best_plane(
    points: &[Vector3<f64>],
    threshold: f64,
    iterations: usize,
    seed: u64,
) -> Option<Plane> {
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut best: Option<(Plane, usize, f64)> = None;
    for _ in 0..iterations.max(1) {
        let sample = rand::seq::index::sample(&mut rng, points.len(), 3);
        let (Some(a), Some(b), Some(c)) = (
            points.get(sample.index(0)),
            points.get(sample.index(1)),
            points.get(sample.index(2)),
        ) else {
            continue;
        };
        let Some(plane) = plane_through(a, b, c) else {
            continue;
        };
        let (count, cost) = score(points, &plane, threshold);
        let better = match best {
            None => true,
            Some((_, best_count, best_cost)) => {
                count > best_count || (count == best_count && cost < best_cost)
            }
        };
        if better {
            best = Some((plane, count, cost));
        }
    }
    best.map(|(plane, _, _)| plane)
}

/// The plane through three points, or `None` when they are (nearly) collinear.
fn plane_through(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> Option<Plane> {
    let (ab, ac) = (b - a, c - a);
    let cross = ab.cross(&ac);
    let norm = cross.norm();
    if !above(norm, MIN_SAMPLE_SINE * ab.norm() * ac.norm()) {
        return None;
    }
    let normal = cross / norm;
    Some(Plane {
        normal,
        offset: -normal.dot(a),
    })
}

/// Inlier count and sum of squared inlier distances of a candidate plane.
///
/// This is the RANSAC inner loop (iterations × points), so it spells the dot
/// product out: unoptimised builds run it several times faster than
/// `Plane::distance`.
fn score(points: &[Vector3<f64>], plane: &Plane, threshold: f64) -> (usize, f64) {
    let (a, b, c, d) = (plane.normal.x, plane.normal.y, plane.normal.z, plane.offset);
    let mut count = 0;
    let mut cost = 0.0;
    for p in points {
        let [x, y, z] = p.data.0[0];
        let distance = (a * x + b * y + c * z + d).abs();
        if distance <= threshold {
            count += 1;
            cost += distance * distance;
        }
    }
    (count, cost)
}

/// Indices of the points within `threshold` of the plane.
fn inliers_of(points: &[Vector3<f64>], plane: &Plane, threshold: f64) -> Vec<usize> {
    points
        .iter()
        .enumerate()
        .filter(|(_, p)| plane.distance(p).abs() <= threshold)
        .map(|(i, _)| i)
        .collect()
}

/// Least-squares plane of the inliers, re-selecting the inliers with each new
/// plane: the RANSAC sample plane is only as good as three noisy points, and
/// the refined plane may gain (or lose) points near the threshold.
fn refine_plane(
    points: &[Vector3<f64>],
    mut inliers: Vec<usize>,
    threshold: f64,
) -> Result<Plane, FitError> {
    let mut plane = least_squares_plane(points, &inliers, threshold)?;
    for _ in 0..REFINE_ROUNDS {
        let next = inliers_of(points, &plane, threshold);
        if next == inliers || next.len() < 3 {
            break;
        }
        inliers = next;
        plane = least_squares_plane(points, &inliers, threshold)?;
    }
    Ok(plane)
}

/// The total-least-squares plane of the selected points: through their
/// centroid, normal to their direction of least spread.
fn least_squares_plane(
    points: &[Vector3<f64>],
    selected: &[usize],
    threshold: f64,
) -> Result<Plane, FitError> {
    let (centroid, spread) = principal_spread(points, selected)?;
    let [largest, second, _] = spread.values;
    if is_line(largest, second, selected.len(), threshold) {
        return Err(FitError::Degenerate(
            "plane fit: the inliers are (nearly) collinear",
        ));
    }
    let normal = spread.least_direction;
    Ok(Plane {
        normal,
        offset: -normal.dot(&centroid),
    })
}

/// Whether the selected points lie within `threshold` of a line.
fn is_line_like(
    points: &[Vector3<f64>],
    selected: &[usize],
    threshold: f64,
) -> Result<bool, FitError> {
    let (_, spread) = principal_spread(points, selected)?;
    let [largest, second, _] = spread.values;
    Ok(is_line(largest, second, selected.len(), threshold))
}

/// A point set is a line when its RMS spread across its main direction is
/// within the inlier threshold (then every plane through that line would have
/// all of them as inliers), or is negligible next to its length.
fn is_line(largest: f64, second: f64, count: usize, threshold: f64) -> bool {
    let rms_across = second / (count.max(1) as f64).sqrt();
    largest <= 0.0 || rms_across <= threshold || second <= 1e-9 * largest
}

/// Singular values (descending) of the centred point matrix and the right
/// singular vector of the smallest one.
struct Spread {
    values: [f64; 3],
    least_direction: Vector3<f64>,
}

/// Centroid and principal spread of the selected points, by SVD of the
/// centred `m x 3` matrix (better conditioned than the scatter matrix).
fn principal_spread(
    points: &[Vector3<f64>],
    selected: &[usize],
) -> Result<(Vector3<f64>, Spread), FitError> {
    let chosen: Vec<&Vector3<f64>> = selected.iter().filter_map(|&i| points.get(i)).collect();
    if chosen.len() < 3 {
        return Err(FitError::TooFewPoints {
            needed: 3,
            got: chosen.len(),
        });
    }
    let centroid = chosen.iter().fold(Vector3::zeros(), |s, p| s + **p) / chosen.len() as f64;
    let centred = DMatrix::from_fn(chosen.len(), 3, |r, c| {
        chosen.get(r).map_or(0.0, |p| p[c] - centroid[c])
    });
    let svd =
        nalgebra::SVD::try_new_unordered(centred, false, true, f64::EPSILON, SVD_MAX_ITERATIONS)
            .ok_or(FitError::Degenerate("plane fit: SVD did not converge"))?;
    let v_t = svd.v_t.ok_or(FitError::Degenerate(
        "plane fit: SVD gave no singular vectors",
    ))?;
    let order = ascending_order(svd.singular_values.as_slice());
    let (&least, &middle, &most) = match order.as_slice() {
        [a, b, c] => (a, b, c),
        _ => {
            return Err(FitError::Degenerate(
                "plane fit: SVD gave too few singular values",
            ))
        }
    };
    let value = |k: usize| svd.singular_values.get(k).copied().unwrap_or(0.0);
    let least_direction = Vector3::new(v_t[(least, 0)], v_t[(least, 1)], v_t[(least, 2)]);
    let norm = least_direction.norm();
    if !norm.is_finite() || norm == 0.0 {
        return Err(FitError::NotFinite);
    }
    let spread = Spread {
        values: [value(most), value(middle), value(least)],
        least_direction: least_direction / norm,
    };
    Ok((centroid, spread))
}

/// Indices of `values` from the smallest value to the largest (NaN last).
fn ascending_order(values: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| {
        let (x, y) = (
            values.get(a).copied().unwrap_or(f64::NAN),
            values.get(b).copied().unwrap_or(f64::NAN),
        );
        x.total_cmp(&y)
    });
    order
}

// ---------------------------------------------------------------------------
// Surface frame
// ---------------------------------------------------------------------------

/// A rigid transform in `f64`, `surface = rotation * camera + translation`:
/// the calibration keeps this precision while it maps target touches to the
/// surface, and rounds to the core's [`RigidTransform`] once, at the end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidTransform64 {
    /// Rotation R (rows are the surface axes in camera coordinates).
    pub rotation: Matrix3<f64>,
    /// Translation t.
    pub translation: Vector3<f64>,
}

impl RigidTransform64 {
    /// The point in the surface frame.
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }

    /// The core's `f32` transform (checked by `RigidTransform::new_checked`).
    pub fn to_core(&self) -> Result<RigidTransform, GeometryError> {
        RigidTransform::new_checked(self.rotation.cast::<f32>(), self.translation.cast::<f32>())
    }
}

/// Below this length the camera x axis projected on the plane has no usable
/// direction (the camera is rolled so its x axis is the plane normal).
const MIN_PROJECTED_AXIS: f64 = 1e-3;

/// Largest departure from orthonormality / unit determinant accepted for R;
/// Gram-Schmidt in `f64` lands many orders of magnitude closer.
const ROTATION_TOLERANCE: f64 = 1e-9;

/// The rigid transform {R, t} taking camera coordinates to the surface frame,
/// in the core's `f32` type. See [`surface_frame_f64`].
pub fn surface_frame(plane: &Plane) -> Result<RigidTransform, FitError> {
    Ok(surface_frame_f64(plane)?.to_core()?)
}

/// The rigid transform {R, t} taking camera coordinates to the surface frame:
/// the plane maps to z = 0 and the camera centre (origin) to z > 0 (the normal
/// is oriented toward the camera); the surface x axis is the camera's x axis
/// projected on the plane, so that it runs along the horizon of a lateral
/// camera (if the camera x axis is the plane normal, its y axis is used
/// instead); y = z × x; the surface origin is the foot of the perpendicular
/// from the camera centre, so `t = (0, 0, camera height)`.
///
/// Errors: the camera centre lies on the plane (no side is "toward the
/// camera"), a zero normal, or a frame that is not a proper rotation
/// ([`FitError::Degenerate`]); NaN or infinity ([`FitError::NotFinite`]).
pub fn surface_frame_f64(plane: &Plane) -> Result<RigidTransform64, FitError> {
    if !plane.normal.iter().all(|v| v.is_finite()) || !plane.offset.is_finite() {
        return Err(FitError::NotFinite);
    }
    let length = plane.normal.norm();
    if !above(length, 0.0) {
        return Err(FitError::Degenerate(
            "surface frame: the plane normal is zero",
        ));
    }
    // Re-normalise so that a plane read back from a file with a slightly
    // non-unit normal still gives distances in mm.
    let unit = Plane {
        normal: plane.normal / length,
        offset: plane.offset / length,
    }
    .facing_camera();
    let height = unit.offset;
    if !above(height, 0.0) {
        return Err(FitError::Degenerate(
            "surface frame: the camera centre lies on the plane",
        ));
    }
    let z = unit.normal;
    let x = projected_axis(&z, &Vector3::x())
        .or_else(|| projected_axis(&z, &Vector3::y()))
        .ok_or(FitError::Degenerate(
            "surface frame: no camera axis has a direction on the plane",
        ))?;
    let y = z.cross(&x);
    let rotation = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
    check_rotation(&rotation)?;
    // The foot of the perpendicular, -height * z, must map to the origin:
    // R * (-height * z) + t = 0 and R * z = (0, 0, 1).
    let translation = Vector3::new(0.0, 0.0, height);
    Ok(RigidTransform64 {
        rotation,
        translation,
    })
}

/// `axis` with its component along the unit `normal` removed, normalised
/// (Gram-Schmidt), or `None` when almost nothing is left.
fn projected_axis(normal: &Vector3<f64>, axis: &Vector3<f64>) -> Option<Vector3<f64>> {
    let along = axis - normal * normal.dot(axis);
    let norm = along.norm();
    (norm > MIN_PROJECTED_AXIS).then(|| along / norm)
}

/// Refuses a frame that is not orthonormal with determinant +1: a reflected
/// frame would mirror every touch.
fn check_rotation(r: &Matrix3<f64>) -> Result<(), FitError> {
    let orthonormal = (r.transpose() * r - Matrix3::identity()).abs().max() <= ROTATION_TOLERANCE;
    if !orthonormal || (r.determinant() - 1.0).abs() > ROTATION_TOLERANCE {
        return Err(FitError::Degenerate(
            "surface frame: the axes do not form a proper rotation",
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Homography
// ---------------------------------------------------------------------------

/// A point set is collinear when the ratio of the smaller to the larger
/// principal variance of its normalised coordinates is below this (a sine of
/// about 1e-5 in spread).
const MIN_SPREAD_RATIO: f64 = 1e-10;

/// The DLT solution is not unique when the second smallest singular value of
/// the normalised system is below this fraction of the largest (three or more
/// of four points collinear, say).
const MIN_NULLITY_GAP: f64 = 1e-8;

/// H[2][2] is scaled to 1 unless it is this small next to the whole matrix
/// (the line at infinity passes near the source origin); then H is scaled to
/// unit Frobenius norm instead.
const MIN_H22: f64 = 1e-12;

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
fn normalising_transform(points: &[Vector2<f64>]) -> Option<Matrix3<f64>> {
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
fn transform_point(t: &Matrix3<f64>, p: &Vector2<f64>) -> Vector2<f64> {
    (t * p.push(1.0)).xy()
}

/// The rank test: normalised points are collinear when their 2 × 2 scatter
/// matrix is (numerically) of rank one.
fn is_collinear_2d(points: &[Vector2<f64>]) -> bool {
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
fn solve_dlt(src: &[Vector2<f64>], dst: &[Vector2<f64>]) -> Result<Matrix3<f64>, FitError> {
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
fn scale_homography(h: Matrix3<f64>) -> Result<Matrix3<f64>, FitError> {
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
fn rms_reprojection_error(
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

// ---------------------------------------------------------------------------
// Convex hull and workspace polygon
// ---------------------------------------------------------------------------

/// A hull whose area is below this fraction of its bounding box's squared
/// diagonal is a line, not a region.
const MIN_AREA_RATIO: f64 = 1e-12;

/// Turns this far below zero (as a fraction of the product of the edge
/// lengths) still count as convex: rounding in a hull's coordinates.
const CONVEXITY_TOLERANCE: f64 = 1e-12;

/// Convex hull (Andrew's monotone chain), counter-clockwise, without
/// collinear points, starting from the lowest-x (then lowest-y) point.
///
/// Errors: fewer than 3 distinct points ([`FitError::TooFewPoints`] when
/// fewer than 3 are given, else [`FitError::Degenerate`]), all points
/// (nearly) collinear ([`FitError::Degenerate`]), NaN or infinity
/// ([`FitError::NotFinite`]).
pub fn convex_hull(points: &[Vector2<f64>]) -> Result<Vec<Vector2<f64>>, FitError> {
    if points.len() < 3 {
        return Err(FitError::TooFewPoints {
            needed: 3,
            got: points.len(),
        });
    }
    if !points.iter().all(|p| p.x.is_finite() && p.y.is_finite()) {
        return Err(FitError::NotFinite);
    }
    // Adding 0.0 turns -0.0 into 0.0, so that equal points sort together.
    let mut sorted: Vec<Vector2<f64>> = points
        .iter()
        .map(|p| Vector2::new(p.x + 0.0, p.y + 0.0))
        .collect();
    sorted.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    sorted.dedup();
    if sorted.len() < 3 {
        return Err(FitError::Degenerate(
            "convex hull: fewer than 3 distinct points",
        ));
    }
    let mut lower = half_hull(sorted.iter());
    let mut upper = half_hull(sorted.iter().rev());
    // Each half ends where the other begins.
    lower.pop();
    upper.pop();
    lower.append(&mut upper);
    if lower.len() < 3 || signed_area(&lower) <= MIN_AREA_RATIO * bounding_diagonal_squared(&sorted)
    {
        return Err(FitError::Degenerate(
            "convex hull: the points are (nearly) collinear",
        ));
    }
    Ok(lower)
}

/// One chain of the monotone-chain hull: keeps only strict left turns.
fn half_hull<'a>(points: impl Iterator<Item = &'a Vector2<f64>>) -> Vec<Vector2<f64>> {
    let mut chain: Vec<Vector2<f64>> = Vec::new();
    for p in points {
        while let [.., o, a] = chain.as_slice() {
            if cross(o, a, p) > 0.0 {
                break;
            }
            chain.pop();
        }
        chain.push(*p);
    }
    chain
}

/// z of (a - o) × (b - o): positive for a left (counter-clockwise) turn.
fn cross(o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    perp_dot(&(a - o), &(b - o))
}

/// z of u × v.
fn perp_dot(u: &Vector2<f64>, v: &Vector2<f64>) -> f64 {
    u.x * v.y - u.y * v.x
}

/// Shoelace area, positive for counter-clockwise order.
fn signed_area(polygon: &[Vector2<f64>]) -> f64 {
    edges(polygon).map(|(a, b)| perp_dot(a, b)).sum::<f64>() / 2.0
}

/// The closed polygon's edges (last vertex back to the first).
fn edges(polygon: &[Vector2<f64>]) -> impl Iterator<Item = (&Vector2<f64>, &Vector2<f64>)> {
    polygon.iter().zip(polygon.iter().cycle().skip(1))
}

fn bounding_diagonal_squared(points: &[Vector2<f64>]) -> f64 {
    let first = points.first().copied().unwrap_or_else(Vector2::zeros);
    let (lo, hi) = points
        .iter()
        .fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    (hi - lo).norm_squared()
}

/// Grows a convex counter-clockwise polygon outward by `margin` (each edge
/// moves `margin` along its outward normal; each vertex moves to where its
/// two moved edges meet), then, while it has more than `max_vertices`
/// vertices, removes one by *edge extension*: an edge is dropped and the
/// edges on either side of it are extended until they meet, its two end
/// vertices becoming that one meeting point. That only adds area, so the
/// result still contains the grown polygon (and every point the hull was made
/// of); the edge whose removal adds the least area goes first, and edges
/// whose neighbours do not meet beyond them (they are parallel or diverge)
/// are skipped.
///
/// Errors: fewer than 3 vertices ([`FitError::TooFewPoints`]); a polygon that
/// is not convex and counter-clockwise, a negative margin, `max_vertices`
/// below 3, or a polygon that cannot be reduced to `max_vertices` (a
/// parallelogram cannot become a triangle) ([`FitError::Degenerate`]); NaN or
/// infinity ([`FitError::NotFinite`]).
pub fn grow_polygon(
    hull: &[Vector2<f64>],
    margin: f64,
    max_vertices: usize,
) -> Result<Vec<Vector2<f64>>, FitError> {
    if hull.len() < 3 {
        return Err(FitError::TooFewPoints {
            needed: 3,
            got: hull.len(),
        });
    }
    if !margin.is_finite() || !hull.iter().all(|p| p.x.is_finite() && p.y.is_finite()) {
        return Err(FitError::NotFinite);
    }
    if margin < 0.0 {
        return Err(FitError::Degenerate(
            "polygon growth: the margin is negative",
        ));
    }
    if max_vertices < 3 {
        return Err(FitError::Degenerate(
            "polygon growth: max_vertices is below 3",
        ));
    }
    if !is_convex_ccw(hull) {
        return Err(FitError::Degenerate(
            "polygon growth: the polygon is not convex and counter-clockwise",
        ));
    }
    let mut polygon = offset_polygon(hull, margin)?;
    while polygon.len() > max_vertices {
        let (edge, corner) = cheapest_edge_removal(&polygon).ok_or(FitError::Degenerate(
            "polygon growth: cannot reduce to max_vertices without losing area",
        ))?;
        remove_edge(&mut polygon, edge, corner);
    }
    Ok(polygon)
}

/// Vertex `i` of a closed polygon, counting modulo its length.
fn vertex(polygon: &[Vector2<f64>], i: usize) -> Vector2<f64> {
    match polygon.len() {
        0 => Vector2::zeros(),
        n => polygon.get(i % n).copied().unwrap_or_else(Vector2::zeros),
    }
}

/// Non-zero edges, positive area, and no right turn beyond rounding.
fn is_convex_ccw(polygon: &[Vector2<f64>]) -> bool {
    let n = polygon.len();
    let turns_left = (0..n).all(|i| {
        let (a, b, c) = (
            vertex(polygon, i),
            vertex(polygon, i + 1),
            vertex(polygon, i + 2),
        );
        let (ab, bc) = (b - a, c - b);
        let scale = ab.norm() * bc.norm();
        scale > 0.0 && perp_dot(&ab, &bc) >= -CONVEXITY_TOLERANCE * scale
    });
    turns_left && signed_area(polygon) > 0.0
}

/// Unit outward normal of the edge a → b of a counter-clockwise polygon.
fn outward_normal(a: &Vector2<f64>, b: &Vector2<f64>) -> Vector2<f64> {
    let d = (b - a).normalize();
    Vector2::new(d.y, -d.x)
}

/// Each vertex moved to the meeting point of its two edges offset by
/// `margin`: `v + margin (n1 + n2) / (1 + n1·n2)`, which stays accurate when
/// the edges are nearly parallel (where intersecting lines would not).
fn offset_polygon(polygon: &[Vector2<f64>], margin: f64) -> Result<Vec<Vector2<f64>>, FitError> {
    let n = polygon.len();
    (0..n)
        .map(|i| {
            let (prev, v, next) = (
                vertex(polygon, i + n - 1),
                vertex(polygon, i),
                vertex(polygon, i + 1),
            );
            let (n1, n2) = (outward_normal(&prev, &v), outward_normal(&v, &next));
            let denominator = 1.0 + n1.dot(&n2);
            if !above(denominator, 1e-12) {
                return Err(FitError::Degenerate(
                    "polygon growth: a vertex is too sharp to offset",
                ));
            }
            let moved = v + (n1 + n2) * (margin / denominator);
            if moved.x.is_finite() && moved.y.is_finite() {
                Ok(moved)
            } else {
                Err(FitError::NotFinite)
            }
        })
        .collect()
}

/// The edge (index of its first vertex) whose removal by edge extension adds
/// the least area, and the meeting point that replaces its two vertices;
/// `None` when no edge can be removed without losing containment.
fn cheapest_edge_removal(polygon: &[Vector2<f64>]) -> Option<(usize, Vector2<f64>)> {
    let n = polygon.len();
    if n <= 3 {
        return None;
    }
    (0..n)
        .filter_map(|i| {
            let (before, a, b, after) = (
                vertex(polygon, i + n - 1),
                vertex(polygon, i),
                vertex(polygon, i + 1),
                vertex(polygon, i + 2),
            );
            let corner = extension_corner(&before, &a, &b, &after)?;
            let added = cross(&a, &b, &corner).abs() / 2.0;
            Some((i, corner, added))
        })
        .min_by(|x, y| x.2.total_cmp(&y.2))
        .map(|(i, corner, _)| (i, corner))
}

/// Where the edge before → a, extended past a, meets the edge b → after,
/// extended back past b; `None` when they are parallel or meet on the inside.
fn extension_corner(
    before: &Vector2<f64>,
    a: &Vector2<f64>,
    b: &Vector2<f64>,
    after: &Vector2<f64>,
) -> Option<Vector2<f64>> {
    let (d1, d2) = (a - before, after - b);
    let denominator = perp_dot(&d1, &d2);
    // The two directions must turn left by less than 180° for the extended
    // edges to meet beyond a and before b.
    if !above(denominator, CONVEXITY_TOLERANCE * d1.norm() * d2.norm()) {
        return None;
    }
    let ab = b - a;
    let s = perp_dot(&ab, &d2) / denominator; // corner = a + s d1
    let u = perp_dot(&d1, &ab) / denominator; // corner = b - u d2
    let corner = a + d1 * s;
    (s >= 0.0 && u >= 0.0 && corner.x.is_finite() && corner.y.is_finite()).then_some(corner)
}

/// Replaces vertices `edge` and `edge + 1` (cyclically) by `corner`.
fn remove_edge(polygon: &mut Vec<Vector2<f64>>, edge: usize, corner: Vector2<f64>) {
    let n = polygon.len();
    if n == 0 {
        return;
    }
    let first = edge % n;
    let second = (edge + 1) % n;
    if let Some(v) = polygon.get_mut(first) {
        *v = corner;
    }
    polygon.remove(second);
}

/// The core's `f32` polygon (checked by `Polygon::new_checked`), e.g.
/// `let q: Polygon = polygon_to_core(&grown)?;`.
pub fn polygon_to_core<const N: usize>(
    vertices: &[Vector2<f64>],
) -> Result<Polygon<N>, GeometryError> {
    let rounded: Vec<Vector2<f32>> = vertices.iter().map(|v| v.cast::<f32>()).collect();
    Polygon::new_checked(&rounded)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;
    use proptest::prelude::*;
    use rand::Rng;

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
}
