//! The room around the surface: a floor and walls past the table's edges,
//! the table top's side faces, and objects lying on the surface (a box, a
//! mug, a cable).
//!
//! Everything here is static: it is rendered once per rig into the renderer's
//! hand-free layer, so it costs nothing per frame. [`Room::default`] is an
//! empty room (nothing beyond the surface and the rig's background plane),
//! which is what every preset rig has: their frames do not change.

use crate::geom::RoundCone;
use crate::math::V3;
use crate::relief::{Relief, SurfaceExtent};

/// An object lying on the surface.
#[derive(Debug, Clone, PartialEq)]
pub enum Object {
    /// A box standing on the surface, turned `yaw_deg` about the vertical.
    Box {
        /// Surface point (x, y) under its centre, mm.
        centre: [f32; 2],
        /// Half length (along its yaw), half width, height, mm.
        size: [f32; 3],
        /// Rotation about world +z, degrees.
        yaw_deg: f32,
    },
    /// A mug: an upright closed cylinder.
    Mug {
        /// Surface point (x, y) under its axis, mm.
        centre: [f32; 2],
        /// Radius, mm.
        radius_mm: f32,
        /// Height, mm.
        height_mm: f32,
    },
    /// A cable lying on the surface: round segments through these points.
    Cable {
        /// Surface points (x, y) along the cable, mm.
        points: Vec<[f32; 2]>,
        /// Radius, mm.
        radius_mm: f32,
    },
}

/// What surrounds the surface.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Room {
    /// Planes bounding the room, `[nx, ny, nz, d]` with the unit normal
    /// pointing into the room and n·p + d = 0 on the plane (the floor is
    /// `[0, 0, 1, -floor_z]`). The room is the convex region they bound; a
    /// ray from the camera sees the first one it leaves through.
    pub planes: Vec<[f32; 4]>,
    /// Thickness of the table top: its side faces reach this far below the
    /// surface's edge, mm (0: no side faces).
    pub table_thickness_mm: f32,
    /// Objects on the surface.
    pub objects: Vec<Object>,
}

/// A piece of the room prepared for ray casting.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Piece {
    Box {
        c: V3,
        ax: V3,
        ay: V3,
        half: [f64; 3],
        bound: f64,
    },
    Cylinder {
        c: V3,
        r: f64,
        h: f64,
        bound: f64,
    },
    Capsule(RoundCone),
}

/// The room prepared for one rig.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct PreparedRoom {
    planes: Vec<(V3, f64)>,
    thickness: f64,
    surface: [f64; 4],
    relief: Relief,
    pieces: Vec<Piece>,
}

impl Room {
    /// Whether there is nothing in it.
    pub fn is_empty(&self) -> bool {
        self.planes.is_empty() && self.table_thickness_mm <= 0.0 && self.objects.is_empty()
    }

    /// The floor's height (world z, mm), if it has one.
    pub fn floor_z_mm(&self) -> Option<f32> {
        self.planes
            .iter()
            .find(|p| p[2] > 0.99)
            .map(|p| -p[3] / p[2])
    }

    pub(crate) fn prepare(&self, surface: &SurfaceExtent, relief: Relief) -> PreparedRoom {
        let planes = self
            .planes
            .iter()
            .map(|p| {
                let n = V3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
                let l = n.len().max(1e-12);
                (n * (1.0 / l), f64::from(p[3]) / l)
            })
            .collect();
        let ground = |x: f32, y: f32| f64::from(relief.height(x, y));
        let mut pieces = Vec::new();
        for o in &self.objects {
            match o {
                Object::Box {
                    centre,
                    size,
                    yaw_deg,
                } => {
                    let (s, c) = f64::from(*yaw_deg).to_radians().sin_cos();
                    let half = [
                        f64::from(size[0]),
                        f64::from(size[1]),
                        0.5 * f64::from(size[2]),
                    ];
                    // Sunk into the relief by its lowest corner's depth below the centre.
                    let z0 = ground(centre[0], centre[1]);
                    pieces.push(Piece::Box {
                        c: V3::new(f64::from(centre[0]), f64::from(centre[1]), z0 + half[2]),
                        ax: V3::new(c, s, 0.0),
                        ay: V3::new(-s, c, 0.0),
                        half,
                        bound: (half[0] * half[0] + half[1] * half[1] + half[2] * half[2]).sqrt(),
                    });
                }
                Object::Mug {
                    centre,
                    radius_mm,
                    height_mm,
                } => {
                    let (r, h) = (f64::from(*radius_mm), f64::from(*height_mm));
                    pieces.push(Piece::Cylinder {
                        c: V3::new(
                            f64::from(centre[0]),
                            f64::from(centre[1]),
                            ground(centre[0], centre[1]),
                        ),
                        r,
                        h,
                        bound: r.hypot(h),
                    });
                }
                Object::Cable { points, radius_mm } => {
                    let r = f64::from(*radius_mm);
                    let at = |p: &[f32; 2]| {
                        V3::new(f64::from(p[0]), f64::from(p[1]), ground(p[0], p[1]) + r)
                    };
                    for w in points.windows(2) {
                        pieces.push(Piece::Capsule(RoundCone::new(at(&w[0]), r, at(&w[1]), r)));
                    }
                }
            }
        }
        PreparedRoom {
            planes,
            thickness: f64::from(self.table_thickness_mm.max(0.0)),
            surface: [
                f64::from(surface.x_min),
                f64::from(surface.x_max),
                f64::from(surface.y_min),
                f64::from(surface.y_max),
            ],
            relief,
            pieces,
        }
    }
}

impl PreparedRoom {
    pub(crate) fn is_empty(&self) -> bool {
        self.planes.is_empty() && self.thickness <= 0.0 && self.pieces.is_empty()
    }

    /// The first thing of the room along `o + t d` (`d` of any length):
    /// (t, cos² of the incidence angle).
    pub(crate) fn hit(&self, o: V3, d: V3) -> Option<(f64, f32)> {
        let len = d.len();
        if len <= 0.0 {
            return None;
        }
        let u = d * (1.0 / len);
        // Distances along the unit ray.
        let mut best: Option<(f64, f64)> = None;
        let mut take = |t: f64, cos: f64| {
            if t > 1e-6 && best.is_none_or(|(b, _)| t < b) {
                best = Some((t, cos));
            }
        };
        for &(n, dd) in &self.planes {
            let dn = n.dot(u);
            if dn < -1e-12 {
                let t = -(n.dot(o) + dd) / dn;
                take(t, dn);
            }
        }
        if self.thickness > 0.0 {
            let [x0, x1, y0, y1] = self.surface;
            // Side faces x = x0 (seen from -x), x = x1 (from +x), y = y0, y = y1.
            let sides = [
                (0usize, x0, -1.0f64),
                (0, x1, 1.0),
                (1, y0, -1.0),
                (1, y1, 1.0),
            ];
            for (axis, at, side) in sides {
                let (oc, dc) = if axis == 0 { (o.x, u.x) } else { (o.y, u.y) };
                // The camera on the outer side, the ray going inwards.
                if (oc - at) * side <= 0.0 || dc * side >= 0.0 {
                    continue;
                }
                let t = (at - oc) / dc;
                let p = o + u * t;
                let (along, lo, hi) = if axis == 0 {
                    (p.y, y0, y1)
                } else {
                    (p.x, x0, x1)
                };
                if along < lo || along > hi {
                    continue;
                }
                let top = f64::from(self.relief.height(p.x as f32, p.y as f32));
                if p.z <= top && p.z >= top - self.thickness {
                    take(t, dc);
                }
            }
        }
        for piece in &self.pieces {
            if let Some((t, cos)) = piece.hit(o, u) {
                take(t, cos);
            }
        }
        best.map(|(t, cos)| (t / len, (cos * cos) as f32))
    }
}

/// Whether the unit ray `o + t u` passes within `r` of `c`.
fn near(o: V3, u: V3, c: V3, r: f64) -> bool {
    let q = c - o;
    let t = q.dot(u);
    let d2 = q.dot(q) - t * t;
    d2 <= r * r && t > -r
}

impl Piece {
    /// (distance along the unit ray, cos of the incidence angle).
    fn hit(&self, o: V3, u: V3) -> Option<(f64, f64)> {
        match self {
            Self::Box {
                c,
                ax,
                ay,
                half,
                bound,
            } => {
                if !near(o, u, *c, *bound) {
                    return None;
                }
                let q = o - *c;
                let axes = [*ax, *ay, V3::Z];
                let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
                let mut normal = V3::Z;
                for (a, h) in axes.iter().zip(half) {
                    let (oq, du) = (q.dot(*a), u.dot(*a));
                    if du.abs() < 1e-12 {
                        if oq.abs() > *h {
                            return None;
                        }
                        continue;
                    }
                    let (mut ta, mut tb) = ((-h - oq) / du, (h - oq) / du);
                    let mut n = -*a;
                    if ta > tb {
                        core::mem::swap(&mut ta, &mut tb);
                        n = *a;
                    }
                    if ta > t0 {
                        t0 = ta;
                        normal = n;
                    }
                    t1 = t1.min(tb);
                }
                (t0 <= t1 && t0 > 0.0).then(|| (t0, normal.dot(u)))
            }
            Self::Cylinder { c, r, h, bound } => {
                let mid = *c + V3::Z * (0.5 * h);
                if !near(o, u, mid, *bound) {
                    return None;
                }
                let mut best: Option<(f64, f64)> = None;
                // Side.
                let (qx, qy) = (o.x - c.x, o.y - c.y);
                let a = u.x * u.x + u.y * u.y;
                if a > 1e-12 {
                    let b = qx * u.x + qy * u.y;
                    let cc = qx * qx + qy * qy - r * r;
                    let disc = b * b - a * cc;
                    if disc >= 0.0 {
                        let t = (-b - disc.sqrt()) / a;
                        let z = o.z + u.z * t;
                        if t > 0.0 && z >= c.z && z <= c.z + h {
                            let n = V3::new(qx + u.x * t, qy + u.y * t, 0.0).unit();
                            best = Some((t, n.dot(u)));
                        }
                    }
                }
                // Top.
                if u.z < -1e-12 {
                    let t = (c.z + h - o.z) / u.z;
                    let (x, y) = (o.x + u.x * t - c.x, o.y + u.y * t - c.y);
                    if t > 0.0 && x * x + y * y <= r * r && best.is_none_or(|(b, _)| t < b) {
                        best = Some((t, u.z));
                    }
                }
                best
            }
            Self::Capsule(rc) => {
                let t = rc.hit(o, u, 0.0)?;
                let n = rc.normal(o + u * t);
                Some((t, n.dot(u)))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ray_leaves_the_room_through_the_floor_and_meets_objects_on_the_table() {
        let room = Room {
            planes: vec![[0.0, 0.0, 1.0, 750.0], [0.0, -1.0, 0.0, 2000.0]],
            table_thickness_mm: 30.0,
            objects: vec![
                Object::Box {
                    centre: [0.0, 0.0],
                    size: [50.0, 40.0, 60.0],
                    yaw_deg: 20.0,
                },
                Object::Mug {
                    centre: [200.0, 0.0],
                    radius_mm: 40.0,
                    height_mm: 95.0,
                },
            ],
        };
        let ext = SurfaceExtent {
            x_min: -400.0,
            x_max: 400.0,
            y_min: -300.0,
            y_max: 300.0,
        };
        let p = room.prepare(&ext, Relief::Flat);
        let o = V3::new(0.0, 0.0, 1000.0);
        // Straight down onto the box top (60 mm high).
        let (t, c2) = p.hit(o, V3::new(0.0, 0.0, -2.0)).unwrap_or((0.0, 0.0));
        assert!((t * 2.0 - 940.0).abs() < 1e-6 && (c2 - 1.0).abs() < 1e-6);
        // Onto the mug's top.
        let (t, _) = p.hit(o, V3::new(0.2, 0.0, -1.0)).unwrap_or((0.0, 0.0));
        assert!((o.z - t * 1.0 - 95.0).abs() < 1e-6, "{t}");
        // Past the table's edge: the floor.
        let d = V3::new(0.6, 0.0, -1.0);
        let (t, _) = p.hit(o, d).unwrap_or((0.0, 0.0));
        assert!((o.z + d.z * t + 750.0).abs() < 1e-6);
        // Far along +y: the wall.
        let d = V3::new(0.0, 1.0, -0.2);
        let (t, _) = p.hit(o, d).unwrap_or((0.0, 0.0));
        assert!((t - 2000.0).abs() < 1e-6);
        // A camera outside the table looking at its side face.
        let o = V3::new(0.0, -800.0, 0.0);
        let (t, _) = p.hit(o, V3::new(0.0, 1.0, -0.02)).unwrap_or((0.0, 0.0));
        assert!((t - 500.0).abs() < 1e-6, "{t}");
    }
}
