//! The surface itself: its extent on the world plane ([`SurfaceExtent`]) and
//! its shape over it ([`Relief`], a height field z = h(x, y), mm).
//!
//! The renderer meets a relief by marching each ray between the planes of
//! its lowest and highest points, then bisecting. Hands are built over z = 0
//! and draped onto the relief: each extended finger
//! moves so its tip sphere sits its height above the surface along the
//! surface normal, the rest of the hand moves with their mean.

use crate::geom::{Ellipsoid, Solid};
use crate::hand::Hand;
use crate::math::V3;

/// The physical extent of the flat surface (table top or wall): a rectangle
/// in the world frame, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceExtent {
    /// Smallest x of the surface, mm.
    pub x_min: f32,
    /// Largest x of the surface, mm.
    pub x_max: f32,
    /// Smallest y of the surface, mm.
    pub y_min: f32,
    /// Largest y (the far edge of the table), mm.
    pub y_max: f32,
}

impl SurfaceExtent {
    /// Whether (x, y) lies on the surface.
    pub fn contains(&self, x: f32, y: f32) -> bool {
        x >= self.x_min && x <= self.x_max && y >= self.y_min && y <= self.y_max
    }
}

/// The shape of the surface over the world plane z = 0, mm.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Relief {
    /// The plane z = 0.
    #[default]
    Flat,
    /// A convex cylindrical panel, axis along y through x = `centre_x`:
    /// z = √(R² − (x − c)²) − R.
    Cylinder {
        /// Radius R.
        radius_mm: f32,
        /// x of the axis.
        centre_x: f32,
    },
    /// A concave spherical bowl, lowest at `centre`: z = R − √(R² − r²).
    Bowl {
        /// Radius R of the sphere.
        radius_mm: f32,
        /// (x, y) of the lowest point.
        centre: [f32; 2],
    },
    /// A convex spherical dome, highest at `centre`: z = √(R² − r²) − R.
    Dome {
        /// Radius R of the sphere.
        radius_mm: f32,
        /// (x, y) of the top.
        centre: [f32; 2],
    },
    /// Rounded bricks in running bond: z = A sin²(π fx) sin²(π fy) over each
    /// brick (fx, fy its fractional coordinates), every other row shifted by
    /// half a brick.
    Bricks {
        /// Height A of a brick's crown above the joints.
        amplitude_mm: f32,
        /// Brick length (x) and height (y).
        size_mm: [f32; 2],
    },
}

/// The spheres and cylinder are clamped to this fraction of their radius
/// (beyond it the surface continues level).
const MAX_FRACTION: f64 = 0.9;
/// Largest height change between two samples of the ray march, mm.
const MARCH_STEP_MM: f64 = 2.0;

impl Relief {
    /// Whether this is the plane z = 0.
    pub fn is_flat(&self) -> bool {
        matches!(self, Self::Flat)
    }

    /// Height h(x, y), mm.
    pub fn height(&self, x: f32, y: f32) -> f32 {
        self.height64(f64::from(x), f64::from(y)) as f32
    }

    /// Height h(x, y) in f64, mm.
    pub(crate) fn height64(&self, x: f64, y: f64) -> f64 {
        let cap = |r: f64, rr: f64| {
            let r = r.min(MAX_FRACTION * rr);
            rr - (rr * rr - r * r).sqrt()
        };
        match *self {
            Self::Flat => 0.0,
            Self::Cylinder {
                radius_mm,
                centre_x,
            } => -cap((x - f64::from(centre_x)).abs(), f64::from(radius_mm)),
            Self::Bowl { radius_mm, centre } => cap(
                (x - f64::from(centre[0])).hypot(y - f64::from(centre[1])),
                f64::from(radius_mm),
            ),
            Self::Dome { radius_mm, centre } => -cap(
                (x - f64::from(centre[0])).hypot(y - f64::from(centre[1])),
                f64::from(radius_mm),
            ),
            Self::Bricks {
                amplitude_mm,
                size_mm,
            } => {
                let (bw, bh) = (f64::from(size_mm[0]), f64::from(size_mm[1]));
                let row = (y / bh).floor();
                let shift = if row.rem_euclid(2.0) > 0.5 {
                    0.5 * bw
                } else {
                    0.0
                };
                let fx = (x + shift) / bw;
                let fy = y / bh;
                let s = (std::f64::consts::PI * fx).sin() * (std::f64::consts::PI * fy).sin();
                f64::from(amplitude_mm) * s * s
            }
        }
    }

    /// Unit normal (+z side) at (x, y), by central differences.
    pub(crate) fn normal(&self, x: f64, y: f64) -> V3 {
        if self.is_flat() {
            return V3::Z;
        }
        let e = 0.05;
        let hx = (self.height64(x + e, y) - self.height64(x - e, y)) / (2.0 * e);
        let hy = (self.height64(x, y + e) - self.height64(x, y - e)) / (2.0 * e);
        V3::new(-hx, -hy, 1.0).unit()
    }

    /// Lowest and highest heights (over one period for the bricks).
    fn range(&self) -> (f64, f64) {
        let cap = |rr: f32| {
            let rr = f64::from(rr);
            rr - (rr * rr - (MAX_FRACTION * rr).powi(2)).sqrt()
        };
        match *self {
            Self::Flat => (-0.5, 0.5),
            Self::Cylinder { radius_mm, .. } | Self::Dome { radius_mm, .. } => {
                (-cap(radius_mm) - 0.5, 0.5)
            }
            Self::Bowl { radius_mm, .. } => (-0.5, cap(radius_mm) + 0.5),
            Self::Bricks { amplitude_mm, .. } => (-0.5, f64::from(amplitude_mm) + 0.5),
        }
    }

    /// Where the ray `o + t d` (d of any length) first meets the relief:
    /// (t, unit normal there).
    pub(crate) fn hit(&self, o: V3, d: V3) -> Option<(f64, V3)> {
        if d.z >= -1e-12 {
            return None;
        }
        let (lo, hi) = self.range();
        let t0 = ((hi - o.z) / d.z).max(0.0);
        let t1 = (lo - o.z) / d.z;
        if t1 <= t0 {
            return None;
        }
        let f = |t: f64| {
            let p = o + d * t;
            p.z - self.height64(p.x, p.y)
        };
        let steps = (((hi - lo) / MARCH_STEP_MM).ceil() as usize).clamp(8, 200);
        let dt = (t1 - t0) / steps as f64;
        let (mut a, mut fa) = (t0, f(t0));
        if fa <= 0.0 {
            return None;
        }
        for k in 1..=steps {
            let b = t0 + dt * k as f64;
            let fb = f(b);
            if fb <= 0.0 {
                let (mut lo_t, mut hi_t) = (a, b);
                for _ in 0..40 {
                    let mid = 0.5 * (lo_t + hi_t);
                    if f(mid) > 0.0 {
                        lo_t = mid;
                    } else {
                        hi_t = mid;
                    }
                }
                let t = 0.5 * (lo_t + hi_t);
                let p = o + d * t;
                return Some((t, self.normal(p.x, p.y)));
            }
            a = b;
            fa = fb;
        }
        let _ = fa;
        None
    }

    /// The solids of `hand` draped onto the relief.
    pub(crate) fn drape(&self, hand: &Hand) -> Vec<Solid> {
        let solids = hand.solids();
        if self.is_flat() {
            return solids;
        }
        let r = f64::from(hand.shape.tip_radius_mm);
        let offsets: Vec<V3> = hand
            .fingers
            .iter()
            .map(|f| {
                let (x, y) = (f64::from(f.contact_mm[0]), f64::from(f.contact_mm[1]));
                let lift = f64::from(f.height_mm) + r;
                V3::new(0.0, 0.0, self.height64(x, y)) + (self.normal(x, y) - V3::Z) * lift
            })
            .collect();
        let n = offsets.len().max(1) as f64;
        let mean = offsets.iter().fold(V3::ZERO, |a, &b| a + b) * (1.0 / n);
        solids
            .into_iter()
            .enumerate()
            .map(|(k, s)| {
                let dv = offsets.get(k).copied().unwrap_or(mean);
                match s {
                    Solid::Cone(c) => Solid::Cone(c.shifted(dv)),
                    Solid::Ellipsoid(e) => Solid::Ellipsoid(Ellipsoid { c: e.c + dv, ..e }),
                }
            })
            .collect()
    }
}
