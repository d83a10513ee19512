//! A fitted surface as a tensor-product B-spline (Piegl & Tiller, *The NURBS
//! Book*, ch. 2–3), in fixed memory: point, normal, the closest point to a 3D
//! point and where a ray meets it.
//!
//! The host fits it (global least squares over the empty surface); the core
//! only evaluates it, so everything here is checked once in
//! [`BSplineSurface::new_checked`] and the evaluations cannot fail.

use heapless::Vec;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

use crate::config::{MAX_SURFACE_CONTROL, MAX_SURFACE_KNOTS};

/// Highest degree evaluated (cubic).
pub const MAX_DEGREE: usize = 3;
const ORDER: usize = MAX_DEGREE + 1;

/// Newton steps of [`BSplineSurface::closest`] and [`BSplineSurface::ray_hit`].
pub const NEWTON_STEPS: usize = 8;

/// Why a surface was refused; each names the field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SurfaceError {
    /// A degree outside 1..=3.
    Degree(&'static str),
    /// A knot or control coordinate that is NaN or infinite.
    NotFinite(&'static str),
    /// Knots that decrease, or a knot vector with an empty domain.
    KnotsNotIncreasing(&'static str),
    /// A knot vector whose length is not control points + degree + 1.
    KnotCount(&'static str),
    /// More control points or knots than the capacity, or too few control
    /// points for the degree.
    GridSize(&'static str),
}

impl core::fmt::Display for SurfaceError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Degree(n) => write!(f, "surface field `{n}`: degree must be 1 to 3"),
            Self::NotFinite(n) => write!(f, "surface field `{n}`: value is not finite"),
            Self::KnotsNotIncreasing(n) => {
                write!(f, "surface field `{n}`: knots must increase")
            }
            Self::KnotCount(n) => write!(
                f,
                "surface field `{n}`: knot count must be control points + degree + 1"
            ),
            Self::GridSize(n) => write!(
                f,
                "surface field `{n}`: control grid is larger than the capacity or too small for the degree"
            ),
        }
    }
}

impl core::error::Error for SurfaceError {}

/// A point of the surface with its first derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// S(u, v).
    pub point: Vector3<f32>,
    /// ∂S/∂u.
    pub du: Vector3<f32>,
    /// ∂S/∂v.
    pub dv: Vector3<f32>,
}

impl SurfacePoint {
    /// Unit normal, oriented to +z (towards the camera in the surface frame).
    pub fn normal(&self) -> Vector3<f32> {
        let n = self.du.cross(&self.dv);
        let len = n.norm();
        if len.is_nan() || len <= 0.0 {
            return Vector3::z();
        }
        if n.z < 0.0 {
            -n / len
        } else {
            n / len
        }
    }
}

/// The closest surface point to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    /// Parameters (u, v) of the foot point.
    pub params: Vector2<f32>,
    /// The foot point.
    pub point: Vector3<f32>,
    /// Distance from the query point, signed: positive on the normal's side.
    pub distance: f32,
}

/// A clamped, non-rational B-spline surface with at most `C` control points
/// and `K` knots per direction. Control point (i, j) is `control[i * n_v + j]`,
/// i along u.
#[derive(Debug, Clone, PartialEq)]
pub struct BSplineSurface<const C: usize = MAX_SURFACE_CONTROL, const K: usize = MAX_SURFACE_KNOTS>
{
    degree_u: usize,
    degree_v: usize,
    knots_u: Vec<f32, K>,
    knots_v: Vec<f32, K>,
    n_u: usize,
    n_v: usize,
    control: Vec<Vector3<f32>, C>,
    /// Affine map from surface-frame xy to parameters, for starting guesses:
    /// params ≈ scale ⊙ (xy − origin) + domain start.
    guess_origin: Vector2<f32>,
    guess_scale: Vector2<f32>,
}

fn check_knots(
    knots: &[f32],
    degree: usize,
    n: usize,
    name: &'static str,
) -> Result<(), SurfaceError> {
    if knots.iter().any(|k| !k.is_finite()) {
        return Err(SurfaceError::NotFinite(name));
    }
    if knots.len() != n + degree + 1 {
        return Err(SurfaceError::KnotCount(name));
    }
    if knots.windows(2).any(|w| matches!(w, [a, b] if b < a)) {
        return Err(SurfaceError::KnotsNotIncreasing(name));
    }
    let start = knots.get(degree).copied().unwrap_or(0.0);
    let end = knots.get(n).copied().unwrap_or(0.0);
    if end.is_nan() || start.is_nan() || end <= start {
        return Err(SurfaceError::KnotsNotIncreasing(name));
    }
    Ok(())
}

impl<const C: usize, const K: usize> BSplineSurface<C, K> {
    /// Checks and builds a surface: degrees 1..=3, finite values,
    /// non-decreasing knots with a non-empty domain, `knots = n + degree + 1`
    /// per direction, `n_u * n_v` control points within the capacity.
    pub fn new_checked(
        degree: (usize, usize),
        knots_u: &[f32],
        knots_v: &[f32],
        grid: (usize, usize),
        control: &[Vector3<f32>],
    ) -> Result<Self, SurfaceError> {
        let (degree_u, degree_v) = degree;
        let (n_u, n_v) = grid;
        if !(1..=MAX_DEGREE).contains(&degree_u) {
            return Err(SurfaceError::Degree("degree_u"));
        }
        if !(1..=MAX_DEGREE).contains(&degree_v) {
            return Err(SurfaceError::Degree("degree_v"));
        }
        if n_u <= degree_u || n_v <= degree_v || n_u.saturating_mul(n_v) > C {
            return Err(SurfaceError::GridSize("grid"));
        }
        if control.len() != n_u * n_v {
            return Err(SurfaceError::GridSize("control"));
        }
        if knots_u.len() > K {
            return Err(SurfaceError::GridSize("knots_u"));
        }
        if knots_v.len() > K {
            return Err(SurfaceError::GridSize("knots_v"));
        }
        check_knots(knots_u, degree_u, n_u, "knots_u")?;
        check_knots(knots_v, degree_v, n_v, "knots_v")?;
        if control.iter().any(|c| !c.iter().all(|x| x.is_finite())) {
            return Err(SurfaceError::NotFinite("control"));
        }
        let mut s = Self {
            degree_u,
            degree_v,
            knots_u: Vec::from_slice(knots_u).map_err(|_| SurfaceError::GridSize("knots_u"))?,
            knots_v: Vec::from_slice(knots_v).map_err(|_| SurfaceError::GridSize("knots_v"))?,
            n_u,
            n_v,
            control: Vec::from_slice(control).map_err(|_| SurfaceError::GridSize("control"))?,
            guess_origin: Vector2::zeros(),
            guess_scale: Vector2::new(1.0, 1.0),
        };
        s.set_guess();
        Ok(s)
    }

    /// The start guess maps the control points' xy box onto the domain
    /// (u along x, v along y, as the host fits them).
    fn set_guess(&mut self) {
        let (mut lo, mut hi) = (
            Vector2::new(f32::MAX, f32::MAX),
            Vector2::new(f32::MIN, f32::MIN),
        );
        for c in &self.control {
            lo = lo.inf(&c.xy());
            hi = hi.sup(&c.xy());
        }
        let (du, dv) = (self.domain_u(), self.domain_v());
        let span = hi - lo;
        let scale = |d: (f32, f32), s: f32| if s > 0.0 { (d.1 - d.0) / s } else { 0.0 };
        self.guess_origin = lo;
        self.guess_scale = Vector2::new(scale(du, span.x), scale(dv, span.y));
    }

    /// Degrees (u, v).
    pub fn degree(&self) -> (usize, usize) {
        (self.degree_u, self.degree_v)
    }

    /// Control grid size (n_u, n_v).
    pub fn grid(&self) -> (usize, usize) {
        (self.n_u, self.n_v)
    }

    /// Knots along u.
    pub fn knots_u(&self) -> &[f32] {
        &self.knots_u
    }

    /// Knots along v.
    pub fn knots_v(&self) -> &[f32] {
        &self.knots_v
    }

    /// Control points, i along u major.
    pub fn control(&self) -> &[Vector3<f32>] {
        &self.control
    }

    /// Parameter domain along u.
    pub fn domain_u(&self) -> (f32, f32) {
        domain(&self.knots_u, self.degree_u, self.n_u)
    }

    /// Parameter domain along v.
    pub fn domain_v(&self) -> (f32, f32) {
        domain(&self.knots_v, self.degree_v, self.n_v)
    }

    /// A starting guess of the parameters of the surface point over
    /// surface-frame (x, y): exact for surfaces fitted as height fields
    /// (control points' xy on a regular grid).
    pub fn guess(&self, xy: &Vector2<f32>) -> Vector2<f32> {
        let (du, dv) = (self.domain_u(), self.domain_v());
        let d = xy - self.guess_origin;
        let p = Vector2::new(
            du.0 + d.x * self.guess_scale.x,
            dv.0 + d.y * self.guess_scale.y,
        );
        self.clamp(p)
    }

    fn clamp(&self, p: Vector2<f32>) -> Vector2<f32> {
        let (du, dv) = (self.domain_u(), self.domain_v());
        Vector2::new(p.x.clamp(du.0, du.1), p.y.clamp(dv.0, dv.1))
    }

    /// S(u, v) and its first derivatives (parameters clamped to the domain).
    pub fn eval(&self, u: f32, v: f32) -> SurfacePoint {
        let (su, nu, dnu) = basis(&self.knots_u, self.degree_u, self.n_u, u);
        let (sv, nv, dnv) = basis(&self.knots_v, self.degree_v, self.n_v, v);
        let mut out = SurfacePoint {
            point: Vector3::zeros(),
            du: Vector3::zeros(),
            dv: Vector3::zeros(),
        };
        let i0 = su - self.degree_u;
        let j0 = sv - self.degree_v;
        for (a, (&b_u, &d_u)) in nu.iter().zip(&dnu).take(self.degree_u + 1).enumerate() {
            let row = (i0 + a) * self.n_v + j0;
            let Some(ctrl) = self.control.get(row..row + self.degree_v + 1) else {
                continue;
            };
            for (c, (&b_v, &d_v)) in ctrl.iter().zip(nv.iter().zip(&dnv)) {
                out.point += c * (b_u * b_v);
                out.du += c * (d_u * b_v);
                out.dv += c * (b_u * d_v);
            }
        }
        out
    }

    /// S(u, v).
    pub fn point(&self, u: f32, v: f32) -> Vector3<f32> {
        self.eval(u, v).point
    }

    /// Unit normal at (u, v), oriented to +z.
    pub fn normal(&self, u: f32, v: f32) -> Vector3<f32> {
        self.eval(u, v).normal()
    }

    /// The surface point closest to `p`, by at most [`NEWTON_STEPS`]
    /// Gauss–Newton steps from `start` (e.g. [`Self::guess`] of p's xy),
    /// kept inside the domain.
    pub fn closest(&self, p: &Vector3<f32>, start: Vector2<f32>) -> Closest {
        let mut uv = self.clamp(start);
        let mut s = self.eval(uv.x, uv.y);
        for _ in 0..NEWTON_STEPS {
            let r = s.point - p;
            let jtj = Matrix2::new(
                s.du.dot(&s.du),
                s.du.dot(&s.dv),
                s.du.dot(&s.dv),
                s.dv.dot(&s.dv),
            );
            let g = Vector2::new(s.du.dot(&r), s.dv.dot(&r));
            let Some(inv) = jtj.try_inverse() else { break };
            let step = inv * g;
            if !step.iter().all(|x| x.is_finite()) {
                break;
            }
            uv = self.clamp(uv - step);
            s = self.eval(uv.x, uv.y);
            if step.norm_squared() < 1e-14 {
                break;
            }
        }
        let n = s.normal();
        let offset = p - s.point;
        let dist = offset.norm();
        Closest {
            params: uv,
            point: s.point,
            distance: if offset.dot(&n) < 0.0 { -dist } else { dist },
        }
    }

    /// Where the ray `origin + t · dir` meets the surface: (t, params), by at
    /// most [`NEWTON_STEPS`] Newton steps on (t, u, v) from the ray's meeting
    /// with the plane z = `start_z`. `None` when it does not converge inside
    /// the domain.
    pub fn ray_hit(
        &self,
        origin: &Vector3<f32>,
        dir: &Vector3<f32>,
        start_z: f32,
    ) -> Option<(f32, Vector2<f32>)> {
        if libm::fabsf(dir.z) < 1e-6 {
            return None;
        }
        let mut t = (start_z - origin.z) / dir.z;
        let mut uv = self.guess(&(origin + dir * t).xy());
        for _ in 0..NEWTON_STEPS * 2 {
            let s = self.eval(uv.x, uv.y);
            let f = origin + dir * t - s.point;
            let j = Matrix3::from_columns(&[*dir, -s.du, -s.dv]);
            let step = j.try_inverse()? * f;
            if !step.iter().all(|x| x.is_finite()) {
                return None;
            }
            t -= step.x;
            uv = self.clamp(Vector2::new(uv.x - step.y, uv.y - step.z));
            if f.norm_squared() < 1e-6 && step.norm_squared() < 1e-10 {
                break;
            }
        }
        let s = self.eval(uv.x, uv.y);
        let miss = (origin + dir * t - s.point).norm();
        (miss < 0.05 && t > 0.0).then_some((t, uv))
    }
}

fn domain(knots: &[f32], degree: usize, n: usize) -> (f32, f32) {
    (
        knots.get(degree).copied().unwrap_or(0.0),
        knots.get(n).copied().unwrap_or(1.0),
    )
}

/// Knot span index s (degree ≤ s < n) holding `t`, with `t` clamped.
fn span(knots: &[f32], degree: usize, n: usize, t: f32) -> (usize, f32) {
    let (lo, hi) = domain(knots, degree, n);
    let t = t.clamp(lo, hi);
    let mut s = degree;
    while s + 1 < n && knots.get(s + 1).is_some_and(|&k| t >= k) {
        s += 1;
    }
    (s, t)
}

/// The span of `t` and the values and first derivatives of the `degree + 1`
/// basis functions non-zero there (P&T A2.2 and the derivative formula 2.9).
fn basis(knots: &[f32], degree: usize, n: usize, t: f32) -> (usize, [f32; ORDER], [f32; ORDER]) {
    let (s, t) = span(knots, degree, n, t);
    let k = |i: usize| knots.get(i).copied().unwrap_or(0.0);
    let mut values = [0.0f32; ORDER];
    let mut lower = [0.0f32; ORDER];
    values[0] = 1.0;
    for j in 1..=degree {
        lower = values;
        let mut saved = 0.0;
        for r in 0..j {
            let right = k(s + r + 1) - t;
            let left = t - k((s + r + 1).saturating_sub(j));
            let denom = right + left;
            let temp = if denom > 0.0 {
                lower.get(r).copied().unwrap_or(0.0) / denom
            } else {
                0.0
            };
            if let Some(v) = values.get_mut(r) {
                *v = saved + right * temp;
            }
            saved = left * temp;
        }
        if let Some(v) = values.get_mut(j) {
            *v = saved;
        }
    }
    // N'_{i,p} = p / (k_{i+p} − k_i) N_{i,p−1} − p / (k_{i+p+1} − k_{i+1}) N_{i+1,p−1},
    // with `lower[r]` = N_{s−p+1+r, p−1}.
    let mut derivs = [0.0f32; ORDER];
    let p = degree as f32;
    for (r, d) in derivs.iter_mut().enumerate().take(degree + 1) {
        let i = s + r - degree;
        let mut v = 0.0;
        if r >= 1 {
            let den = k(i + degree) - k(i);
            if den > 0.0 {
                v += p * lower.get(r - 1).copied().unwrap_or(0.0) / den;
            }
        }
        if r < degree {
            let den = k(i + degree + 1) - k(i + 1);
            if den > 0.0 {
                v -= p * lower.get(r).copied().unwrap_or(0.0) / den;
            }
        }
        *d = v;
    }
    (s, values, derivs)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;

    type Small = BSplineSurface<64, 12>;

    /// A bicubic patch over [0, 300] x [0, 200] mm with z = f(x, y) sampled
    /// on the control grid (so z is not f, but smooth).
    fn patch(f: impl Fn(f32, f32) -> f32) -> Small {
        let knots = [0.0, 0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 1.0];
        let mut ctrl: Vec<Vector3<f32>, 64> = Vec::new();
        // Greville abscissae of the knots: 0, 1/6, 1/2, 5/6, 1.
        let g = [0.0, 1.0 / 6.0, 0.5, 5.0 / 6.0, 1.0];
        for &a in &g {
            for &b in &g {
                let (x, y) = (300.0 * a, 200.0 * b);
                ctrl.push(Vector3::new(x, y, f(x, y))).unwrap();
            }
        }
        Small::new_checked((3, 3), &knots, &knots, (5, 5), &ctrl).unwrap()
    }

    #[test]
    fn a_plane_is_reproduced_exactly_with_its_normal() {
        let s = patch(|x, y| 10.0 + 0.1 * x - 0.05 * y);
        for &(u, v) in &[(0.0, 0.0), (0.3, 0.7), (1.0, 1.0), (0.5, 0.5)] {
            let e = s.eval(u, v);
            let (x, y) = (300.0 * u, 200.0 * v);
            assert!((e.point - Vector3::new(x, y, 10.0 + 0.1 * x - 0.05 * y)).norm() < 1e-3);
            let n = e.normal();
            let expect = Vector3::new(-0.1, 0.05, 1.0).normalize();
            assert!((n - expect).norm() < 1e-4, "{n:?}");
        }
        // Derivatives agree with finite differences on a curved patch.
        let c = patch(|x, y| 0.001 * x * x + 0.002 * x * y);
        let (u, v, h) = (0.37, 0.61, 1e-3);
        let e = c.eval(u, v);
        let fd = (c.point(u + h, v) - c.point(u - h, v)) / (2.0 * h);
        assert!((fd - e.du).norm() < 0.05 * e.du.norm(), "{fd:?} {:?}", e.du);
        let fd = (c.point(u, v + h) - c.point(u, v - h)) / (2.0 * h);
        assert!((fd - e.dv).norm() < 0.05 * e.dv.norm());
    }

    #[test]
    fn closest_point_and_ray_hit_agree_with_the_geometry() {
        let s = patch(|x, y| 5.0 + 0.0004 * (x - 150.0) * (x - 150.0) + 0.0002 * y * y);
        let foot = s.eval(0.4, 0.55);
        let n = foot.normal();
        let q = foot.point + n * 12.0;
        let c = s.closest(&q, s.guess(&q.xy()));
        assert!((c.distance - 12.0).abs() < 0.01, "{c:?}");
        assert!((c.point - foot.point).norm() < 0.05);
        let below = s.closest(&(foot.point - n * 4.0), s.guess(&q.xy()));
        assert!((below.distance + 4.0).abs() < 0.01, "{below:?}");
        // A ray from a camera 1 m up through the foot point.
        let origin = Vector3::new(100.0, 50.0, 1000.0);
        let dir = (foot.point - origin).normalize();
        let (t, uv) = s.ray_hit(&origin, &dir, 0.0).unwrap();
        assert!((origin + dir * t - foot.point).norm() < 0.05, "{t} {uv:?}");
    }

    #[test]
    fn bad_surfaces_are_refused_naming_the_field() {
        let knots = [0.0, 0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 1.0];
        let ctrl = [Vector3::new(0.0, 0.0, 0.0); 25];
        let ok = Small::new_checked((3, 3), &knots, &knots, (5, 5), &ctrl);
        assert!(ok.is_ok());
        let mut nan = ctrl;
        nan[7].z = f32::NAN;
        assert_eq!(
            Small::new_checked((3, 3), &knots, &knots, (5, 5), &nan),
            Err(SurfaceError::NotFinite("control"))
        );
        let back = [0.0, 0.0, 0.0, 0.0, 0.5, 0.4, 1.0, 1.0, 1.0];
        assert_eq!(
            Small::new_checked((3, 3), &knots, &back, (5, 5), &ctrl),
            Err(SurfaceError::KnotsNotIncreasing("knots_v"))
        );
        let mut nan_knot = knots;
        nan_knot[4] = f32::NAN;
        assert_eq!(
            Small::new_checked((3, 3), &nan_knot, &knots, (5, 5), &ctrl),
            Err(SurfaceError::NotFinite("knots_u"))
        );
        let big = [Vector3::new(0.0, 0.0, 0.0); 81];
        let k9 = [
            0.0, 0.0, 0.0, 0.0, 0.2, 0.4, 0.6, 0.8, 0.9, 1.0, 1.0, 1.0, 1.0,
        ];
        assert_eq!(
            Small::new_checked((3, 3), &k9, &k9, (9, 9), &big),
            Err(SurfaceError::GridSize("grid"))
        );
        assert_eq!(
            Small::new_checked((3, 3), &knots[..8], &knots, (5, 5), &ctrl),
            Err(SurfaceError::KnotCount("knots_u"))
        );
        assert_eq!(
            Small::new_checked((4, 3), &knots, &knots, (5, 5), &ctrl),
            Err(SurfaceError::Degree("degree_u"))
        );
    }
}
