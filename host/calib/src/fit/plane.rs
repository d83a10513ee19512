//! The plane P: RANSAC over the traced points, refined by least squares.

use nalgebra::{DMatrix, Vector3};
use rand::rngs::SmallRng;
use rand::SeedableRng;

use super::*;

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
    pub(super) fn facing_camera(self) -> Self {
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
pub(super) const MIN_SAMPLE_SINE: f64 = 1e-6;

/// Passes of "re-select inliers, re-fit" after the first least-squares fit;
/// the inlier set normally settles in one or two.
pub(super) const REFINE_ROUNDS: usize = 3;

/// Iteration cap for nalgebra's SVD; it converges in far fewer on real data,
/// and a cap turns a pathological input into an error instead of a hang.
pub(super) const SVD_MAX_ITERATIONS: usize = 10_000;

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
pub(super) fn inliers_needed(n: usize, fraction: f64) -> usize {
    let wanted = (fraction.clamp(0.0, 1.0) * n as f64).ceil() as usize;
    wanted.clamp(3, n)
}

/// Draws `iterations` 3-point samples and returns the plane with the most
/// inliers (ties go to the smaller sum of squared inlier distances), or `None`
/// when every sample was collinear.
pub(super) fn ransac_best_plane(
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
pub(super) fn plane_through(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> Option<Plane> {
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
pub(super) fn score(points: &[Vector3<f64>], plane: &Plane, threshold: f64) -> (usize, f64) {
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
pub(super) fn inliers_of(points: &[Vector3<f64>], plane: &Plane, threshold: f64) -> Vec<usize> {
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
pub(super) fn refine_plane(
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
pub(super) fn least_squares_plane(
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
pub(super) fn is_line_like(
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
pub(super) fn is_line(largest: f64, second: f64, count: usize, threshold: f64) -> bool {
    let rms_across = second / (count.max(1) as f64).sqrt();
    largest <= 0.0 || rms_across <= threshold || second <= 1e-9 * largest
}

/// Singular values (descending) of the centred point matrix and the right
/// singular vector of the smallest one.
pub(super) struct Spread {
    values: [f64; 3],
    least_direction: Vector3<f64>,
}

/// Centroid and principal spread of the selected points, by SVD of the
/// centred `m x 3` matrix (better conditioned than the scatter matrix).
pub(super) fn principal_spread(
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
pub(super) fn ascending_order(values: &[f64]) -> Vec<usize> {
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
