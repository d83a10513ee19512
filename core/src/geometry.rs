//! Surface geometry: the plane P, the rigid transform {R, t} that maps it to
//! z = 0, the homography H to display coordinates, and the workspace polygon Q.

use heapless::Vec;
use nalgebra::{Matrix3, Vector2, Vector3};

use crate::config::MAX_POLYGON;

/// Why a piece of geometry was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum GeometryError {
    /// A matrix or vector holds NaN or infinity.
    NotFinite,
    /// The rotation is not orthonormal with determinant +1.
    NotARotation,
    /// The homography is singular (or numerically so).
    SingularHomography,
    /// The polygon has fewer than three vertices.
    TooFewVertices,
    /// The polygon has more vertices than the core can hold.
    TooManyVertices,
    /// Two non-adjacent edges of the polygon cross.
    SelfIntersecting,
    /// The polygon has no area.
    Degenerate,
}

impl core::fmt::Display for GeometryError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::NotFinite => "value is not finite (NaN or infinity)",
            Self::NotARotation => "rotation is not orthonormal with determinant +1",
            Self::SingularHomography => "homography is singular",
            Self::TooFewVertices => "polygon needs at least three vertices",
            Self::TooManyVertices => "polygon has more vertices than the core can hold",
            Self::SelfIntersecting => "polygon edges cross each other",
            Self::Degenerate => "polygon has no area",
        })
    }
}

impl core::error::Error for GeometryError {}

/// Maps camera-frame points to the surface frame, where the surface is z = 0
/// and +z points away from the surface towards the camera side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidTransform {
    /// Rotation R.
    pub rotation: Matrix3<f32>,
    /// Translation t: `surface = R * camera + t`.
    pub translation: Vector3<f32>,
}

impl RigidTransform {
    /// The transform that changes nothing.
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// Checks R is a proper rotation (to 1e-3) and every number is finite.
    pub fn new_checked(
        rotation: Matrix3<f32>,
        translation: Vector3<f32>,
    ) -> Result<Self, GeometryError> {
        if !rotation
            .iter()
            .chain(translation.iter())
            .all(|v| v.is_finite())
        {
            return Err(GeometryError::NotFinite);
        }
        let err = (rotation.transpose() * rotation - Matrix3::identity())
            .abs()
            .max();
        if err > 1e-3 || rotation.determinant() < 0.0 {
            return Err(GeometryError::NotARotation);
        }
        Ok(Self {
            rotation,
            translation,
        })
    }

    /// The point in the surface frame.
    #[inline]
    pub fn apply(&self, p: &Vector3<f32>) -> Vector3<f32> {
        self.rotation * p + self.translation
    }

    /// The surface-frame point's projection on P: transform and drop z.
    #[inline]
    pub fn surface_xy(&self, p: &Vector3<f32>) -> Vector2<f32> {
        self.apply(p).xy()
    }

    /// The camera centre in the surface frame.
    pub fn camera_position(&self) -> Vector3<f32> {
        self.translation
    }
}

/// A 3x3 homography from surface xy (mm) to display (u, v).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Homography(Matrix3<f32>);

impl Homography {
    /// Checks the matrix is finite and invertible.
    pub fn new_checked(m: Matrix3<f32>) -> Result<Self, GeometryError> {
        if !m.iter().all(|v| v.is_finite()) {
            return Err(GeometryError::NotFinite);
        }
        // Singular relative to the size of its columns, so that the units of
        // the two planes (mm, display pixels) do not decide it.
        let columns: f32 = m.column_iter().map(|c| c.norm()).product();
        if columns == 0.0 || libm::fabsf(m.determinant()) <= 1e-9 * columns {
            return Err(GeometryError::SingularHomography);
        }
        Ok(Self(m))
    }

    /// The matrix.
    pub fn matrix(&self) -> &Matrix3<f32> {
        &self.0
    }

    /// Maps a surface point; `None` on the line at infinity.
    #[inline]
    pub fn apply(&self, xy: &Vector2<f32>) -> Option<Vector2<f32>> {
        let h = self.0 * Vector3::new(xy.x, xy.y, 1.0);
        if h.z.abs() < 1e-12 {
            return None;
        }
        Some(Vector2::new(h.x / h.z, h.y / h.z))
    }

    /// The inverse mapping, display to surface.
    pub fn inverse(&self) -> Option<Self> {
        self.0.try_inverse().and_then(|m| Self::new_checked(m).ok())
    }
}

/// A simple polygon (the workspace Q), on the surface plane, in mm.
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon<const N: usize = MAX_POLYGON> {
    vertices: Vec<Vector2<f32>, N>,
}

impl<const N: usize> Polygon<N> {
    /// Checks the vertices form a simple polygon with area.
    pub fn new_checked(vertices: &[Vector2<f32>]) -> Result<Self, GeometryError> {
        if vertices.len() < 3 {
            return Err(GeometryError::TooFewVertices);
        }
        if !vertices.iter().all(|v| v.x.is_finite() && v.y.is_finite()) {
            return Err(GeometryError::NotFinite);
        }
        let vertices: Vec<_, N> =
            Vec::from_slice(vertices).map_err(|_| GeometryError::TooManyVertices)?;
        let polygon = Self { vertices };
        if polygon.self_intersects() {
            return Err(GeometryError::SelfIntersecting);
        }
        if libm::fabsf(polygon.signed_area()) < 1e-6 {
            return Err(GeometryError::Degenerate);
        }
        Ok(polygon)
    }

    /// The vertices, in order.
    pub fn vertices(&self) -> &[Vector2<f32>] {
        &self.vertices
    }

    pub(crate) fn edges(&self) -> impl Iterator<Item = (Vector2<f32>, Vector2<f32>)> + '_ {
        let n = self.vertices.len();
        (0..n).filter_map(move |i| Some((*self.vertices.get(i)?, *self.vertices.get((i + 1) % n)?)))
    }

    /// Shoelace area, positive for counter-clockwise order.
    pub fn signed_area(&self) -> f32 {
        self.edges()
            .map(|(a, b)| a.x * b.y - b.x * a.y)
            .sum::<f32>()
            / 2.0
    }

    fn self_intersects(&self) -> bool {
        let n = self.vertices.len();
        let edges = || self.edges().enumerate();
        edges().any(|(i, (a, b))| {
            edges().any(|(j, (c, d))| {
                let adjacent = i == j || (i + 1) % n == j || (j + 1) % n == i;
                !adjacent && segments_cross(a, b, c, d)
            })
        })
    }

    /// Point-in-polygon by crossing number; points on an edge may go either way.
    #[inline]
    pub fn contains(&self, p: &Vector2<f32>) -> bool {
        let mut inside = false;
        for (a, b) in self.edges() {
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
                if p.x < x {
                    inside = !inside;
                }
            }
        }
        inside
    }
}

/// An axis-aligned box on the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: Vector2<f32>,
    /// Upper corner.
    pub max: Vector2<f32>,
}

impl Aabb {
    /// The bounds of `points` (empty bounds for no points).
    pub fn of(points: &[Vector2<f32>]) -> Self {
        let mut b = Self {
            min: Vector2::repeat(f32::INFINITY),
            max: Vector2::repeat(f32::NEG_INFINITY),
        };
        for p in points {
            b.min = b.min.inf(p);
            b.max = b.max.sup(p);
        }
        b
    }

    /// Whether `p` lies inside (edges included).
    #[inline]
    pub fn contains(&self, p: &Vector2<f32>) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }

    fn corners(&self) -> [Vector2<f32>; 4] {
        [
            self.min,
            Vector2::new(self.max.x, self.min.y),
            self.max,
            Vector2::new(self.min.x, self.max.y),
        ]
    }
}

/// A polygon with two boxes that answer most point tests without it: one
/// around it and one inside it. Per-pixel workspace tests go through this.
#[derive(Debug, Clone, PartialEq)]
pub struct Region<const N: usize = MAX_POLYGON> {
    polygon: Polygon<N>,
    outer: Aabb,
    inner: Option<Aabb>,
}

/// Halvings in the search for the inner box: 2^-16 of the polygon's size.
const INNER_BOX_STEPS: usize = 16;

impl<const N: usize> Region<N> {
    /// Prepares the tests for `polygon`.
    pub fn new(polygon: Polygon<N>) -> Self {
        let outer = Aabb::of(polygon.vertices());
        let inner = Self::inner_box(&polygon, &outer);
        Self {
            polygon,
            outer,
            inner,
        }
    }

    /// The polygon.
    pub fn polygon(&self) -> &Polygon<N> {
        &self.polygon
    }

    /// The outer box shrunk about the vertices' centroid until it fits inside
    /// the polygon: corners inside, no vertex inside it, no edge through it.
    fn inner_box(polygon: &Polygon<N>, outer: &Aabb) -> Option<Aabb> {
        let n = polygon.vertices().len() as f32;
        let centre = polygon
            .vertices()
            .iter()
            .fold(Vector2::zeros(), |a, v| a + v)
            / n;
        let half = (outer.max - outer.min) / 2.0;
        let scaled = |s: f32| Aabb {
            min: centre - half * s,
            max: centre + half * s,
        };
        let fits = |b: &Aabb| {
            let corners = b.corners();
            corners.iter().all(|c| polygon.contains(c))
                && !polygon
                    .vertices()
                    .iter()
                    .any(|v| v.x > b.min.x && v.x < b.max.x && v.y > b.min.y && v.y < b.max.y)
                && !polygon.edges().any(|(a, e)| {
                    (0..4).any(|i| {
                        let (c, d) = (corners.get(i).copied(), corners.get((i + 1) % 4).copied());
                        matches!((c, d), (Some(c), Some(d)) if segments_cross(a, e, c, d))
                    })
                })
        };
        let (mut lo, mut hi) = (0.0f32, 1.0f32);
        if !fits(&scaled(1e-3)) {
            return None;
        }
        for _ in 0..INNER_BOX_STEPS {
            let mid = (lo + hi) / 2.0;
            if fits(&scaled(mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(scaled(lo.max(1e-3)))
    }

    /// Point in region; the same answer as the polygon's test.
    #[inline]
    pub fn contains(&self, p: &Vector2<f32>) -> bool {
        if self.inner.is_some_and(|b| b.contains(p)) {
            return true;
        }
        self.outer.contains(p) && self.polygon.contains(p)
    }
}

fn cross(o: Vector2<f32>, a: Vector2<f32>, b: Vector2<f32>) -> f32 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

fn segments_cross(a: Vector2<f32>, b: Vector2<f32>, c: Vector2<f32>, d: Vector2<f32>) -> bool {
    let d1 = cross(c, d, a);
    let d2 = cross(c, d, b);
    let d3 = cross(a, b, c);
    let d4 = cross(a, b, d);
    (d1 > 0.0) != (d2 > 0.0)
        && (d3 > 0.0) != (d4 > 0.0)
        && d1 != 0.0
        && d2 != 0.0
        && d3 != 0.0
        && d4 != 0.0
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;

    fn square() -> Polygon {
        let v = [
            Vector2::new(0.0, 0.0),
            Vector2::new(10.0, 0.0),
            Vector2::new(10.0, 10.0),
            Vector2::new(0.0, 10.0),
        ];
        Polygon::new_checked(&v).unwrap_or_else(|_| unreachable!())
    }

    #[test]
    fn polygon_contains() {
        let q = square();
        assert!(q.contains(&Vector2::new(5.0, 5.0)));
        assert!(!q.contains(&Vector2::new(15.0, 5.0)));
        assert!(!q.contains(&Vector2::new(5.0, -0.1)));
        assert!((q.signed_area() - 100.0).abs() < 1e-4);
    }

    #[test]
    fn region_answers_as_the_polygon_does() {
        // An L shape: the inner box must not cover the notch.
        let v = [
            Vector2::new(0.0, 0.0),
            Vector2::new(10.0, 0.0),
            Vector2::new(10.0, 6.0),
            Vector2::new(6.0, 6.0),
            Vector2::new(6.0, 10.0),
            Vector2::new(0.0, 10.0),
        ];
        let q = Polygon::<8>::new_checked(&v).unwrap();
        let region = Region::new(q.clone());
        assert!(region.inner.is_some());
        let mut seed = 12345u32;
        for _ in 0..5000 {
            seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
            let x = (seed >> 8) as f32 / (1u32 << 24) as f32 * 14.0 - 2.0;
            seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
            let y = (seed >> 8) as f32 / (1u32 << 24) as f32 * 14.0 - 2.0;
            let p = Vector2::new(x, y);
            assert_eq!(region.contains(&p), q.contains(&p), "{p:?}");
        }
    }

    #[test]
    fn bow_tie_is_refused() {
        let v = [
            Vector2::new(0.0, 0.0),
            Vector2::new(10.0, 10.0),
            Vector2::new(10.0, 0.0),
            Vector2::new(0.0, 10.0),
        ];
        assert_eq!(
            Polygon::<8>::new_checked(&v),
            Err(GeometryError::SelfIntersecting)
        );
    }

    #[test]
    fn degenerate_and_oversized_polygons_are_refused() {
        let line = [
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, 1.0),
            Vector2::new(2.0, 2.0),
        ];
        assert_eq!(
            Polygon::<8>::new_checked(&line),
            Err(GeometryError::Degenerate)
        );
        let many = [Vector2::new(0.0, 0.0); 9];
        assert_eq!(
            Polygon::<8>::new_checked(&many),
            Err(GeometryError::TooManyVertices)
        );
    }

    #[test]
    fn singular_homography_is_refused() {
        assert_eq!(
            Homography::new_checked(Matrix3::zeros()),
            Err(GeometryError::SingularHomography)
        );
        let mut m = Matrix3::identity();
        m[(0, 0)] = f32::NAN;
        assert_eq!(Homography::new_checked(m), Err(GeometryError::NotFinite));
    }

    #[test]
    fn a_well_conditioned_homography_in_mixed_units_is_accepted() {
        // Surface mm 0.6–1.6 m out to a 1920x1080 display.
        let m = Matrix3::new(1.92, 0.0, 960.0, 0.0, -1.08, 1728.0, 0.0, 0.0, 1.0);
        assert!(Homography::new_checked(m).is_ok());
    }

    #[test]
    fn homography_inverse_round_trips() {
        let m = Matrix3::new(1.2, 0.1, 30.0, -0.05, 0.9, 12.0, 1e-4, 2e-4, 1.0);
        let h = Homography::new_checked(m).unwrap_or_else(|_| unreachable!());
        let inv = h.inverse().unwrap_or_else(|| unreachable!());
        let p = Vector2::new(120.0, -40.0);
        let back = h
            .apply(&p)
            .and_then(|q| inv.apply(&q))
            .unwrap_or_else(Vector2::zeros);
        assert!((back - p).norm() < 1e-2);
    }

    #[test]
    fn reflection_is_not_a_rotation() {
        let r = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        assert_eq!(
            RigidTransform::new_checked(r, Vector3::zeros()),
            Err(GeometryError::NotARotation)
        );
    }
}
