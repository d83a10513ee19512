//! The workspace polygon Q: the convex hull, grown by a margin, reduced to what the core holds.

use nalgebra::Vector2;
use omnisurf_core::geometry::{GeometryError, Polygon};

use super::*;

// ---------------------------------------------------------------------------
// Convex hull and workspace polygon
// ---------------------------------------------------------------------------

/// A hull whose area is below this fraction of its bounding box's squared
/// diagonal is a line, not a region.
pub(super) const MIN_AREA_RATIO: f64 = 1e-12;

/// Turns this far below zero (as a fraction of the product of the edge
/// lengths) still count as convex: rounding in a hull's coordinates.
pub(super) const CONVEXITY_TOLERANCE: f64 = 1e-12;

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
pub(super) fn half_hull<'a>(points: impl Iterator<Item = &'a Vector2<f64>>) -> Vec<Vector2<f64>> {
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
pub(super) fn cross(o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    perp_dot(&(a - o), &(b - o))
}

/// z of u × v.
pub(super) fn perp_dot(u: &Vector2<f64>, v: &Vector2<f64>) -> f64 {
    u.x * v.y - u.y * v.x
}

/// Shoelace area, positive for counter-clockwise order.
pub(super) fn signed_area(polygon: &[Vector2<f64>]) -> f64 {
    edges(polygon).map(|(a, b)| perp_dot(a, b)).sum::<f64>() / 2.0
}

/// The closed polygon's edges (last vertex back to the first).
pub(super) fn edges(
    polygon: &[Vector2<f64>],
) -> impl Iterator<Item = (&Vector2<f64>, &Vector2<f64>)> {
    polygon.iter().zip(polygon.iter().cycle().skip(1))
}

pub(super) fn bounding_diagonal_squared(points: &[Vector2<f64>]) -> f64 {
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
pub(super) fn vertex(polygon: &[Vector2<f64>], i: usize) -> Vector2<f64> {
    match polygon.len() {
        0 => Vector2::zeros(),
        n => polygon.get(i % n).copied().unwrap_or_else(Vector2::zeros),
    }
}

/// Non-zero edges, positive area, and no right turn beyond rounding.
pub(super) fn is_convex_ccw(polygon: &[Vector2<f64>]) -> bool {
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
pub(super) fn outward_normal(a: &Vector2<f64>, b: &Vector2<f64>) -> Vector2<f64> {
    let d = (b - a).normalize();
    Vector2::new(d.y, -d.x)
}

/// Each vertex moved to the meeting point of its two edges offset by
/// `margin`: `v + margin (n1 + n2) / (1 + n1·n2)`, which stays accurate when
/// the edges are nearly parallel (where intersecting lines would not).
pub(super) fn offset_polygon(
    polygon: &[Vector2<f64>],
    margin: f64,
) -> Result<Vec<Vector2<f64>>, FitError> {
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
pub(super) fn cheapest_edge_removal(polygon: &[Vector2<f64>]) -> Option<(usize, Vector2<f64>)> {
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
pub(super) fn extension_corner(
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
pub(super) fn remove_edge(polygon: &mut Vec<Vector2<f64>>, edge: usize, corner: Vector2<f64>) {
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
