//! The camera rig: intrinsics, camera pose over the surface, the projector's
//! display mapping and the workspace, with the two presets of TR-459 Sec. 4.
//!
//! World frame = surface frame: the surface is z = 0, +z points away from the
//! surface towards the camera side, millimetres. Both presets put the camera
//! above the world origin looking along +y (yaw 0), so "near" is small y.

use omnisurf_core::camera::Intrinsics;
use omnisurf_core::geometry::{GeometryError, Homography, RigidTransform};
use omnisurf_core::nalgebra::{Matrix3, Vector3};

use crate::math::V3;
use crate::relief::{Relief, SurfaceExtent};
use crate::room::Room;

/// Focal length (pixels) of an Asus Xtion / Kinect v1 depth camera at 640x480
/// (58° horizontal field of view: 320 / tan 29° = 577; 570.3 is the usual
/// calibrated value).
pub const XTION_FOCAL_PX: f32 = 570.3;

/// Intrinsics of the Asus Xtion Pro / Kinect v1 depth stream at 640x480.
pub fn xtion_intrinsics() -> Intrinsics {
    Intrinsics::pinhole(640, 480, XTION_FOCAL_PX, XTION_FOCAL_PX, 319.5, 239.5)
}

/// Pose of the camera in the world (surface) frame.
///
/// With all angles zero the camera looks along world +y, its x axis along
/// world +x and its y axis (image down) along world -z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    /// Camera centre in the world frame, mm (`z` is the height above the surface).
    pub position_mm: [f32; 3],
    /// Rotation about world +z, degrees; positive turns the view from +y towards -x.
    pub yaw_deg: f32,
    /// Tilt of the optical axis below the surface plane, degrees; positive looks down
    /// towards the surface.
    pub pitch_deg: f32,
    /// Rotation about the optical axis, degrees; positive turns the camera's x axis
    /// towards its y axis (the image of the world turns counter-clockwise).
    pub roll_deg: f32,
}

impl CameraPose {
    /// Camera axes (x right, y down, z forward) as world-frame unit vectors.
    pub(crate) fn axes(&self) -> [V3; 3] {
        let (sy, cy) = f64::from(self.yaw_deg).to_radians().sin_cos();
        let (sp, cp) = f64::from(self.pitch_deg).to_radians().sin_cos();
        let (sr, cr) = f64::from(self.roll_deg).to_radians().sin_cos();
        let forward = V3::new(-sy * cp, cy * cp, -sp);
        let right0 = V3::new(cy, sy, 0.0);
        let down0 = forward.cross(right0);
        let right = right0 * cr + down0 * sr;
        let down = right0 * (-sr) + down0 * cr;
        [right, down, forward]
    }

    pub(crate) fn centre(&self) -> V3 {
        V3::from_f32(self.position_mm)
    }

    pub(crate) fn cam_from_world(&self, p: V3) -> V3 {
        let [r, d, f] = self.axes();
        let q = p - self.centre();
        V3::new(q.dot(r), q.dot(d), q.dot(f))
    }

    pub(crate) fn world_from_cam(&self, p: V3) -> V3 {
        let [r, d, f] = self.axes();
        self.centre() + r * p.x + d * p.y + f * p.z
    }

    /// A world (surface-frame) point in the camera frame.
    pub fn world_to_camera(&self, p: &Vector3<f32>) -> Vector3<f32> {
        let c = self.cam_from_world(V3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z)));
        Vector3::new(c.x as f32, c.y as f32, c.z as f32)
    }

    /// A camera-frame point in the world (surface) frame.
    pub fn camera_to_world(&self, p: &Vector3<f32>) -> Vector3<f32> {
        let w = self.world_from_cam(V3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z)));
        Vector3::new(w.x as f32, w.y as f32, w.z as f32)
    }

    /// The ground-truth {R, t} of TR-459 Sec. 3.1: `surface = R * camera + t`.
    pub fn surface_transform(&self) -> RigidTransform {
        let [r, d, f] = self.axes();
        let m = Matrix3::new(
            r.x as f32, d.x as f32, f.x as f32, //
            r.y as f32, d.y as f32, f.y as f32, //
            r.z as f32, d.z as f32, f.z as f32,
        );
        let p = self.position_mm;
        RigidTransform {
            rotation: m,
            translation: Vector3::new(p[0], p[1], p[2]),
        }
    }
}

/// The projector's display buffer F mapped onto a rectangle of the surface.
///
/// Display coordinates are continuous: pixel (i, j) covers u in [i, i+1),
/// v in [j, j+1); (0, 0) is the corner at `origin_mm`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Display {
    /// Width of the display buffer, pixels (range of u).
    pub width_px: u16,
    /// Height of the display buffer, pixels (range of v).
    pub height_px: u16,
    /// Surface point (x, y) of display coordinate (0, 0), mm.
    pub origin_mm: [f32; 2],
    /// Size of one display pixel on the surface, mm (square pixels).
    pub mm_per_px: f32,
    /// Unit surface direction of +u.
    pub u_axis: [f32; 2],
    /// Unit surface direction of +v (perpendicular to `u_axis`).
    pub v_axis: [f32; 2],
}

impl Display {
    /// Display coordinates (u, v) of the surface point (x, y).
    pub fn to_uv(&self, x_mm: f32, y_mm: f32) -> (f32, f32) {
        let dx = x_mm - self.origin_mm[0];
        let dy = y_mm - self.origin_mm[1];
        let u = (dx * self.u_axis[0] + dy * self.u_axis[1]) / self.mm_per_px;
        let v = (dx * self.v_axis[0] + dy * self.v_axis[1]) / self.mm_per_px;
        (u, v)
    }

    /// Surface point (x, y), mm, of display coordinates (u, v).
    pub fn from_uv(&self, u: f32, v: f32) -> (f32, f32) {
        let s = self.mm_per_px;
        (
            self.origin_mm[0] + s * (u * self.u_axis[0] + v * self.v_axis[0]),
            self.origin_mm[1] + s * (u * self.u_axis[1] + v * self.v_axis[1]),
        )
    }

    /// The ground-truth homography H (surface xy, mm → display uv); affine here.
    pub fn homography(&self) -> Result<Homography, GeometryError> {
        let s = self.mm_per_px;
        let (u, v, o) = (self.u_axis, self.v_axis, self.origin_mm);
        let m = Matrix3::new(
            u[0] / s,
            u[1] / s,
            -(o[0] * u[0] + o[1] * u[1]) / s,
            v[0] / s,
            v[1] / s,
            -(o[0] * v[0] + o[1] * v[1]) / s,
            0.0,
            0.0,
            1.0,
        );
        Homography::new_checked(m)
    }

    /// The four surface corners (x, y) of the display, in (u, v) order
    /// (0,0), (W,0), (W,H), (0,H).
    pub fn corners(&self) -> [[f32; 2]; 4] {
        let (w, h) = (f32::from(self.width_px), f32::from(self.height_px));
        [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)].map(|(u, v)| {
            let (x, y) = self.from_uv(u, v);
            [x, y]
        })
    }
}

/// A depth camera placed laterally over a flat surface, with a projected display.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// Short name ("wall", "bench").
    pub name: String,
    /// Depth camera intrinsics (undistorted).
    pub intrinsics: Intrinsics,
    /// Camera pose in the world (surface) frame.
    pub pose: CameraPose,
    /// Size of one depth unit, mm (1.0 for the Xtion).
    pub depth_unit_mm: f32,
    /// The projector's display mapping.
    pub display: Display,
    /// The workspace: a convex polygon on the surface (x, y mm, counter-clockwise),
    /// the part of the display where touches are expected and visible.
    pub workspace: Vec<[f32; 2]>,
    /// The physical surface.
    pub surface: SurfaceExtent,
    /// A background plane perpendicular to the surface, facing the camera, at this
    /// horizontal distance (mm) in front of it; `None`: nothing behind (no reading).
    pub background_mm: Option<f32>,
    /// Mean direction the users' fingers point (knuckle → tip), world yaw in degrees
    /// (0 = +x, 90 = +y; -90 points at the camera).
    pub user_yaw_deg: f32,
    /// The depth range [τa, τc] (mm, camera z) the paper used for this setup.
    pub depth_range_mm: (f32, f32),
    /// The display rectangle (u0, v0, u1, v1) over which calibration targets
    /// are spread; `None`: the whole display. A sensor of an array sees only
    /// its part of the shared display.
    pub targets_uv: Option<[f32; 4]>,
    /// Shape of the surface over z = 0 (flat for the lateral rigs).
    pub relief: Relief,
    /// Floor, walls, the table's side faces and objects on the surface
    /// (empty for the presets).
    pub room: Room,
}

/// Rows of finger above the farthest touch that the zone must also hold.
const ZONE_FINGER_ROWS: f32 = 6.0;

impl Rig {
    /// Paper experiment 1 (TR-459 Sec. 4.1.1): interactive wall, the camera near the
    /// top edge, "approximate" placement: 70 mm off the surface, pitched 2° down
    /// towards it and rolled 0.6°, so touches appear below the image centre and L
    /// is slightly slanted.
    ///
    /// The display is 1024x768 px at 1.15 mm/px (1178 x 883 mm), its long side
    /// (u) along the view direction, from y = 687 mm to 1865 mm; the workspace is
    /// the display minus the two near corners that fall outside the 58° field of
    /// view (kept 15 px inside the image). Touches lie at camera depths
    /// 689–1866 mm; L runs from (0, 280.9) to (639, 274.2); τh = 43 rows (the
    /// zone reaches 52 mm above the surface at the near edge, 21 mm at the far one).
    ///
    /// A 1.2 m wide area cannot start at 0.6 m with a 58° field of view (it is
    /// 0.67 m wide there), hence the long side along the view.
    pub fn wall() -> Self {
        let pose = CameraPose {
            position_mm: [0.0, 0.0, 70.0],
            yaw_deg: 0.0,
            pitch_deg: 2.0,
            roll_deg: 0.6,
        };
        let s = 1.15;
        let display = Display {
            width_px: 1024,
            height_px: 768,
            origin_mm: [-0.5 * 768.0 * s, 687.0],
            mm_per_px: s,
            u_axis: [0.0, 1.0],
            v_axis: [1.0, 0.0],
        };
        let mut rig = Self {
            name: "wall".into(),
            intrinsics: xtion_intrinsics(),
            pose,
            depth_unit_mm: 1.0,
            display,
            workspace: Vec::new(),
            surface: SurfaceExtent {
                x_min: -1500.0,
                x_max: 1500.0,
                y_min: -100.0,
                y_max: 2600.0,
            },
            // The floor, seen along the wall from the ceiling.
            background_mm: Some(2600.0),
            user_yaw_deg: -90.0,
            depth_range_mm: (600.0, 1900.0),
            targets_uv: None,
            relief: Relief::Flat,
            room: Room::default(),
        };
        rig.workspace = rig.visible_display(15.0);
        rig
    }

    /// Paper experiment 2 and 4.2 (TR-459 Sec. 4.1.2): a bench, the camera at the
    /// top edge of the display in near-ideal placement: 30 mm above the surface,
    /// optical axis 0.3° below parallel. Workspace 0.9 x 0.8 m at y = 1.0–1.8 m.
    ///
    /// The display is 1024x768 px at 1.0417 mm/px (1067 x 800 mm): u runs across
    /// (world -x), v away from the camera (world +y), covering the workspace.
    /// L runs from (0, 254.7) to (639, 252.5); τh = 14 rows (the zone reaches
    /// 25 mm above the surface at 1.0 m, 20 mm at 1.8 m).
    pub fn bench() -> Self {
        let pose = CameraPose {
            position_mm: [0.0, 0.0, 30.0],
            yaw_deg: 0.0,
            pitch_deg: 0.3,
            roll_deg: 0.2,
        };
        let s = 800.0 / 768.0;
        let display = Display {
            width_px: 1024,
            height_px: 768,
            origin_mm: [0.5 * 1024.0 * s, 1000.0],
            mm_per_px: s,
            u_axis: [-1.0, 0.0],
            v_axis: [0.0, 1.0],
        };
        Self {
            name: "bench".into(),
            intrinsics: xtion_intrinsics(),
            pose,
            depth_unit_mm: 1.0,
            display,
            workspace: vec![
                [-450.0, 1000.0],
                [450.0, 1000.0],
                [450.0, 1800.0],
                [-450.0, 1800.0],
            ],
            surface: SurfaceExtent {
                x_min: -800.0,
                x_max: 800.0,
                y_min: -50.0,
                y_max: 2200.0,
            },
            // A room wall behind the bench.
            background_mm: Some(3800.0),
            user_yaw_deg: -90.0,
            depth_range_mm: (1000.0, 1800.0),
            targets_uv: None,
            relief: Relief::Flat,
            room: Room::default(),
        }
    }

    /// The 16 points of the sensitivity experiment (TR-459 Sec. 4.2): the centres of
    /// a 4x4 grid of 195 mm cells (780 x 780 mm) centred on the workspace's
    /// bounding box, (x, y) mm, row by row from the near side.
    pub fn sensitivity_points(&self) -> Vec<[f32; 2]> {
        let (cx, cy) = self.workspace_centre();
        let mut pts = Vec::with_capacity(16);
        for j in 0..4 {
            for i in 0..4 {
                let x = cx + (i as f32 - 1.5) * 195.0;
                let y = cy + (j as f32 - 1.5) * 195.0;
                pts.push([x, y]);
            }
        }
        pts
    }

    /// Centre of the workspace's bounding box, (x, y) mm.
    pub fn workspace_centre(&self) -> (f32, f32) {
        let (x0, x1, y0, y1) = self.workspace_bounds();
        (0.5 * (x0 + x1), 0.5 * (y0 + y1))
    }

    /// Whether the surface point (x, y) is inside the workspace polygon.
    pub fn workspace_contains(&self, x: f32, y: f32) -> bool {
        polygon_contains(&self.workspace, x, y)
    }

    /// Image point (column, row) where the world point is seen, if in front of the camera.
    pub fn project_world(&self, p: [f32; 3]) -> Option<(f32, f32)> {
        let c = self.pose.cam_from_world(V3::from_f32(p));
        self.intrinsics
            .project(&Vector3::new(c.x as f32, c.y as f32, c.z as f32))
    }

    /// Camera depth (z along the optical axis, mm) of a world point.
    pub fn camera_depth(&self, p: [f32; 3]) -> f32 {
        self.pose.cam_from_world(V3::from_f32(p)).z as f32
    }

    /// The surface point (x, y) seen at image point (column, row), if the ray
    /// through it meets the plane z = 0 in front of the camera.
    pub fn pixel_to_surface(&self, col: f32, row: f32) -> Option<[f32; 2]> {
        let (xn, yn) = self.intrinsics.ray(col, row);
        let [r, d, f] = self.pose.axes();
        let dir = r * f64::from(xn) + d * f64::from(yn) + f;
        let c = self.pose.centre();
        if dir.z >= -1e-12 {
            return None;
        }
        let t = -c.z / dir.z;
        let p = c + dir * t;
        Some([p.x as f32, p.y as f32])
    }

    /// Two image points (column, row) on the horizon L: the line where fingertips
    /// touching the surface at the nearest workspace distance appear (the
    /// projection of the near edge of the workspace), evaluated at the first and
    /// last image columns. The zone Z is [`Rig::zone_rows`] rows above it.
    pub fn horizon_line(&self) -> [(f32, f32); 2] {
        let n = self.workspace.len();
        type Edge = ((f32, f32), (f32, f32), f32);
        let mut best: Option<Edge> = None;
        for i in 0..n {
            let (Some(a), Some(b)) = (self.workspace.get(i), self.workspace.get((i + 1) % n))
            else {
                continue;
            };
            let (Some(pa), Some(pb)) = (
                self.project_world([a[0], a[1], 0.0]),
                self.project_world([b[0], b[1], 0.0]),
            ) else {
                continue;
            };
            if (pb.0 - pa.0).abs() <= (pb.1 - pa.1).abs() {
                continue; // a side edge, not a near/far one
            }
            let mean_row = 0.5 * (pa.1 + pb.1);
            if best.is_none_or(|(_, _, m)| mean_row > m) {
                best = Some((pa, pb, mean_row));
            }
        }
        let w = f32::from(self.intrinsics.width) - 1.0;
        match best {
            Some((pa, pb, _)) => {
                let slope = (pb.1 - pa.1) / (pb.0 - pa.0);
                let at = |c: f32| pa.1 + slope * (c - pa.0);
                [(0.0, at(0.0)), (w, at(w))]
            }
            None => [(0.0, self.intrinsics.cy), (w, self.intrinsics.cy)],
        }
    }

    /// Row of the horizon L at image column `col`.
    pub fn horizon_row_at(&self, col: f32) -> f32 {
        let [(c0, r0), (c1, r1)] = self.horizon_line();
        r0 + (r1 - r0) * (col - c0) / (c1 - c0)
    }

    /// τh: rows above L that the zone needs to hold a touch anywhere in the
    /// workspace (the farthest contact rows) plus six rows of fingertip.
    pub fn zone_rows(&self) -> u16 {
        let mut max_above = 0.0f32;
        for [x, y] in self.workspace_samples(24) {
            if let Some((c, r)) = self.project_world([x, y, 0.0]) {
                max_above = max_above.max(self.horizon_row_at(c) - r);
            }
        }
        (max_above + ZONE_FINGER_ROWS)
            .ceil()
            .clamp(1.0, f32::from(self.intrinsics.height)) as u16
    }

    /// Points on the boundary and inside of the workspace polygon.
    pub(crate) fn workspace_samples(&self, per_edge: usize) -> Vec<[f32; 2]> {
        let n = self.workspace.len();
        let mut out = Vec::new();
        for i in 0..n {
            let (Some(a), Some(b)) = (self.workspace.get(i), self.workspace.get((i + 1) % n))
            else {
                continue;
            };
            for k in 0..per_edge {
                let t = k as f32 / per_edge as f32;
                out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            }
        }
        let (x0, x1, y0, y1) = self.workspace_bounds();
        for j in 0..=per_edge {
            for i in 0..=per_edge {
                let x = x0 + (x1 - x0) * i as f32 / per_edge as f32;
                let y = y0 + (y1 - y0) * j as f32 / per_edge as f32;
                if self.workspace_contains(x, y) {
                    out.push([x, y]);
                }
            }
        }
        out
    }

    /// Bounding box (x_min, x_max, y_min, y_max) of the workspace.
    pub fn workspace_bounds(&self) -> (f32, f32, f32, f32) {
        let mut b = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
        for p in &self.workspace {
            b = (b.0.min(p[0]), b.1.max(p[0]), b.2.min(p[1]), b.3.max(p[1]));
        }
        b
    }

    /// The display rectangle clipped to the part of the surface imaged at least
    /// `margin_px` columns inside the image.
    pub(crate) fn visible_display(&self, margin_px: f32) -> Vec<[f32; 2]> {
        let mut poly: Vec<[f32; 2]> = self.display.corners().to_vec();
        if signed_area(&poly) < 0.0 {
            poly.reverse();
        }
        let w = f32::from(self.intrinsics.width) - 1.0;
        let rows = [
            self.intrinsics.cy + 60.0,
            f32::from(self.intrinsics.height) - 1.0,
        ];
        let mid = self.pixel_to_surface(0.5 * w, rows[1]);
        for col in [margin_px, w - margin_px] {
            let (Some(a), Some(b), Some(m)) = (
                self.pixel_to_surface(col, rows[0]),
                self.pixel_to_surface(col, rows[1]),
                mid,
            ) else {
                continue;
            };
            let side = cross2(a, b, m);
            poly = clip_half_plane(&poly, a, b, side);
        }
        poly
    }
}

fn cross2(a: [f32; 2], b: [f32; 2], p: [f32; 2]) -> f32 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// Sutherland–Hodgman: keeps the part of `poly` on the side of line a→b where
/// `cross2` has the sign of `side`.
fn clip_half_plane(poly: &[[f32; 2]], a: [f32; 2], b: [f32; 2], side: f32) -> Vec<[f32; 2]> {
    let inside = |p: [f32; 2]| cross2(a, b, p) * side >= 0.0;
    let mut out = Vec::with_capacity(poly.len() + 2);
    let n = poly.len();
    for i in 0..n {
        let (Some(&p), Some(&q)) = (poly.get(i), poly.get((i + 1) % n)) else {
            continue;
        };
        let (ip, iq) = (inside(p), inside(q));
        if ip {
            out.push(p);
        }
        if ip != iq {
            let (dp, dq) = (cross2(a, b, p), cross2(a, b, q));
            let t = dp / (dp - dq);
            out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
        }
    }
    out
}

fn signed_area(poly: &[[f32; 2]]) -> f32 {
    let n = poly.len();
    let mut s = 0.0;
    for i in 0..n {
        if let (Some(a), Some(b)) = (poly.get(i), poly.get((i + 1) % n)) {
            s += a[0] * b[1] - b[0] * a[1];
        }
    }
    0.5 * s
}

pub(crate) fn polygon_contains(poly: &[[f32; 2]], x: f32, y: f32) -> bool {
    let n = poly.len();
    let mut inside = false;
    for i in 0..n {
        let (Some(a), Some(b)) = (poly.get(i), poly.get((i + 1) % n)) else {
            continue;
        };
        if (a[1] > y) != (b[1] > y) {
            let xc = a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if x < xc {
                inside = !inside;
            }
        }
    }
    inside
}
