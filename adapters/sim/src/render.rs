//! The ray caster and the depth-sensor model.
//!
//! Per pixel, one ray from the camera centre through the pixel centre; the
//! nearest of: the surface plane (closed form, within its extent), the
//! background plane (closed form) and the hand solids (exact intersections,
//! tested only for pixels inside each solid's projected bounding box). The
//! reported depth is z in the camera frame (along the optical axis), rounded
//! to depth units; 0 = no reading. The sensor model ([`Noise`]) then drops,
//! mixes and perturbs depths the way a Kinect v1 / Xtion does.

use crate::geom::Solid;
use crate::hand::Scene;
use crate::math::{mix64, V3};
use crate::rig::Rig;

/// Kinect v1 disparity quantisation: depth is measured as a disparity
/// d = b·f / z (pixels) in steps of `step_px`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disparity {
    /// Projector–camera baseline, mm (75 for Kinect v1).
    pub baseline_mm: f32,
    /// Focal length of the disparity computation, pixels (580).
    pub focal_px: f32,
    /// Disparity step, pixels (1/8).
    pub step_px: f32,
}

/// Missing returns where the ray meets a surface at a grazing angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grazing {
    /// Incidence angle (ray to surface normal) where losses start, degrees.
    pub start_deg: f32,
    /// Incidence angle beyond which there is no reading, degrees (the loss
    /// probability ramps linearly from `start_deg`).
    pub end_deg: f32,
    /// Probability that a pixel beyond `end_deg` still gets a reading (the "rare,
    /// transient reconstruction of segments of the interaction plane" of TR-459).
    pub leak: f32,
}

/// Mixed depths at depth discontinuities: pixels whose 2x2 sub-rays see both a
/// foreground and a background surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeMix {
    /// A discontinuity is a jump of more than this many mm between neighbours.
    pub threshold_mm: f32,
    /// Probability that a mixed pixel has no reading.
    pub drop: f32,
    /// Probability that a mixed pixel reads a blend of the two depths (a
    /// "flying pixel"); otherwise it keeps the depth of its centre ray.
    pub flying: f32,
}

/// The depth sensor model. `Noise::default()` is a realistic Xtion / Kinect v1;
/// `Noise::none()` is an ideal sensor (exact depth of the centre ray, rounded).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Axial Gaussian noise σ(z) = `sigma_per_mm · z²` (z in mm): 1.4e-6 /mm gives
    /// 1.4 mm at 1 m and 5.7 mm at 2 m (Khoshelham & Elberink 2012).
    pub sigma_per_mm: f32,
    /// Disparity quantisation, `None`: off.
    pub disparity: Option<Disparity>,
    /// Probability that a valid pixel has no reading.
    pub dropout: f32,
    /// Grazing-angle losses, `None`: off.
    pub grazing: Option<Grazing>,
    /// Mixed pixels at depth edges, `None`: off.
    pub edges: Option<EdgeMix>,
    /// Offset of the IR projector along the camera's +x axis, mm: surfaces the
    /// projector cannot see (shadows of the hand on what is behind it, and the
    /// far flank of a finger) have no reading. `None`: off.
    pub projector_offset_mm: Option<f32>,
    /// Depths outside [min, max] mm have no reading.
    pub range_mm: (f32, f32),
}

impl Default for Noise {
    fn default() -> Self {
        Self {
            sigma_per_mm: 1.4e-6,
            disparity: Some(Disparity {
                baseline_mm: 75.0,
                focal_px: 580.0,
                step_px: 0.125,
            }),
            dropout: 0.01,
            grazing: Some(Grazing {
                start_deg: 75.0,
                end_deg: 80.0,
                leak: 2e-4,
            }),
            edges: Some(EdgeMix {
                threshold_mm: 20.0,
                drop: 0.35,
                flying: 0.35,
            }),
            projector_offset_mm: Some(75.0),
            range_mm: (450.0, 5000.0),
        }
    }
}

impl Noise {
    /// An ideal sensor: every ray gets the exact depth of what it hits.
    pub fn none() -> Self {
        Self {
            sigma_per_mm: 0.0,
            disparity: None,
            dropout: 0.0,
            grazing: None,
            edges: None,
            projector_offset_mm: None,
            range_mm: (0.0, f32::MAX),
        }
    }

    /// σ(z) in mm.
    pub fn sigma_mm(&self, z_mm: f32) -> f32 {
        self.sigma_per_mm * z_mm * z_mm
    }

    /// Depth step of the disparity quantisation at depth z, mm (0 when off).
    pub fn depth_step_mm(&self, z_mm: f32) -> f32 {
        match self.disparity {
            Some(d) => z_mm * z_mm * d.step_px / (d.baseline_mm * d.focal_px),
            None => 0.0,
        }
    }
}

/// Reusable buffers of the renderer (about 18 bytes a pixel): the frame
/// being made, and what the rig sees without hands (computed once per rig).
#[derive(Debug, Default, Clone)]
pub struct Scratch {
    frame: Layer,
    base: Option<(StaticKey, Layer)>,
}

/// Per pixel: camera depth of the first hit (mm, 0 = none), probability the
/// sensor loses it at its incidence angle, and what was hit (with the
/// shadow flag).
#[derive(Debug, Default, Clone)]
struct Layer {
    depth: Vec<f32>,
    pdrop: Vec<f32>,
    id: Vec<u8>,
}

/// What the hand-free image depends on.
#[derive(Debug, Clone, PartialEq)]
struct StaticKey {
    intrinsics: omnisurf_core::camera::Intrinsics,
    pose: crate::rig::CameraPose,
    surface: crate::relief::SurfaceExtent,
    background: Option<f32>,
    grazing: Option<Grazing>,
    relief: crate::relief::Relief,
    room: crate::room::Room,
}

/// The grazing-angle loss model in terms of cos² of the incidence angle.
#[derive(Debug, Clone, Copy)]
struct GrazingModel {
    c2_start: f32,
    c2_end: f32,
    c_start: f32,
    c_end: f32,
    leak: f32,
}

impl GrazingModel {
    fn new(g: Option<Grazing>) -> Option<Self> {
        g.map(|g| {
            let c_start = f64::from(g.start_deg).to_radians().cos() as f32;
            let c_end = f64::from(g.end_deg).to_radians().cos() as f32;
            Self {
                c2_start: c_start * c_start,
                c2_end: c_end * c_end,
                c_start,
                c_end,
                leak: g.leak,
            }
        })
    }

    /// Probability of no reading; linear in cos over the ramp (nearly linear
    /// in the angle there).
    #[inline]
    fn p_drop(&self, cos2: f32) -> f32 {
        if cos2 >= self.c2_start {
            0.0
        } else if cos2 <= self.c2_end {
            1.0 - self.leak
        } else {
            ((self.c_start - cos2.sqrt()) / (self.c_start - self.c_end).max(1e-9)).clamp(0.0, 1.0)
        }
    }
}

#[inline]
fn p_drop(g: &Option<GrazingModel>, cos2: f32) -> f32 {
    g.as_ref().map_or(0.0, |g| g.p_drop(cos2))
}

pub(crate) const ID_NONE: u8 = 0;
pub(crate) const ID_SURFACE: u8 = 1;
pub(crate) const ID_BACKGROUND: u8 = 2;
/// First id of hand solids.
pub(crate) const ID_SOLID0: u8 = 3;
const SHADOW: u8 = 0x80;
const MAX_SOLIDS: usize = (SHADOW - ID_SOLID0) as usize;

/// A hand solid with its image footprint: a 2-D capsule (segment `p0`–`p1`,
/// radius `rho`, pixels) that contains the solid's image.
#[derive(Debug, Clone, Copy)]
struct Prim {
    solid: Solid,
    p0: (f64, f64),
    p1: (f64, f64),
    rho: f64,
    /// The footprint could not be bounded (the solid reaches the camera plane).
    everywhere: bool,
    /// Row range of the footprint.
    v0: f64,
    v1: f64,
    /// Nearest camera depth of the solid, mm.
    zmin: f64,
    /// Columns the projector shadow can reach beyond the footprint, signed
    /// (negative: to the left).
    reach: f64,
}

impl Prim {
    /// Column interval of the footprint at row `v`.
    #[inline]
    fn row_span(&self, v: f64) -> Option<(f64, f64)> {
        if self.everywhere {
            return Some((f64::NEG_INFINITY, f64::INFINITY));
        }
        capsule_row_span(self.p0, self.p1, self.rho, v)
    }

    /// Whether image point (u, v) is inside the footprint.
    #[inline]
    fn covers(&self, u: f64, v: f64) -> bool {
        if self.everywhere {
            return true;
        }
        let (dx, dy) = (self.p1.0 - self.p0.0, self.p1.1 - self.p0.1);
        let (ex, ey) = (u - self.p0.0, v - self.p0.1);
        let l2 = dx * dx + dy * dy;
        let t = if l2 > 0.0 {
            ((ex * dx + ey * dy) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (qx, qy) = (ex - t * dx, ey - t * dy);
        qx * qx + qy * qy <= self.rho * self.rho
    }
}

/// Column interval at row `v` of the 2-D capsule around segment p0–p1 with
/// radius `rho` (exact: the extremes of a concave / convex function of the
/// segment parameter).
fn capsule_row_span(p0: (f64, f64), p1: (f64, f64), rho: f64, v: f64) -> Option<(f64, f64)> {
    let (dx, dy) = (p1.0 - p0.0, p1.1 - p0.1);
    let ey = v - p0.1;
    let half = |e: f64| (rho * rho - e * e).max(0.0).sqrt();
    if dy.abs() < 1e-9 {
        if ey.abs() > rho {
            return None;
        }
        let w = half(ey);
        return Some((p0.0.min(p1.0) - w, p0.0.max(p1.0) + w));
    }
    let (mut ta, mut tb) = ((ey - rho) / dy, (ey + rho) / dy);
    if ta > tb {
        core::mem::swap(&mut ta, &mut tb);
    }
    let (ta, tb) = (ta.max(0.0), tb.min(1.0));
    if ta > tb {
        return None;
    }
    let l = dx.hypot(dy);
    let s = if dx * dy > 0.0 {
        1.0
    } else if dx * dy < 0.0 {
        -1.0
    } else {
        0.0
    };
    let e = rho * dx.abs() / l;
    let t_hi = ((ey + s * e) / dy).clamp(ta, tb);
    let t_lo = ((ey - s * e) / dy).clamp(ta, tb);
    let hi = p0.0 + t_hi * dx + half(ey - t_hi * dy);
    let lo = p0.0 + t_lo * dx - half(ey - t_lo * dy);
    Some((lo, hi))
}

#[derive(Debug, Clone, Copy)]
struct Hit {
    z: f64,
    id: u8,
    /// cos² of the incidence angle.
    cos2: f32,
}

const NO_HIT: Hit = Hit {
    z: 0.0,
    id: ID_NONE,
    cos2: 1.0,
};

/// The scene prepared for one frame: camera, planes and culled solids.
struct Prepared {
    c: V3,
    r: V3,
    d: V3,
    f: V3,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    w: usize,
    h: usize,
    /// Camera centre, single precision.
    cf: [f32; 3],
    surface: [f32; 4],
    /// Background plane: unit normal (x, y; the camera's horizontal view
    /// direction) and distance from the camera centre.
    background: Option<(f32, f32, f32)>,
    prims: Vec<Prim>,
    projector: Option<V3>,
    relief: crate::relief::Relief,
    /// Floor, walls, table sides and objects (empty for the preset rigs).
    room: crate::room::PreparedRoom,
}

/// Image disc bounding a sphere: centre, radius (pixels), nearest depth;
/// `None` if the sphere is too close to the camera plane to bound.
fn sphere_disc(p: &Prepared, c: V3, r: f64) -> Option<((f64, f64), f64, f64)> {
    let q = c - p.c;
    let (x, y, z) = (q.dot(p.r), q.dot(p.d), q.dot(p.f));
    let dist = q.len();
    if z - r < 10.0 || dist <= r {
        return None;
    }
    let alpha = (r / dist).asin();
    let theta = (z / dist).clamp(-1.0, 1.0).acos();
    let edge = theta + alpha;
    if edge > 80f64.to_radians() {
        return None;
    }
    let scale = 1.0 / (edge.cos() * edge.cos());
    let rho = p.fx.max(p.fy) * alpha * scale + 1.0;
    Some(((p.cx + p.fx * x / z, p.cy + p.fy * y / z), rho, z - r))
}

impl Prepared {
    fn new(rig: &Rig, noise: &Noise, scene: &Scene) -> Self {
        let [r, d, f] = rig.pose.axes();
        let k = &rig.intrinsics;
        let (yaw_s, yaw_c) = f64::from(rig.pose.yaw_deg).to_radians().sin_cos();
        let s = &rig.surface;
        let mut p = Self {
            c: rig.pose.centre(),
            r,
            d,
            f,
            fx: f64::from(k.fx),
            fy: f64::from(k.fy),
            cx: f64::from(k.cx),
            cy: f64::from(k.cy),
            w: usize::from(k.width),
            h: usize::from(k.height),
            cf: rig.pose.position_mm,
            surface: [s.x_min, s.x_max, s.y_min, s.y_max],
            background: rig.background_mm.map(|b| (-yaw_s as f32, yaw_c as f32, b)),
            prims: Vec::new(),
            projector: noise
                .projector_offset_mm
                .map(|b| rig.pose.centre() + r * f64::from(b)),
            relief: rig.relief,
            room: if rig.room.is_empty() {
                crate::room::PreparedRoom::default()
            } else {
                rig.room.prepare(&rig.surface, rig.relief)
            },
        };
        let baseline = noise.projector_offset_mm.map_or(0.0, f64::from);
        let (w, h) = (p.w as f64, p.h as f64);
        for solid in scene.hands.iter().flat_map(|h| rig.relief.drape(h)) {
            if p.prims.len() >= MAX_SOLIDS {
                break;
            }
            let spheres = match &solid {
                Solid::Cone(c) => [(c.a, c.ra), (c.b, c.rb)],
                Solid::Ellipsoid(e) => {
                    let r = e.r[0].max(e.r[1]).max(e.r[2]);
                    [(e.c, r), (e.c, r)]
                }
            };
            let discs = spheres.map(|(c, r)| sphere_disc(&p, c, r));
            let prim = match discs {
                [Some((p0, r0, z0)), Some((p1, r1, z1))] => {
                    let rho = r0.max(r1);
                    let zmin = z0.min(z1);
                    Prim {
                        solid,
                        p0,
                        p1,
                        rho,
                        everywhere: false,
                        v0: p0.1.min(p1.1) - rho,
                        v1: p0.1.max(p1.1) + rho,
                        zmin,
                        reach: -p.fx * baseline / zmin,
                    }
                }
                _ => {
                    // Reaches the camera plane: skip it if it is wholly behind.
                    let (lo, hi) = solid.aabb();
                    let q = (lo + hi) * 0.5 - p.c;
                    if q.dot(f) + (hi - lo).len() < 0.0 {
                        continue;
                    }
                    Prim {
                        solid,
                        p0: (0.0, 0.0),
                        p1: (0.0, 0.0),
                        rho: 0.0,
                        everywhere: true,
                        v0: -1.0,
                        v1: h,
                        zmin: 1.0,
                        reach: 0.0,
                    }
                }
            };
            if !prim.everywhere {
                let (u_lo, u_hi) = (
                    prim.p0.0.min(prim.p1.0) - prim.rho,
                    prim.p0.0.max(prim.p1.0) + prim.rho,
                );
                let (s_lo, s_hi) = (u_lo + prim.reach.min(0.0), u_hi + prim.reach.max(0.0));
                if s_hi < -1.0 || s_lo > w || prim.v1 < -1.0 || prim.v0 > h {
                    continue;
                }
            }
            p.prims.push(prim);
        }
        p
    }

    /// World direction of the ray through image point (u, v), with camera-z 1.
    #[inline]
    fn dir(&self, u: f64, v: f64) -> V3 {
        self.f + self.r * ((u - self.cx) / self.fx) + self.d * ((v - self.cy) / self.fy)
    }

    /// Nearest of the surface and the background along `dir` (camera-z 1);
    /// single precision, one or two divisions.
    #[inline]
    fn planes(&self, dir: V3) -> Hit {
        let (dx, dy, dz) = (dir.x as f32, dir.y as f32, dir.z as f32);
        let inv_len2 = 1.0 / (dx * dx + dy * dy + dz * dz);
        let [cx, cy, cz] = self.cf;
        let mut best = NO_HIT;
        let mut t_best = f32::INFINITY;
        if !self.relief.is_flat() {
            if let Some((t, n)) = self.relief.hit(self.c, dir) {
                let p = self.c + dir * t;
                let s = &self.surface;
                let (x, y) = (p.x as f32, p.y as f32);
                if x >= s[0] && x <= s[1] && y >= s[2] && y <= s[3] {
                    let c = n.dot(dir) as f32;
                    t_best = t as f32;
                    best = Hit {
                        z: t,
                        id: ID_SURFACE,
                        cos2: c * c * inv_len2,
                    };
                }
            }
        } else if dz < 0.0 {
            let t = -cz / dz;
            let x = cx + dx * t;
            let y = cy + dy * t;
            let s = &self.surface;
            if x >= s[0] && x <= s[1] && y >= s[2] && y <= s[3] {
                t_best = t;
                best = Hit {
                    z: f64::from(t),
                    id: ID_SURFACE,
                    cos2: dz * dz * inv_len2,
                };
            }
        }
        if let Some((nx, ny, dist)) = self.background {
            let dn = dx * nx + dy * ny;
            // dist / dn < t_best, without dividing first.
            if dn > 0.0 && dist < t_best * dn {
                best = Hit {
                    z: f64::from(dist / dn),
                    id: ID_BACKGROUND,
                    cos2: dn * dn * inv_len2,
                };
            }
        }
        if !self.room.is_empty() {
            if let Some((t, cos2)) = self.room.hit(self.c, dir) {
                if best.id == ID_NONE || t < best.z {
                    best = Hit {
                        z: t,
                        id: ID_BACKGROUND,
                        cos2,
                    };
                }
            }
        }
        best
    }

    /// Nearest of `best` and the solids `cand` (index, column span) at (u, v).
    #[inline]
    fn solids(&self, u: f64, dir: V3, cand: &[(u8, f64, f64)], mut best: Hit) -> Hit {
        let mut norm = 0.0;
        let mut unit = dir;
        let mut found = None;
        for &(i, lo, hi) in cand {
            if u < lo || u > hi {
                continue;
            }
            let Some(p) = self.prims.get(usize::from(i)) else {
                continue;
            };
            if norm == 0.0 {
                norm = dir.len();
                unit = dir * (1.0 / norm);
            }
            if let Some(t) = p.solid.hit(self.c, unit, 0.0) {
                let z = t / norm;
                if best.id == ID_NONE || z < best.z {
                    best = Hit {
                        z,
                        id: ID_SOLID0 + i,
                        cos2: 1.0,
                    };
                    found = Some((p, t));
                }
            }
        }
        if let Some((p, t)) = found {
            let c = p.solid.normal(self.c + unit * t).dot(unit);
            best.cos2 = (c * c) as f32;
        }
        best
    }

    /// Whether the hit point is hidden from the projector by the solids
    /// `cand` (index, column span of their shadow) at column u.
    fn shadowed(&self, u: f64, dir: V3, hit: &Hit, cand: &[(u8, f64, f64)]) -> bool {
        let Some(proj) = self.projector else {
            return false;
        };
        if hit.id == ID_NONE {
            return false;
        }
        let mut seg: Option<(V3, V3, f64)> = None;
        for &(i, lo, hi) in cand {
            if u < lo || u > hi {
                continue;
            }
            let Some(p) = self.prims.get(usize::from(i)) else {
                continue;
            };
            if hit.z < p.zmin {
                continue;
            }
            let (point, sd, len) = *seg.get_or_insert_with(|| {
                let point = self.c + dir * hit.z;
                let s = proj - point;
                let len = s.len();
                (point, s * (1.0 / len), len)
            });
            if hit.id == ID_SOLID0 + i {
                if p.solid.normal(point).dot(sd) < 0.0 {
                    return true;
                }
            } else if p.solid.hit(point, sd, 1e-3).is_some_and(|t| t < len) {
                return true;
            }
        }
        false
    }

    /// Everything along the ray through (u, v), every solid considered.
    fn cast(&self, u: f64, v: f64, cand: &mut Vec<(u8, f64, f64)>) -> Hit {
        cand.clear();
        for (i, p) in self.prims.iter().enumerate() {
            if p.covers(u, v) {
                cand.push((i as u8, f64::NEG_INFINITY, f64::INFINITY));
            }
        }
        let dir = self.dir(u, v);
        self.solids(u, dir, cand, self.planes(dir))
    }
}

/// Renders `scene` as seen by `rig` through the sensor model `noise` into
/// `out` (row-major, `width * height` depth units; 0 = no reading).
/// `seed` picks the noise realisation: the same seed gives the same frame.
///
/// Does nothing if `out` is shorter than the image.
pub fn render(
    rig: &Rig,
    noise: &Noise,
    scene: &Scene,
    seed: u64,
    out: &mut [u16],
    scratch: &mut Scratch,
) {
    let prep = Prepared::new(rig, noise, scene);
    let n = prep.w * prep.h;
    if out.len() < n {
        return;
    }
    let graze = GrazingModel::new(noise.grazing);
    primary_pass(&prep, rig, noise, &graze, scratch);
    sensor_pass(&prep, rig, noise, &graze, seed, out, &scratch.frame);
}

/// Renders one frame into a new buffer.
pub fn render_depth(rig: &Rig, noise: &Noise, scene: &Scene, seed: u64) -> Vec<u16> {
    let mut out =
        vec![0u16; usize::from(rig.intrinsics.width) * usize::from(rig.intrinsics.height)];
    render(rig, noise, scene, seed, &mut out, &mut Scratch::default());
    out
}

/// The hand-free image of the rig (surface and background only).
fn base_layer(prep: &Prepared, graze: &Option<GrazingModel>) -> Layer {
    let n = prep.w * prep.h;
    let mut l = Layer {
        depth: Vec::with_capacity(n),
        pdrop: Vec::with_capacity(n),
        id: Vec::with_capacity(n),
    };
    let step = prep.r * (1.0 / prep.fx);
    for row in 0..prep.h {
        let base = prep.dir(0.0, row as f64);
        for col in 0..prep.w {
            let hit = prep.planes(base + step * col as f64);
            l.depth.push(hit.z as f32);
            l.pdrop.push(if hit.id == ID_NONE {
                0.0
            } else {
                p_drop(graze, hit.cos2)
            });
            l.id.push(hit.id);
        }
    }
    l
}

#[inline(never)]
fn primary_pass(
    prep: &Prepared,
    rig: &Rig,
    noise: &Noise,
    graze: &Option<GrazingModel>,
    scratch: &mut Scratch,
) {
    let key = StaticKey {
        intrinsics: rig.intrinsics,
        pose: rig.pose,
        surface: rig.surface,
        background: rig.background_mm,
        grazing: noise.grazing,
        relief: rig.relief,
        room: rig.room.clone(),
    };
    let base = match &mut scratch.base {
        Some((k, layer)) if *k == key => layer,
        slot => &mut slot.insert((key, base_layer(prep, graze))).1,
    };
    let frame = &mut scratch.frame;
    frame.depth.clone_from(&base.depth);
    frame.pdrop.clone_from(&base.pdrop);
    frame.id.clone_from(&base.id);
    if prep.prims.is_empty() {
        return;
    }
    let mut cand: Vec<(u8, f64, f64)> = Vec::with_capacity(prep.prims.len());
    let mut shadow_cand: Vec<(u8, f64, f64)> = Vec::with_capacity(prep.prims.len());
    let step = prep.r * (1.0 / prep.fx);
    let wmax = prep.w as f64 - 1.0;
    for row in 0..prep.h {
        let v = row as f64;
        cand.clear();
        shadow_cand.clear();
        let (mut u_lo, mut u_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut s_lo, mut s_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (i, p) in prep.prims.iter().enumerate() {
            if v < p.v0 || v > p.v1 {
                continue;
            }
            let Some((lo, hi)) = p.row_span(v) else {
                continue;
            };
            cand.push((i as u8, lo, hi));
            u_lo = u_lo.min(lo);
            u_hi = u_hi.max(hi);
            if prep.projector.is_some() {
                let (sl, sh) = (lo + p.reach.min(0.0), hi + p.reach.max(0.0));
                shadow_cand.push((i as u8, sl, sh));
                s_lo = s_lo.min(sl);
                s_hi = s_hi.max(sh);
            }
        }
        if cand.is_empty() {
            continue;
        }
        let c0 = u_lo.min(s_lo).max(0.0).ceil();
        let c1 = u_hi.max(s_hi).min(wmax).floor();
        if c1 < c0 {
            continue;
        }
        let base_dir = prep.dir(0.0, v);
        let start = row * prep.w;
        for col in (c0 as usize)..=(c1 as usize) {
            let i = start + col;
            let u = col as f64;
            let dir = base_dir + step * u;
            let (Some(z), Some(pd), Some(id)) = (
                frame.depth.get_mut(i),
                frame.pdrop.get_mut(i),
                frame.id.get_mut(i),
            ) else {
                continue;
            };
            let mut hit = Hit {
                z: f64::from(*z),
                id: *id,
                cos2: 1.0,
            };
            if u >= u_lo && u <= u_hi {
                let h = prep.solids(u, dir, &cand, hit);
                if h.id != hit.id {
                    hit = h;
                    *z = h.z as f32;
                    *pd = p_drop(graze, h.cos2);
                    *id = h.id;
                }
            }
            if u >= s_lo && u <= s_hi && prep.shadowed(u, dir, &hit, &shadow_cand) {
                *id |= SHADOW;
            }
        }
    }
}

/// Sub-ray offsets for edge pixels (a 2x2 grid inside the pixel).
const SUB: [(f64, f64); 4] = [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)];

/// Quantiles of the standard normal at k / 4096 (ends at 0.5 / 4096), for
/// drawing Gaussian noise by table look-up with linear interpolation.
fn normal_table() -> &'static [f32; 4097] {
    static TABLE: std::sync::OnceLock<[f32; 4097]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = [0.0f32; 4097];
        for (k, v) in t.iter_mut().enumerate() {
            let p = (k as f64 / 4096.0).clamp(0.5 / 4096.0, 1.0 - 0.5 / 4096.0);
            *v = inverse_normal_cdf(p) as f32;
        }
        t
    })
}

/// Acklam's rational approximation of the standard normal quantile
/// (relative error below 1.2e-9).
pub(crate) fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    let p_low = 0.02425;
    if p <= 0.0 {
        f64::NEG_INFINITY
    } else if p >= 1.0 {
        f64::INFINITY
    } else if p < p_low {
        tail((-2.0 * p.ln()).sqrt())
    } else if p <= 1.0 - p_low {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    }
}

/// Counter-based wyrand: the `i`-th 64-bit output of the stream `key`.
#[inline(always)]
fn wyrand(key: u64, i: u64) -> u64 {
    let s = key.wrapping_add(i.wrapping_mul(0xA076_1D64_78BD_642F));
    let m = u128::from(s) * u128::from(s ^ 0xE703_7ED1_A0B4_28DB);
    (m as u64) ^ ((m >> 64) as u64)
}

/// A standard normal deviate and a uniform [0, 1) from one 64-bit draw.
#[inline]
fn normal_and_uniform(table: &[f32; 4097], r: u64) -> (f32, f32) {
    let k = (r & 0xFFF) as usize;
    let frac = ((r >> 12) & 0xFF_FFFF) as i32 as f32 * (1.0 / 16_777_216.0);
    let a = table.get(k).copied().unwrap_or(0.0);
    let b = table.get(k + 1).copied().unwrap_or(a);
    let uni = (r >> 40) as i32 as f32 * (1.0 / 16_777_216.0);
    (a + frac * (b - a), uni)
}

/// Per-frame constants of the sensor model.
struct Sensor<'a> {
    table: &'a [f32; 4097],
    dropout: f32,
    sigma_k: f32,
    quant: Option<Quantiser>,
    range: (f32, f32),
    inv_unit: f32,
}

impl Sensor<'_> {
    /// The reading of a surface at depth `z` that was not lost: noise,
    /// dropout, quantisation, range, depth units.
    #[inline(always)]
    fn read(&self, mut z: f32, bits: u64) -> u16 {
        let (gauss, uni) = normal_and_uniform(self.table, bits);
        if uni < self.dropout {
            return 0;
        }
        z += self.sigma_k * z * z * gauss;
        if let Some(q) = &self.quant {
            return q.read(z);
        }
        if z < self.range.0 || z > self.range.1 {
            return 0;
        }
        ((z * self.inv_unit + 0.5) as u16).max(1)
    }
}

#[inline(never)]
fn sensor_pass(
    prep: &Prepared,
    rig: &Rig,
    noise: &Noise,
    graze: &Option<GrazingModel>,
    seed: u64,
    out: &mut [u16],
    layer: &Layer,
) {
    let (w, h) = (prep.w, prep.h);
    // Counter-based randomness: every pixel draws from its own index, so
    // pixels are independent of each other and of the order of visits.
    let key = mix64(seed);
    let inv_unit = 1.0 / rig.depth_unit_mm.max(1e-6);
    let sensor = Sensor {
        table: normal_table(),
        dropout: noise.dropout,
        sigma_k: noise.sigma_per_mm,
        quant: noise
            .disparity
            .map(|d| Quantiser::new(&d, noise.range_mm, inv_unit)),
        range: noise.range_mm,
        inv_unit,
    };
    let cos2_end = graze.map(|g| g.c2_end);
    let mut cand = Vec::with_capacity(prep.prims.len());
    // Rows and columns near hand solids, where depth edges can be.
    let (mut e_u0, mut e_u1, mut e_v0, mut e_v1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in &prep.prims {
        let (lo, hi) = if p.everywhere {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            (p.p0.0.min(p.p1.0) - p.rho, p.p0.0.max(p.p1.0) + p.rho)
        };
        e_u0 = e_u0.min(lo - 1.0);
        e_u1 = e_u1.max(hi + 1.0);
        e_v0 = e_v0.min(p.v0 - 1.0);
        e_v1 = e_v1.max(p.v1 + 1.0);
    }
    let (depth, ids, pdrops) = (&layer.depth, &layer.id, &layer.pdrop);
    let get = |x: usize, y: usize| {
        let i = y * w + x;
        (
            depth.get(i).copied().unwrap_or(0.0),
            ids.get(i).copied().unwrap_or(0) & !SHADOW,
        )
    };
    for y in 0..h {
        let start = y * w;
        let (Some(out_row), Some(zrow), Some(idrow), Some(prow)) = (
            out.get_mut(start..start + w),
            depth.get(start..start + w),
            ids.get(start..start + w),
            pdrops.get(start..start + w),
        ) else {
            continue;
        };
        // Columns where edges may be: [x0, x1).
        let (edge, x0, x1) = match noise.edges {
            Some(e)
                if (y as f64) >= e_v0
                    && (y as f64) <= e_v1
                    && e_u1 >= 0.0
                    && e_u0 <= w as f64 - 1.0 =>
            {
                (
                    e,
                    e_u0.max(0.0).ceil() as usize,
                    (e_u1.min(w as f64 - 1.0).floor() as usize + 1).min(w),
                )
            }
            _ => {
                sensor.row(key, start, out_row, zrow, idrow, prow);
                continue;
            }
        };
        let x0 = x0.min(x1);
        let split = |a: usize, b: usize| (start + a, a..b);
        for (i0, r) in [split(0, x0), split(x1, w)] {
            if let (Some(o), Some(z), Some(id), Some(p)) = (
                out_row.get_mut(r.clone()),
                zrow.get(r.clone()),
                idrow.get(r.clone()),
                prow.get(r),
            ) {
                sensor.row(key, i0, o, z, id, p);
            }
        }
        for x in x0..x1 {
            let i = start + x;
            let (Some(o), Some(&zf), Some(&raw_id), Some(&pd)) =
                (out_row.get_mut(x), zrow.get(x), idrow.get(x), prow.get(x))
            else {
                continue;
            };
            *o = 0;
            if raw_id & SHADOW != 0 {
                continue;
            }
            let id = raw_id;
            let thr = edge.threshold_mm;
            let is_edge = [
                (x.wrapping_sub(1), y),
                (x + 1, y),
                (x, y.wrapping_sub(1)),
                (x, y + 1),
            ]
            .into_iter()
            .filter(|&(nx, ny)| nx < w && ny < h)
            .any(|(nx, ny)| {
                let (nz, nid) = get(nx, ny);
                nid != id
                    && (nid >= ID_SOLID0 || id >= ID_SOLID0)
                    && (nz <= 0.0 || zf <= 0.0 || (nz - zf).abs() > thr)
            });
            if is_edge {
                let (u, v) = (x as f64, y as f64);
                let mut zs = [0.0f32; 4];
                let mut n_valid = 0;
                for (du, dv) in SUB {
                    let s = prep.cast(u + du, v + dv, &mut cand);
                    if s.z > 0.0 && cos2_end.is_none_or(|ce| s.cos2 > ce) {
                        if let Some(slot) = zs.get_mut(n_valid) {
                            *slot = s.z as f32;
                        }
                        n_valid += 1;
                    }
                }
                let valid = zs.get(..n_valid).unwrap_or(&[]);
                let near = valid.iter().copied().fold(f32::INFINITY, f32::min);
                let far = valid.iter().copied().fold(0.0, f32::max);
                let r = unit(wyrand(key ^ SALT_EDGE, i as u64));
                if n_valid >= 2 && far - near > thr {
                    if r < edge.drop {
                        continue;
                    }
                    if r < edge.drop + edge.flying {
                        let mid = 0.5 * (near + far);
                        let fg = valid.iter().filter(|&&z| z < mid).count() as f32 / n_valid as f32;
                        let jitter = 0.5 * unit(wyrand(key ^ SALT_JITTER, i as u64)) - 0.25;
                        let f = (fg + jitter).clamp(0.0, 1.0);
                        *o = sensor.read(f * near + (1.0 - f) * far, wyrand(key, i as u64));
                        continue;
                    }
                } else if n_valid < 4 && n_valid > 0 && r < edge.drop {
                    continue;
                }
            }
            *o = sensor.pixel(key, i, zf, raw_id, pd);
        }
    }
}

const SALT_EDGE: u64 = 0x0E06_E000_0000_0001;
const SALT_JITTER: u64 = 0x0E06_E000_0000_0002;
const SALT_GRAZING: u64 = 0x0E06_E000_0000_0003;

/// A uniform [0, 1) from the top 24 bits.
#[inline(always)]
fn unit(b: u64) -> f32 {
    (b >> 40) as i32 as f32 * (1.0 / 16_777_216.0)
}

impl Sensor<'_> {
    /// The reading of pixel `i` whose centre ray hit depth `z`.
    #[inline(always)]
    fn pixel(&self, key: u64, i: usize, z: f32, id: u8, pdrop: f32) -> u16 {
        if id & SHADOW != 0
            || z <= 0.0
            || pdrop > 0.0 && unit(wyrand(key ^ SALT_GRAZING, i as u64)) < pdrop
        {
            return 0;
        }
        self.read(z, wyrand(key, i as u64))
    }

    /// A run of pixels without edges, starting at pixel index `i0`.
    #[inline(never)]
    fn row(&self, key: u64, i0: usize, out: &mut [u16], z: &[f32], id: &[u8], pdrop: &[f32]) {
        for (k, (((o, &z), &id), &p)) in out.iter_mut().zip(z).zip(id).zip(pdrop).enumerate() {
            *o = self.pixel(key, i0 + k, z, id, p);
        }
    }
}

/// Disparity quantisation by table: the output depth units of each depth
/// (in 1/8 mm bins) after quantising its disparity b·f / z to the step;
/// 0 outside the range.
struct Quantiser {
    /// b·f / step.
    k: f32,
    lut: Vec<u16>,
    range: (f32, f32),
    inv_unit: f32,
}

/// Depth bins per mm of the quantiser's table.
const QUANT_BINS_PER_MM: f32 = 8.0;
/// Depths beyond this are quantised without the table, mm.
const QUANT_TABLE_MM: f32 = 8000.0;

impl Quantiser {
    fn new(d: &Disparity, range: (f32, f32), inv_unit: f32) -> Self {
        let k = d.baseline_mm * d.focal_px / d.step_px.max(1e-6);
        let mut q = Self {
            k,
            lut: Vec::new(),
            range,
            inv_unit,
        };
        let top = range.1.clamp(0.0, QUANT_TABLE_MM);
        let n = (top * QUANT_BINS_PER_MM).ceil() as usize + 1;
        q.lut = (0..n)
            .map(|i| q.direct(i as f32 / QUANT_BINS_PER_MM))
            .collect();
        q
    }

    fn direct(&self, z: f32) -> u16 {
        if z <= 0.0 {
            return 0;
        }
        let level = (self.k / z + 0.5).floor();
        if level < 1.0 {
            return 0;
        }
        let zq = self.k / level;
        if zq < self.range.0 || zq > self.range.1 {
            return 0;
        }
        ((zq * self.inv_unit + 0.5) as u16).max(1)
    }

    #[inline(always)]
    fn read(&self, z: f32) -> u16 {
        // Non-negative (NaN → 0), so truncation after +0.5 rounds.
        let i = (z * QUANT_BINS_PER_MM + 0.5).max(0.0) as usize;
        match self.lut.get(i) {
            Some(&v) => v,
            None if z <= QUANT_TABLE_MM => 0,
            None => self.direct(z),
        }
    }
}

/// Ids of what each pixel's centre ray hits (no sensor model); for tests.
#[cfg(test)]
pub(crate) fn render_ids(rig: &Rig, scene: &Scene) -> Vec<u8> {
    let prep = Prepared::new(rig, &Noise::none(), scene);
    let mut s = Scratch::default();
    let noise = Noise::none();
    primary_pass(&prep, rig, &noise, &None, &mut s);
    s.frame.id
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capsule_row_span_is_exact() {
        let cases = [
            ((10.0, 20.0), (80.0, 150.0), 12.0),
            ((50.0, 90.0), (20.0, 10.0), 7.5),
            ((5.0, 5.0), (60.0, 5.0), 4.0),
            ((0.0, 0.0), (0.0, 40.0), 3.0),
        ];
        for (p0, p1, rho) in cases {
            let prim = Prim {
                solid: Solid::Ellipsoid(crate::geom::Ellipsoid {
                    c: V3::ZERO,
                    e: [V3::Z; 3],
                    r: [1.0; 3],
                }),
                p0,
                p1,
                rho,
                everywhere: false,
                v0: 0.0,
                v1: 0.0,
                zmin: 1.0,
                reach: 0.0,
            };
            for vi in -20..200 {
                let v = f64::from(vi) * 0.9;
                // Brute force: sample columns finely.
                let inside: Vec<f64> = (-4000..4000)
                    .map(|k| f64::from(k) * 0.05)
                    .filter(|&u| prim.covers(u, v))
                    .collect();
                let span = capsule_row_span(p0, p1, rho, v);
                if let (Some(&a), Some(&b)) = (inside.first(), inside.last()) {
                    let (lo, hi) = span.unwrap_or((f64::NAN, f64::NAN));
                    assert!(
                        (a - lo).abs() < 0.06 && (b - hi).abs() < 0.06,
                        "{p0:?} {p1:?} v={v}: {lo}..{hi} vs {a}..{b}"
                    );
                } else {
                    // Empty, or a sliver thinner than the sampling.
                    assert!(
                        span.is_none_or(|(lo, hi)| hi - lo < 0.2),
                        "v={v}: spurious {span:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn normal_table_is_standard() {
        use rand::rngs::SmallRng;
        use rand::{RngCore, SeedableRng};
        assert!((inverse_normal_cdf(0.975) - 1.959_964).abs() < 1e-5);
        assert!((inverse_normal_cdf(0.01) + 2.326_348).abs() < 1e-5);
        let t = normal_table();
        let mut rng = SmallRng::seed_from_u64(7);
        let n = 200_000;
        let (mut s1, mut s2, mut s4) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..n {
            let (g, u) = normal_and_uniform(t, rng.next_u64());
            assert!((0.0..1.0).contains(&u));
            let g = f64::from(g);
            s1 += g;
            s2 += g * g;
            s4 += g * g * g * g;
        }
        let (m, var, kurt) = (s1 / n as f64, s2 / n as f64, s4 / n as f64);
        assert!(
            m.abs() < 0.01 && (var - 1.0).abs() < 0.01 && (kurt - 3.0).abs() < 0.08,
            "{m} {var} {kurt}"
        );
    }
}
