//! Surface geometry: the plane P, the rigid transform {R, t} that maps it to
//! z = 0, the homography H to display coordinates, and the workspace polygon Q.

use heapless::Vec;
use nalgebra::{Matrix3, Vector2, Vector3};

use crate::config::MAX_POLYGON;

/// Why a piece of geometry was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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
        let scale = m.abs().max();
        if scale == 0.0 || (m / scale).determinant().abs() < 1e-9 {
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

    fn edges(&self) -> impl Iterator<Item = (Vector2<f32>, Vector2<f32>)> + '_ {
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
