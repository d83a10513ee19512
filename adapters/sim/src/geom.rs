//! Exact ray intersections with the solids a hand is made of: round cones
//! (the convex hull of two spheres; a capsule when both radii are equal) and
//! ellipsoids. Rays are `o + t d` with `d` a unit vector; `t` is a distance.

use crate::math::V3;

/// The convex hull of a sphere at `a` (radius `ra`) and one at `b` (radius `rb`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RoundCone {
    pub a: V3,
    pub b: V3,
    pub ra: f64,
    pub rb: f64,
    /// Unit axis a → b.
    w: V3,
    /// |b - a|.
    l: f64,
    /// sin and cos of the half-angle of the tangent cone: sin β = (ra - rb) / l.
    sb: f64,
    cb: f64,
    /// False when one sphere contains the other: the solid is then that sphere.
    has_body: bool,
}

impl RoundCone {
    pub fn new(a: V3, ra: f64, b: V3, rb: f64) -> Self {
        let ab = b - a;
        let l = ab.len();
        let has_body = l > 1e-9 && (ra - rb).abs() < l;
        let (w, sb, cb) = if has_body {
            let sb = (ra - rb) / l;
            (ab * (1.0 / l), sb, (1.0 - sb * sb).sqrt())
        } else {
            (V3::Z, 0.0, 1.0)
        };
        Self {
            a,
            b,
            ra,
            rb,
            w,
            l,
            sb,
            cb,
            has_body,
        }
    }

    /// Distance to the first entry of the ray into the solid beyond `tmin`.
    #[inline]
    pub fn hit(&self, o: V3, d: V3, tmin: f64) -> Option<f64> {
        let mut best = f64::INFINITY;
        if let Some(t) = sphere_hit(o, d, self.a, self.ra, tmin) {
            best = t;
        }
        if let Some(t) = sphere_hit(o, d, self.b, self.rb, tmin) {
            best = best.min(t);
        }
        if self.has_body {
            // Points of the tangent cone satisfy q cos β = ra - s sin β, with s the
            // axial and q the radial coordinate about a; squared, a quadratic in t.
            let oa = o - self.a;
            let m1 = oa.dot(self.w);
            let m2 = d.dot(self.w);
            let m3 = d.dot(oa);
            let m5 = oa.dot(oa);
            let c2 = self.cb * self.cb;
            let k = self.ra - self.sb * m1;
            let qa = c2 - m2 * m2;
            let qb = c2 * (m3 - m1 * m2) + k * self.sb * m2;
            let qc = c2 * (m5 - m1 * m1) - k * k;
            let disc = qb * qb - qa * qc;
            if disc >= 0.0 && qa.abs() > 1e-12 {
                let sq = disc.sqrt();
                let t1 = (-qb - sq) / qa;
                let t2 = (-qb + sq) / qa;
                for t in [t1, t2] {
                    if t > tmin && t < best && self.on_body(oa + d * t) {
                        best = t;
                    }
                }
            }
        }
        best.is_finite().then_some(best)
    }

    /// Whether `pa` (relative to `a`), a point of the double cone, lies on the
    /// right nappe and between the two tangent circles.
    #[inline]
    fn on_body(&self, pa: V3) -> bool {
        let s = pa.dot(self.w);
        let q = (pa.dot(pa) - s * s).max(0.0).sqrt();
        if self.ra - self.sb * s < 0.0 {
            return false;
        }
        let tau = s * self.cb - q * self.sb;
        (0.0..=self.l * self.cb).contains(&tau)
    }

    /// Outward unit normal at a surface point.
    pub fn normal(&self, p: V3) -> V3 {
        let pa = p - self.a;
        if !self.has_body {
            return if self.ra >= self.rb {
                pa.unit()
            } else {
                (p - self.b).unit()
            };
        }
        let s = pa.dot(self.w);
        let radial = pa - self.w * s;
        let q = radial.len();
        let tau = s * self.cb - q * self.sb;
        if tau < 0.0 {
            pa.unit()
        } else if tau > self.l * self.cb {
            (p - self.b).unit()
        } else if q > 1e-12 {
            (self.w * self.sb + radial * (self.cb / q)).unit()
        } else {
            pa.unit()
        }
    }

    /// Axis-aligned bounding box (min, max).
    pub fn aabb(&self) -> (V3, V3) {
        let lo = |c: f64, r: f64, c2: f64, r2: f64| (c - r).min(c2 - r2);
        let hi = |c: f64, r: f64, c2: f64, r2: f64| (c + r).max(c2 + r2);
        let (a, b, ra, rb) = (self.a, self.b, self.ra, self.rb);
        (
            V3::new(
                lo(a.x, ra, b.x, rb),
                lo(a.y, ra, b.y, rb),
                lo(a.z, ra, b.z, rb),
            ),
            V3::new(
                hi(a.x, ra, b.x, rb),
                hi(a.y, ra, b.y, rb),
                hi(a.z, ra, b.z, rb),
            ),
        )
    }

    /// Lowest z of the solid.
    pub fn lowest_z(&self) -> f64 {
        (self.a.z - self.ra).min(self.b.z - self.rb)
    }

    /// Moves the solid by `dv`.
    pub fn shifted(&self, dv: V3) -> Self {
        Self::new(self.a + dv, self.ra, self.b + dv, self.rb)
    }
}

/// First root beyond `tmin` of a ray and a sphere.
#[inline]
pub(crate) fn sphere_hit(o: V3, d: V3, c: V3, r: f64, tmin: f64) -> Option<f64> {
    let oc = o - c;
    let b = oc.dot(d);
    let h = b * b - (oc.dot(oc) - r * r);
    if h < 0.0 {
        return None;
    }
    let sq = h.sqrt();
    let t1 = -b - sq;
    if t1 > tmin {
        return Some(t1);
    }
    let t2 = -b + sq;
    (t2 > tmin).then_some(t2)
}

/// An ellipsoid: centre, orthonormal axes and semi-axis lengths.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Ellipsoid {
    pub c: V3,
    pub e: [V3; 3],
    pub r: [f64; 3],
}

impl Ellipsoid {
    #[inline]
    fn local(&self, v: V3) -> V3 {
        V3::new(
            v.dot(self.e[0]) / self.r[0],
            v.dot(self.e[1]) / self.r[1],
            v.dot(self.e[2]) / self.r[2],
        )
    }

    /// Distance to the first entry of the ray into the solid beyond `tmin`.
    #[inline]
    pub fn hit(&self, o: V3, d: V3, tmin: f64) -> Option<f64> {
        let lo = self.local(o - self.c);
        let ld = self.local(d);
        let a = ld.dot(ld);
        let b = lo.dot(ld);
        let c = lo.dot(lo) - 1.0;
        let h = b * b - a * c;
        if h < 0.0 || a <= 0.0 {
            return None;
        }
        let sq = h.sqrt();
        let t1 = (-b - sq) / a;
        if t1 > tmin {
            return Some(t1);
        }
        let t2 = (-b + sq) / a;
        (t2 > tmin).then_some(t2)
    }

    /// Outward unit normal at a surface point.
    pub fn normal(&self, p: V3) -> V3 {
        let l = self.local(p - self.c);
        (self.e[0] * (l.x / self.r[0])
            + self.e[1] * (l.y / self.r[1])
            + self.e[2] * (l.z / self.r[2]))
            .unit()
    }

    pub fn aabb(&self) -> (V3, V3) {
        let half = |k: fn(V3) -> f64| {
            let s: f64 = (0..3).map(|i| (self.r[i] * k(self.e[i])).powi(2)).sum();
            s.sqrt()
        };
        let h = V3::new(half(|v| v.x), half(|v| v.y), half(|v| v.z));
        (self.c - h, self.c + h)
    }

    /// Lowest z of the solid.
    #[cfg(test)]
    pub fn lowest_z(&self) -> f64 {
        self.aabb().0.z
    }
}

/// One solid of a hand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Solid {
    Cone(RoundCone),
    Ellipsoid(Ellipsoid),
}

impl Solid {
    #[inline]
    pub fn hit(&self, o: V3, d: V3, tmin: f64) -> Option<f64> {
        match self {
            Self::Cone(c) => c.hit(o, d, tmin),
            Self::Ellipsoid(e) => e.hit(o, d, tmin),
        }
    }

    pub fn normal(&self, p: V3) -> V3 {
        match self {
            Self::Cone(c) => c.normal(p),
            Self::Ellipsoid(e) => e.normal(p),
        }
    }

    pub fn aabb(&self) -> (V3, V3) {
        match self {
            Self::Cone(c) => c.aabb(),
            Self::Ellipsoid(e) => e.aabb(),
        }
    }

    #[cfg(test)]
    pub fn lowest_z(&self) -> f64 {
        match self {
            Self::Cone(c) => c.lowest_z(),
            Self::Ellipsoid(e) => e.lowest_z(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capsule_side_hit_is_exact() {
        let c = RoundCone::new(V3::new(0.0, 0.0, 0.0), 5.0, V3::new(0.0, 0.0, 50.0), 5.0);
        let t = c.hit(V3::new(-100.0, 0.0, 25.0), V3::new(1.0, 0.0, 0.0), 0.0);
        assert!(t.is_some_and(|t| (t - 95.0).abs() < 1e-9), "{t:?}");
        // Cap from below.
        let t = c.hit(V3::new(0.0, 0.0, -100.0), V3::Z, 0.0);
        assert!(t.is_some_and(|t| (t - 95.0).abs() < 1e-9), "{t:?}");
        assert!(c
            .hit(V3::new(-100.0, 5.01, 25.0), V3::new(1.0, 0.0, 0.0), 0.0)
            .is_none());
    }

    #[test]
    fn round_cone_matches_its_distance_function() {
        // The hull of two spheres is the sweep of a sphere whose radius varies
        // linearly along the segment; its distance is a 1-D minimisation.
        let c = RoundCone::new(
            V3::new(3.0, -2.0, 8.0),
            7.5,
            V3::new(-20.0, 60.0, 50.0),
            9.5,
        );
        let sdf = |p: V3| {
            let ab = c.b - c.a;
            (0..=1000)
                .map(|i| {
                    let s = f64::from(i) / 1000.0;
                    (p - (c.a + ab * s)).len() - (c.ra + (c.rb - c.ra) * s)
                })
                .fold(f64::INFINITY, f64::min)
        };
        let mut hits = 0;
        for k in 0..80 {
            let ang = f64::from(k) * 0.37;
            let o = V3::new(
                200.0 * ang.cos(),
                200.0 * ang.sin(),
                30.0 + 40.0 * (ang * 1.7).sin(),
            );
            let target = V3::new(
                -8.0 + 20.0 * (ang * 2.3).sin(),
                30.0 + 25.0 * (ang * 0.9).cos(),
                30.0,
            );
            let d = (target - o).unit();
            let end = c.hit(o, d, 0.0);
            if let Some(t) = end {
                assert!(
                    sdf(o + d * t).abs() < 1e-3,
                    "ray {k}: hit point off the surface"
                );
                let n = c.normal(o + d * t);
                assert!(n.dot(d) <= 1e-9, "ray {k}: entry normal faces away");
                hits += 1;
            }
            let stop = end.unwrap_or(400.0);
            let mut t = 0.0;
            while t < stop - 0.01 {
                assert!(
                    sdf(o + d * t) > -1e-3,
                    "ray {k}: inside at {t} before the entry {end:?}"
                );
                t += 0.5;
            }
        }
        assert!(hits > 20, "only {hits} rays hit");
    }

    #[test]
    fn narrowing_round_cone_from_its_small_end() {
        // A finger: small tip sphere, larger base sphere; seen end-on from below the tip.
        let c = RoundCone::new(V3::new(0.0, 0.0, 7.5), 7.5, V3::new(0.0, 60.0, 60.0), 9.5);
        let t = c.hit(V3::new(0.0, 0.0, -50.0), V3::Z, 0.0);
        assert!(t.is_some_and(|t| (t - 50.0).abs() < 1e-9), "{t:?}");
        assert!((c.lowest_z() - 0.0).abs() < 1e-12);
    }

    #[test]
    fn ellipsoid_hit_and_normal() {
        let e = Ellipsoid {
            c: V3::new(0.0, 0.0, 0.0),
            e: [V3::new(1.0, 0.0, 0.0), V3::new(0.0, 1.0, 0.0), V3::Z],
            r: [10.0, 20.0, 5.0],
        };
        let t = e.hit(V3::new(0.0, -100.0, 0.0), V3::new(0.0, 1.0, 0.0), 0.0);
        assert!(t.is_some_and(|t| (t - 80.0).abs() < 1e-9));
        let n = e.normal(V3::new(0.0, 0.0, 5.0));
        assert!((n.z - 1.0).abs() < 1e-9);
        let (lo, hi) = e.aabb();
        assert!(
            (lo.x + 10.0).abs() < 1e-9 && (hi.y - 20.0).abs() < 1e-9 && (hi.z - 5.0).abs() < 1e-9
        );
        assert!((e.lowest_z() + 5.0).abs() < 1e-9);
    }
}
