//! Randomised rigs and sessions: real rooms, not one simulator.
//!
//! Every preset rig ([`Rig::bench`], [`Rig::wall`], [`crate::surface_rig`])
//! is one kind of world. These generators draw a new one per seed — the room
//! around the surface (floor and a wall past the table's edges, the table's
//! side faces, a box, a mug and a cable lying on it), the camera's
//! placement, the surface's shape, the sensor (Kinect v1 / Xtion or a
//! D4xx-like stereo camera, with spatially correlated noise, depth-offset
//! jitter, dropout clusters and flying pixels; [`crate::sensor`]) and the
//! hands (a closed hand pointing one finger, open hands with 1–5 fingers,
//! the thumb; fingertips 14–20 mm thick; fingers 30–70° to the surface;
//! several hands at once; taps at 80 and 120 a minute, double taps, fast
//! drags).
//!
//! Every parameter is drawn from the seed; the same seed gives the same rig
//! and the same frames. Nothing here changes the presets or their scenarios.

use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

use crate::hand::HandShape;
use crate::math::mix64;
use crate::relief::{Relief, SurfaceExtent};
use crate::render::{Disparity, EdgeMix, Grazing, Noise};
use crate::rig::{xtion_intrinsics, CameraPose, Display, Rig};
use crate::room::{Object, Room};
use crate::scenario::{Ease, Pose, Scenario, Script, FPS};
use crate::sensor::SensorExtra;
use crate::surface::SurfaceKind;

/// Fingertip radii of the randomised hands, mm (fingertips 14–20 mm thick).
pub const TIP_RADIUS_MM: core::ops::Range<f32> = 7.0..10.0;

/// A randomised rig: the rig with its room, its sensor model and what was
/// drawn, in words.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomRig {
    /// The rig (camera, display, workspace, surface, room).
    pub rig: Rig,
    /// The renderer's sensor model.
    pub noise: Noise,
    /// The sensor effects after it (`None`: off).
    pub extra: Option<SensorExtra>,
    /// The surface type (surface method), `None` for a lateral rig.
    pub kind: Option<SurfaceKind>,
    /// The seed it was drawn from.
    pub seed: u64,
    /// What was drawn, one line.
    pub description: String,
}

impl RandomRig {
    /// The same rig without some of what makes it hard, for finding out
    /// what does: `room` (no floor, walls or table sides, the table as large
    /// as the view), `objects` (nothing on the table), `noise` (the preset
    /// sensor model, [`Noise::default`], and no extra effects).
    pub fn without(mut self, what: &[&str]) -> Self {
        if what.contains(&"room") {
            self.rig.room.planes.clear();
            self.rig.room.table_thickness_mm = 0.0;
            let s = &mut self.rig.surface;
            let y_min = s.y_min;
            (s.x_min, s.x_max, s.y_min, s.y_max) = (
                s.x_min.min(-4000.0),
                s.x_max.max(4000.0),
                s.y_min.min(-4000.0),
                s.y_max.max(6000.0),
            );
            if self.kind.is_none() {
                // The lateral rig: the surface from the camera on.
                s.y_min = y_min;
            }
        }
        if what.contains(&"objects") {
            self.rig.room.objects.clear();
        }
        if what.contains(&"noise") {
            self.noise = Noise::default();
            self.extra = None;
        }
        if !what.is_empty() {
            self.description += &format!(" (without {})", what.join(", "));
        }
        self
    }
}

/// Which sensor a rig has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorKind {
    /// Kinect v1 / Xtion: structured light, disparity in 1/8 px.
    Kinect,
    /// A D4xx-like active stereo camera: finer subpixel disparity.
    Stereo,
}

fn rng_for(seed: u64, salt: u64) -> SmallRng {
    SmallRng::seed_from_u64(mix64(seed ^ mix64(0xA11D_0000 + salt)))
}

/// Draws the sensor: its renderer model and the extra effects.
fn random_sensor(rng: &mut SmallRng, seed: u64) -> (Noise, SensorExtra, SensorKind) {
    let kind = if rng.gen_bool(0.5) {
        SensorKind::Kinect
    } else {
        SensorKind::Stereo
    };
    let (baseline, focal, step) = match kind {
        SensorKind::Kinect => (75.0, 580.0, 0.125),
        SensorKind::Stereo => (rng.gen_range(50.0..55.0), 580.0, 1.0 / 32.0),
    };
    let disparity = Disparity {
        baseline_mm: baseline,
        focal_px: focal,
        step_px: step,
    };
    let noise = Noise {
        sigma_per_mm: rng.gen_range(0.8e-6..2.2e-6),
        // Quantised after the extra effects instead.
        disparity: None,
        dropout: rng.gen_range(0.002..0.03),
        grazing: Some(Grazing {
            start_deg: rng.gen_range(68.0..78.0),
            end_deg: rng.gen_range(79.0..84.0),
            leak: rng.gen_range(0.0..1e-3),
        }),
        edges: Some(EdgeMix {
            threshold_mm: 20.0,
            drop: rng.gen_range(0.2..0.5),
            flying: rng.gen_range(0.2..0.5),
        }),
        projector_offset_mm: Some(baseline),
        range_mm: match kind {
            SensorKind::Kinect => (450.0, 5000.0),
            SensorKind::Stereo => (280.0, 6000.0),
        },
    };
    let extra = SensorExtra {
        baseline_focal: baseline * focal,
        correlated_px: rng.gen_range(0.02..0.10),
        fixed_px: rng.gen_range(0.0..0.05),
        block_px: rng.gen_range(5.0..12.0),
        offset_px: rng.gen_range(0.005..0.04),
        disparity: Some(disparity),
        clusters: rng.gen_range(0.0..25.0),
        cluster_radius_px: (1.5, rng.gen_range(3.0..8.0)),
        flying: rng.gen_range(0.1..0.5),
        edge_drop: rng.gen_range(0.05..0.3),
        edge_mm: 30.0,
        seed: mix64(seed ^ 0xF1ED),
    };
    (noise, extra, kind)
}

/// The relief of a surface type, its size drawn from the seed, lowest or
/// highest near (cx, cy).
fn random_relief(kind: SurfaceKind, rng: &mut SmallRng, c: [f32; 2]) -> Relief {
    let mut jitter = || rng.gen_range(-60.0f32..60.0);
    let centre = [c[0] + jitter(), c[1] + jitter()];
    match kind {
        SurfaceKind::Flat => Relief::Flat,
        SurfaceKind::Curved => Relief::Cylinder {
            radius_mm: rng.gen_range(550.0..1100.0),
            centre_x: centre[0],
        },
        SurfaceKind::Concave => Relief::Bowl {
            radius_mm: rng.gen_range(750.0..1500.0),
            centre,
        },
        SurfaceKind::Convex => Relief::Dome {
            radius_mm: rng.gen_range(750.0..1500.0),
            centre,
        },
        SurfaceKind::Bumpy => Relief::Bricks {
            amplitude_mm: rng.gen_range(2.5..6.0),
            size_mm: [rng.gen_range(180.0..280.0), rng.gen_range(90.0..140.0)],
        },
    }
}

/// Lowest height of a relief over a rectangle (sampled), mm.
fn lowest(relief: &Relief, s: &SurfaceExtent) -> f32 {
    let mut lo = 0.0f32;
    for j in 0..=16 {
        for i in 0..=16 {
            let x = s.x_min + (s.x_max - s.x_min) * i as f32 / 16.0;
            let y = s.y_min + (s.y_max - s.y_min) * j as f32 / 16.0;
            lo = lo.min(relief.height(x, y));
        }
    }
    lo
}

/// Objects lying on the table outside `keep_out` (x0, x1, y0, y1, the
/// workspace grown), within `table`: 0–3 of a box, a mug and a cable.
fn random_objects(
    rng: &mut SmallRng,
    table: &SurfaceExtent,
    keep_out: (f32, f32, f32, f32),
) -> Vec<Object> {
    let mut out = Vec::new();
    let (kx0, kx1, ky0, ky1) = keep_out;
    // A point on the table outside the keep-out rectangle, `r` from both.
    let spot = |rng: &mut SmallRng, r: f32| -> Option<[f32; 2]> {
        for _ in 0..60 {
            let x = rng.gen_range(table.x_min + r..(table.x_max - r).max(table.x_min + r + 1.0));
            let y = rng.gen_range(table.y_min + r..(table.y_max - r).max(table.y_min + r + 1.0));
            let outside = x < kx0 - r || x > kx1 + r || y < ky0 - r || y > ky1 + r;
            if outside {
                return Some([x, y]);
            }
        }
        None
    };
    if rng.gen_bool(0.5) {
        let size: [f32; 3] = [
            rng.gen_range(40.0..110.0),
            rng.gen_range(30.0..80.0),
            rng.gen_range(20.0..90.0),
        ];
        if let Some(c) = spot(rng, size[0].max(size[1])) {
            out.push(Object::Box {
                centre: c,
                size,
                yaw_deg: rng.gen_range(0.0..180.0),
            });
        }
    }
    if rng.gen_bool(0.5) {
        let r = rng.gen_range(36.0..48.0);
        if let Some(c) = spot(rng, r) {
            out.push(Object::Mug {
                centre: c,
                radius_mm: r,
                height_mm: rng.gen_range(80.0..110.0),
            });
        }
    }
    if rng.gen_bool(0.5) {
        if let Some(mut p) = spot(rng, 10.0) {
            let mut a: f32 = rng.gen_range(0.0..std::f32::consts::TAU);
            let mut points = vec![p];
            for _ in 0..rng.gen_range(6..14) {
                a += rng.gen_range(-0.6..0.6);
                let step = rng.gen_range(25.0..45.0);
                let q = [p[0] + step * a.cos(), p[1] + step * a.sin()];
                if !table.contains(q[0], q[1]) {
                    break;
                }
                points.push(q);
                p = q;
            }
            if points.len() >= 2 {
                out.push(Object::Cable {
                    points,
                    radius_mm: rng.gen_range(2.0..4.5),
                });
            }
        }
    }
    out
}

fn inside_image(rig: &Rig, p: [f32; 3], margin: f32) -> bool {
    let (w, h) = (
        f32::from(rig.intrinsics.width),
        f32::from(rig.intrinsics.height),
    );
    rig.project_world(p).is_some_and(|(c, r)| {
        c >= margin && r >= margin && c <= w - 1.0 - margin && r <= h - 1.0 - margin
    })
}

/// Table corners (x, y) of an extent.
fn corners(s: &SurfaceExtent) -> [[f32; 2]; 4] {
    [
        [s.x_min, s.y_min],
        [s.x_max, s.y_min],
        [s.x_max, s.y_max],
        [s.x_min, s.y_max],
    ]
}

/// How many of the table's corners the camera sees (past them: the floor).
pub fn table_corners_in_view(rig: &Rig) -> usize {
    corners(&rig.surface)
        .iter()
        .filter(|c| inside_image(rig, [c[0], c[1], rig.relief.height(c[0], c[1])], 0.0))
        .count()
}

/// A randomised surface-method rig of `kind`: the camera 0.7–1.5 m from the
/// workspace centre, 0–40° off vertical, from any side, rolled ±3°; a
/// 360–600 x 260–440 mm workspace (1 mm display pixels) that the camera
/// sees whole; a table 30–250 mm larger on each side, with the floor
/// 650–800 mm below it visible past (usually) two or more of its corners, a
/// wall, its side faces, and 0–3 objects on it outside the workspace.
pub fn random_surface_rig(kind: SurfaceKind, seed: u64) -> RandomRig {
    let mut rng = rng_for(seed, 1 + kind as u64);
    let (noise, extra, sensor) = random_sensor(&mut rng, seed ^ kind as u64);
    let dist = rng.gen_range(700.0f32..1500.0);
    let tilt = rng.gen_range(0.0f32..40.0);
    let azimuth = rng.gen_range(0.0f32..360.0);
    let roll = rng.gen_range(-3.0f32..3.0);
    let aim = [rng.gen_range(-30.0f32..30.0), rng.gen_range(-30.0f32..30.0)];
    let mut hw = rng.gen_range(180.0f32..300.0);
    let mut hh = rng.gen_range(130.0f32..220.0);
    let (sa, ca) = azimuth.to_radians().sin_cos();
    let (st, ct) = tilt.to_radians().sin_cos();
    let pose = CameraPose {
        position_mm: [aim[0] - dist * st * ca, aim[1] - dist * st * sa, dist * ct],
        yaw_deg: azimuth - 90.0,
        pitch_deg: 90.0 - tilt,
        roll_deg: roll,
    };
    // The user stands at one side of the table.
    let user_yaw = 90.0 * rng.gen_range(0..4) as f32 + rng.gen_range(-20.0..20.0);
    let relief = random_relief(kind, &mut rng, [0.0, 0.0]);
    let mut rig = Rig {
        name: format!("{}-random-{seed}", kind.name()),
        intrinsics: xtion_intrinsics(),
        pose,
        depth_unit_mm: 1.0,
        display: Display {
            width_px: 1,
            height_px: 1,
            origin_mm: [0.0, 0.0],
            mm_per_px: 1.0,
            u_axis: [1.0, 0.0],
            v_axis: [0.0, 1.0],
        },
        workspace: Vec::new(),
        surface: SurfaceExtent {
            x_min: -1.0,
            x_max: 1.0,
            y_min: -1.0,
            y_max: 1.0,
        },
        background_mm: None,
        user_yaw_deg: user_yaw,
        depth_range_mm: (400.0, 2500.0),
        targets_uv: None,
        relief,
        room: Room::default(),
    };
    // The workspace must be seen whole: shrink it until it is.
    for _ in 0..30 {
        let ws = [[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]];
        if ws
            .iter()
            .all(|p| inside_image(&rig, [p[0], p[1], relief.height(p[0], p[1])], 12.0))
        {
            break;
        }
        hw *= 0.93;
        hh *= 0.93;
    }
    let (hw, hh) = (hw.round(), hh.round());
    rig.display = Display {
        width_px: (2.0 * hw) as u16,
        height_px: (2.0 * hh) as u16,
        origin_mm: [-hw, -hh],
        mm_per_px: 1.0,
        u_axis: [1.0, 0.0],
        v_axis: [0.0, 1.0],
    };
    rig.workspace = vec![[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]];
    // Margins: prefer tables whose edges (and the floor past them) are seen.
    let mut best: Option<(usize, SurfaceExtent)> = None;
    for _ in 0..24 {
        let ext = SurfaceExtent {
            x_min: -hw - rng.gen_range(30.0..250.0),
            x_max: hw + rng.gen_range(30.0..250.0),
            y_min: -hh - rng.gen_range(30.0..250.0),
            y_max: hh + rng.gen_range(30.0..250.0),
        };
        rig.surface = ext;
        let seen = table_corners_in_view(&rig);
        if best.is_none_or(|(b, _)| seen > b) {
            best = Some((seen, ext));
        }
        if seen >= 2 {
            break;
        }
    }
    if let Some((_, ext)) = best {
        rig.surface = ext;
    }
    let s = rig.surface;
    let floor = lowest(&relief, &s) - rng.gen_range(650.0..800.0);
    let mut planes = vec![[0.0, 0.0, 1.0, -floor]];
    // A wall behind one side of the table, 0.2–1.5 m past its edge.
    let side = rng.gen_range(0..4);
    let gap = rng.gen_range(200.0..1500.0);
    planes.push(match side {
        0 => [-1.0, 0.0, 0.0, s.x_max + gap],
        1 => [1.0, 0.0, 0.0, -(s.x_min - gap)],
        2 => [0.0, -1.0, 0.0, s.y_max + gap],
        _ => [0.0, 1.0, 0.0, -(s.y_min - gap)],
    });
    let objects = random_objects(&mut rng, &s, (-hw - 25.0, hw + 25.0, -hh - 25.0, hh + 25.0));
    rig.room = Room {
        planes,
        table_thickness_mm: rng.gen_range(18.0..45.0),
        objects,
    };
    let description = format!(
        "{} surface, {:?} sensor, camera {:.0} mm away {:.0}° off vertical from azimuth {:.0}°, roll {:.1}°; fingers pointing at yaw {:.0}°; workspace {:.0} x {:.0} mm; table corners in view {}; floor {:.0} mm below; {} objects",
        kind.name(),
        sensor,
        dist,
        tilt,
        azimuth,
        roll,
        user_yaw,
        2.0 * hw,
        2.0 * hh,
        table_corners_in_view(&rig),
        -floor,
        rig.room.objects.len()
    );
    RandomRig {
        rig,
        noise,
        extra: Some(extra),
        kind: Some(kind),
        seed,
        description,
    }
}

/// A randomised lateral rig: the camera at the table's near edge 20–70 mm
/// above it, pitched 0–2° down, yawed ±3°, rolled ±1°; a 1024x768 display
/// of 0.8–1.15 mm pixels whose near edge is 0.55–1.0 m away (the workspace:
/// the part the camera sees, 15 px inside the image); the table's far edge
/// 30–500 mm past the display, then a wall 0–1.5 m further and maybe side
/// walls; 0–3 objects on the table outside the workspace.
pub fn random_lateral_rig(seed: u64) -> RandomRig {
    let mut rng = rng_for(seed, 100);
    let (noise, extra, sensor) = random_sensor(&mut rng, seed ^ 0x1A7);
    let height = rng.gen_range(20.0f32..70.0);
    let pose = CameraPose {
        position_mm: [rng.gen_range(-20.0..20.0), 0.0, height],
        yaw_deg: rng.gen_range(-3.0..3.0),
        pitch_deg: rng.gen_range(0.0..2.0),
        roll_deg: rng.gen_range(-1.0..1.0),
    };
    let s = rng.gen_range(0.8f32..1.15);
    let near = rng.gen_range(550.0f32..1000.0);
    let display = Display {
        width_px: 1024,
        height_px: 768,
        origin_mm: [0.5 * 1024.0 * s, near],
        mm_per_px: s,
        u_axis: [-1.0, 0.0],
        v_axis: [0.0, 1.0],
    };
    let far = near + 768.0 * s;
    let half = 0.5 * 1024.0 * s;
    let surface = SurfaceExtent {
        x_min: -half - rng.gen_range(50.0..600.0),
        x_max: half + rng.gen_range(50.0..600.0),
        y_min: -rng.gen_range(10.0..60.0),
        y_max: far + rng.gen_range(30.0..500.0),
    };
    let mut rig = Rig {
        name: format!("lateral-random-{seed}"),
        intrinsics: xtion_intrinsics(),
        pose,
        depth_unit_mm: 1.0,
        display,
        workspace: Vec::new(),
        surface,
        background_mm: None,
        user_yaw_deg: -90.0 + rng.gen_range(-15.0..15.0),
        depth_range_mm: (near - 100.0, far + 150.0),
        targets_uv: None,
        relief: Relief::Flat,
        room: Room::default(),
    };
    rig.workspace = rig.visible_display(15.0);
    let (x0, x1, y0, y1) = rig.workspace_bounds();
    let floor = -rng.gen_range(650.0f32..800.0);
    let mut planes = vec![
        [0.0, 0.0, 1.0, -floor],
        [0.0, -1.0, 0.0, surface.y_max + rng.gen_range(0.0..1500.0)],
    ];
    if rng.gen_bool(0.5) {
        planes.push([-1.0, 0.0, 0.0, surface.x_max + rng.gen_range(0.0..1200.0)]);
    }
    if rng.gen_bool(0.5) {
        planes.push([1.0, 0.0, 0.0, -(surface.x_min - rng.gen_range(0.0..1200.0))]);
    }
    let objects = random_objects(&mut rng, &surface, (x0 - 40.0, x1 + 40.0, -1e4, y1 + 40.0));
    rig.room = Room {
        planes,
        table_thickness_mm: rng.gen_range(18.0..45.0),
        objects,
    };
    let _ = y0;
    let description = format!(
        "lateral, {:?} sensor, camera {:.0} mm up, pitch {:.2}°, yaw {:.2}°, roll {:.2}°; display {:.0} x {:.0} mm from {:.0} mm; table to {:.0} mm; {} objects",
        sensor,
        height,
        rig.pose.pitch_deg,
        rig.pose.yaw_deg,
        rig.pose.roll_deg,
        1024.0 * s,
        768.0 * s,
        near,
        surface.y_max,
        rig.room.objects.len()
    );
    RandomRig {
        rig,
        noise,
        extra: Some(extra),
        kind: None,
        seed,
        description,
    }
}

/// A hand of the randomised sessions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HandStyle {
    /// A closed hand pointing one finger.
    Closed,
    /// An open hand with this many extended fingers (1–5).
    Open(u8),
    /// The thumb pointing (a short, thick finger; the others curled).
    Thumb,
}

/// A random adult hand with a 14–20 mm fingertip, and its style.
fn random_shape(rng: &mut SmallRng, style: HandStyle) -> HandShape {
    let mut shape = HandShape::random(rng);
    shape.tip_radius_mm = rng.gen_range(TIP_RADIUS_MM);
    shape.base_radius_mm = shape.tip_radius_mm + rng.gen_range(1.0..2.5);
    if style == HandStyle::Thumb {
        shape.finger_length_mm = rng.gen_range(50.0..62.0);
        shape.tip_radius_mm = rng.gen_range(8.5..10.0);
        shape.base_radius_mm = shape.tip_radius_mm + rng.gen_range(1.0..2.0);
    }
    shape
}

/// A track of `style`; `spacing` for open hands.
fn styled_track(s: &mut Script, style: HandStyle) -> crate::scenario::Track {
    let shape = random_shape(&mut s.rng, style);
    match style {
        HandStyle::Closed | HandStyle::Thumb => s.track(shape, 0, 1, 0.0),
        HandStyle::Open(n) => {
            let spacing = s.rng.gen_range(24.0..34.0);
            let mut t = s.track(shape, 0, usize::from(n.clamp(1, 5)), spacing);
            t.curled = n < 5;
            t
        }
    }
}

fn random_style(s: &mut Script) -> HandStyle {
    match s.rng.gen_range(0..20) {
        0..=8 => HandStyle::Closed,
        9..=16 => HandStyle::Open(s.rng.gen_range(1..=5)),
        _ => HandStyle::Thumb,
    }
}

fn secs(x: f64) -> u32 {
    (x * f64::from(FPS)).round().max(1.0) as u32
}

/// Applies the rig's sensor to a scenario built on its rig.
fn finish(r: &RandomRig, scen: Scenario) -> Scenario {
    scen.with_noise(r.noise).with_extra(r.extra)
}

/// The calibration session a user records with a randomised rig:
/// `empty_frames` frames of the empty surface (the room and the objects in
/// view), then one touch held 20 frames on each of the 9 targets (a 3x3
/// grid at 15, 50 and 85 % of the display), by a closed hand pointing one
/// 14–20 mm finger 30–70° to the surface, lifted about 70 mm between them.
pub fn random_surface_calibration(r: &RandomRig, empty_frames: u32, seed: u64) -> Scenario {
    let mut s = Script::new(r.rig.clone(), seed, 0xCA1_0001);
    s.frame = empty_frames;
    let shape = random_shape(&mut s.rng, HandStyle::Closed);
    let base_yaw = s.random_yaw(20.0);
    let base_pitch: f64 = s.rng.gen_range(30.0..70.0);
    let mut k = 0;
    for fv in [0.15, 0.5, 0.85] {
        for fu in [0.15, 0.5, 0.85] {
            let (x, y) = s.display_xy(fu, fv);
            let pose = Pose {
                x,
                y,
                h: 0.0,
                yaw: base_yaw + s.rng.gen_range(-10.0..10.0),
                pitch: (base_pitch + s.rng.gen_range(-8.0..8.0)).clamp(30.0, 70.0),
            };
            let lift = s.rng.gen_range(62.0..78.0);
            let mut t = s.track(shape, 0, 1, 0.0);
            t.key(s.frame + 4, pose.with_h(lift), Ease::Smooth);
            t.then(10, pose, Ease::Linear);
            let hs = t.end();
            t.then(19, pose, Ease::Smooth);
            let he = t.end();
            t.then(10, pose.with_h(lift), Ease::Smooth);
            s.push_target(hs, he, x, y, 0.0, k);
            k += 1;
            s.frame = t.end() + 1;
            s.tracks.push(t);
        }
    }
    let name = format!("calibration-{}", r.rig.name);
    finish(r, s.finish(&name, seed, 4))
}

/// The lateral calibration session with a randomised rig: `empty_frames`
/// empty frames, then 13 targets held 20 frames each (a 3x3 grid at 10, 50
/// and 90 % of the workspace's bounding box plus four at 30/70 %, pulled
/// inside the workspace), lifted 60–80 mm between them, by a closed hand
/// pointing one 14–20 mm finger 30–70° to the surface.
pub fn random_lateral_calibration(r: &RandomRig, empty_frames: u32, seed: u64) -> Scenario {
    let mut s = Script::new(r.rig.clone(), seed, 0xCA1_0002);
    s.frame = empty_frames;
    let mut fr: Vec<(f64, f64)> = Vec::new();
    for fv in [0.1, 0.5, 0.9] {
        for fu in [0.1, 0.5, 0.9] {
            fr.push((fu, fv));
        }
    }
    fr.extend([(0.3, 0.3), (0.7, 0.3), (0.7, 0.7), (0.3, 0.7)]);
    held_targets(&mut s, &fr, 60.0..80.0, 10);
    let name = format!("calibration-{}", r.rig.name);
    finish(r, s.finish(&name, seed, 4))
}

/// A point at fractions (fu, fv) of the workspace's bounding box, pulled
/// towards its centre until inside the workspace.
fn workspace_point(rig: &Rig, fu: f64, fv: f64) -> (f64, f64) {
    let (x0, x1, y0, y1) = rig.workspace_bounds();
    let (cx, cy) = rig.workspace_centre();
    let (mut x, mut y) = (
        f64::from(x0) + fu * f64::from(x1 - x0),
        f64::from(y0) + fv * f64::from(y1 - y0),
    );
    for _ in 0..30 {
        if rig.workspace_contains(x as f32, y as f32) {
            break;
        }
        x = 0.85 * x + 0.15 * f64::from(cx);
        y = 0.85 * y + 0.15 * f64::from(cy);
    }
    (x, y)
}

/// One touch held 20 frames on each point (fractions of the workspace's
/// bounding box), by one closed hand, lifted `lift` mm between them.
fn held_targets(s: &mut Script, fr: &[(f64, f64)], lift: core::ops::Range<f64>, descend: u32) {
    let shape = random_shape(&mut s.rng, HandStyle::Closed);
    let base_yaw = s.random_yaw(20.0);
    let base_pitch: f64 = s.rng.gen_range(30.0..70.0);
    for (k, &(fu, fv)) in fr.iter().enumerate() {
        let (x, y) = workspace_point(&s.rig, fu, fv);
        let pose = Pose {
            x,
            y,
            h: 0.0,
            yaw: base_yaw + s.rng.gen_range(-10.0..10.0),
            pitch: (base_pitch + s.rng.gen_range(-8.0..8.0)).clamp(30.0, 70.0),
        };
        let up = s.rng.gen_range(lift.clone());
        let mut t = s.track(shape, 0, 1, 0.0);
        t.key(s.frame + 4, pose.with_h(up), Ease::Smooth);
        t.then(descend, pose, Ease::Linear);
        let hs = t.end();
        t.then(19, pose, Ease::Smooth);
        let he = t.end();
        t.then(descend, pose.with_h(up), Ease::Smooth);
        s.push_target(hs, he, x, y, 0.0, k as u32);
        s.frame = t.end() + 1;
        s.tracks.push(t);
    }
}

/// Touches held 20 frames on an `nu` x `nv` grid of targets at 10–90 % of
/// the display (of the workspace's bounding box for lateral rigs, whose
/// display corners may lie outside the view), a closed hand pointing one
/// 14–20 mm finger, lifted 45–70 mm between them: the localisation test.
pub fn random_targets(r: &RandomRig, nu: u32, nv: u32, seed: u64) -> Scenario {
    let mut s = Script::new(r.rig.clone(), seed, 0x7A6_0001);
    let mut fr = Vec::new();
    for j in 0..nv {
        for i in 0..nu {
            fr.push((
                0.1 + 0.8 * f64::from(i) / f64::from((nu - 1).max(1)),
                0.1 + 0.8 * f64::from(j) / f64::from((nv - 1).max(1)),
            ));
        }
    }
    held_targets(&mut s, &fr, 45.0..70.0, 8);
    let name = format!("targets-{}", r.rig.name);
    finish(r, s.finish(&name, seed, 4))
}

/// The sensitivity protocol (TR-459 Sec. 4.2) on a randomised rig: at each
/// of 16 points (a 4x4 grid at 20–80 % of the workspace's bounding box,
/// pulled inside it) the finger comes down and is held 10 frames at each
/// of `heights_mm` from the highest down, 3 frames between heights, then
/// leaves. One target span per hold, with its height.
pub fn random_sensitivity(r: &RandomRig, heights_mm: &[f32], seed: u64) -> Scenario {
    let mut s = Script::new(r.rig.clone(), seed, 0x5E7_0001);
    let shape = random_shape(&mut s.rng, HandStyle::Closed);
    let base_yaw = s.random_yaw(20.0);
    let base_pitch: f64 = s.rng.gen_range(30.0..70.0);
    let mut heights: Vec<f64> = heights_mm.iter().map(|&h| f64::from(h)).collect();
    heights.sort_by(|a, b| b.total_cmp(a));
    let mut k = 0;
    for j in 0..4 {
        for i in 0..4 {
            let (x, y) =
                workspace_point(&s.rig, 0.2 + 0.2 * f64::from(i), 0.2 + 0.2 * f64::from(j));
            let pose = Pose {
                x,
                y,
                h: 60.0,
                yaw: base_yaw + s.rng.gen_range(-10.0..10.0),
                pitch: (base_pitch + s.rng.gen_range(-7.0..7.0)).clamp(30.0, 70.0),
            };
            let mut t = s.track(shape, 0, 1, 0.0);
            t.key(s.frame + 4, pose, Ease::Smooth);
            for (n, &h) in heights.iter().enumerate() {
                t.then(if n == 0 { 12 } else { 3 }, pose.with_h(h), Ease::Smooth);
                let hs = t.end();
                t.then(9, pose.with_h(h), Ease::Linear);
                s.push_target(hs, t.end(), x, y, h, k);
            }
            t.then(10, pose.with_h(70.0), Ease::Smooth);
            k += 1;
            s.frame = t.end() + 1;
            s.tracks.push(t);
        }
    }
    let name = format!("sensitivity-{}", r.rig.name);
    finish(r, s.finish(&name, seed, 4))
}

/// What a span of a randomised session is, for scoring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SessionPart {
    /// What the hand does.
    pub kind: PartKind,
    /// First and last frame.
    pub frames: (u32, u32),
    /// Finger ids of its hand(s): first and last (inclusive).
    pub fingers: (u32, u32),
}

/// Kinds of [`SessionPart`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PartKind {
    /// Taps at `per_min` a minute, the finger lifted `lift_mm` between them.
    Taps {
        /// Taps per minute.
        per_min: f32,
        /// Lift between taps, mm.
        lift_mm: f32,
        /// Number of taps.
        count: u32,
    },
    /// Two quick taps.
    DoubleTap,
    /// A fast drag.
    FastDrag {
        /// Speed, mm/s.
        speed_mm_s: f32,
    },
    /// Touches and slides by one hand.
    Touch,
    /// Hovering 10–40 mm up.
    Hover,
    /// Two hands at once.
    TwoHands,
}

/// A randomised session of about `duration_s` seconds on the rig: touches
/// and slides by hands of every style, hovers 10–40 mm up, tap trains at 80
/// and 120 a minute lifting 1–2 cm or 7–8 cm, double taps, fast drags
/// (300–800 mm/s), and two hands at once; with what each span is.
pub fn random_session(r: &RandomRig, duration_s: f32, seed: u64) -> (Scenario, Vec<SessionPart>) {
    let mut s = Script::new(r.rig.clone(), seed, 0x5E55_0001);
    let total = secs(f64::from(duration_s.max(0.0)));
    let mut parts = Vec::new();
    let mut cycle = 0u32;
    while s.frame < total {
        let first_finger = s.next_finger_id();
        let start = s.frame;
        let kind = match cycle % 7 {
            0 => touch_part(&mut s),
            1 => taps_part(&mut s, 0),
            2 => hover_part(&mut s),
            3 => double_tap_part(&mut s),
            4 => taps_part(&mut s, 1 + (cycle / 7) % 3),
            5 => fast_drag_part(&mut s),
            _ => two_hands_part(&mut s),
        };
        cycle += 1;
        parts.push(SessionPart {
            kind,
            frames: (start, s.frame),
            fingers: (first_finger, s.next_finger_id().saturating_sub(1)),
        });
        s.frame += s.rng.gen_range(3..12);
    }
    let name = format!("session-{}", r.rig.name);
    (finish(r, s.finish(&name, seed, 0)), parts)
}

fn start_pose(s: &mut Script, h: f64) -> Pose {
    let (x, y) = s.random_point();
    let (cx, cy) = s.rig.workspace_centre();
    Pose {
        x: 0.7 * x + 0.3 * f64::from(cx),
        y: 0.7 * y + 0.3 * f64::from(cy),
        h,
        yaw: s.random_yaw(25.0),
        pitch: s.random_pitch(),
    }
}

fn touch_part(s: &mut Script) -> PartKind {
    let style = random_style(s);
    let mut t = styled_track(s, style);
    let h = s.rng.gen_range(50.0..70.0);
    let mut pose = start_pose(s, h);
    t.key(s.frame, pose, Ease::Smooth);
    pose = pose.with_h(0.0);
    t.then(s.rng.gen_range(8..14), pose, Ease::Linear);
    let dur = s.rng.gen_range(0.5..1.5);
    let speed = s.rng.gen_range(30.0..200.0);
    let (nx, ny) = s.random_step(pose.x, pose.y, speed * dur);
    pose = pose.at(nx, ny);
    t.then(secs(dur), pose, Ease::Linear);
    t.then(s.rng.gen_range(8..14), pose.with_h(80.0), Ease::Smooth);
    s.frame = t.end() + 1;
    s.tracks.push(t);
    PartKind::Touch
}

fn taps_part(s: &mut Script, variant: u32) -> PartKind {
    // Variant 0: 120 a minute lifting 1–2 cm (the figure the evaluation
    // reports); then 80 lifting 1–2 cm, 120 lifting 7–8 cm, 80 lifting 7–8 cm.
    let per_min = if variant.is_multiple_of(2) {
        120.0
    } else {
        80.0
    };
    let lift = if (variant / 2).is_multiple_of(2) {
        s.rng.gen_range(10.0..20.0)
    } else {
        s.rng.gen_range(70.0..80.0)
    };
    let count = s.rng.gen_range(4..8u32);
    let style = if s.rng.gen_bool(0.7) {
        HandStyle::Closed
    } else {
        HandStyle::Open(1)
    };
    let mut t = styled_track(s, style);
    let pose = start_pose(s, lift);
    let period = 60.0 * f64::from(FPS) / per_min;
    let contact = s.rng.gen_range(3..6u32);
    let t0 = s.frame;
    t.key(t0, pose.with_h(lift), Ease::Smooth);
    for k in 0..count {
        let base = t0 + (f64::from(k) * period).round() as u32;
        let travel = ((period - f64::from(contact)) / 2.0).max(2.0);
        let down = base + travel.round() as u32;
        t.key(down, pose.with_h(0.0), Ease::Linear);
        t.key(down + contact, pose.with_h(0.0), Ease::Smooth);
        let up = (t0 + (f64::from(k + 1) * period).round() as u32).max(down + contact + 2);
        t.key(up, pose.with_h(lift), Ease::Smooth);
    }
    t.then(8, pose.with_h(90.0), Ease::Smooth);
    s.frame = t.end() + 1;
    s.tracks.push(t);
    PartKind::Taps {
        per_min: per_min as f32,
        lift_mm: lift as f32,
        count,
    }
}

fn hover_part(s: &mut Script) -> PartKind {
    let style = random_style(s);
    let mut t = styled_track(s, style);
    let h = s.rng.gen_range(10.0..40.0);
    let mut pose = start_pose(s, h);
    t.key(s.frame, pose, Ease::Smooth);
    for _ in 0..s.rng.gen_range(2..4) {
        let d = s.rng.gen_range(30.0..200.0);
        let (nx, ny) = s.random_step(pose.x, pose.y, d);
        pose = pose.at(nx, ny).with_h(s.rng.gen_range(10.0..40.0));
        t.then(secs(s.rng.gen_range(0.5..1.2)), pose, Ease::Smooth);
    }
    s.frame = t.end() + 1;
    s.tracks.push(t);
    PartKind::Hover
}

fn double_tap_part(s: &mut Script) -> PartKind {
    let mut t = styled_track(s, HandStyle::Closed);
    let lift = s.rng.gen_range(10.0..20.0);
    let pose = start_pose(s, 60.0);
    t.key(s.frame, pose, Ease::Smooth);
    t.then(8, pose.with_h(lift), Ease::Smooth);
    for _ in 0..2 {
        t.then(s.rng.gen_range(2..4), pose.with_h(0.0), Ease::Linear);
        t.then(s.rng.gen_range(2..5), pose.with_h(0.0), Ease::Smooth);
        t.then(s.rng.gen_range(2..4), pose.with_h(lift), Ease::Smooth);
    }
    t.then(8, pose.with_h(80.0), Ease::Smooth);
    s.frame = t.end() + 1;
    s.tracks.push(t);
    PartKind::DoubleTap
}

fn fast_drag_part(s: &mut Script) -> PartKind {
    let mut t = styled_track(s, HandStyle::Closed);
    let speed = s.rng.gen_range(300.0..800.0);
    let mut pose = start_pose(s, 60.0);
    t.key(s.frame, pose, Ease::Smooth);
    pose = pose.with_h(0.0);
    t.then(s.rng.gen_range(6..10), pose, Ease::Linear);
    t.then(3, pose, Ease::Linear);
    let dur = s.rng.gen_range(0.25..0.6);
    let (nx, ny) = s.random_step(pose.x, pose.y, speed * dur);
    pose = pose.at(nx, ny);
    t.then(secs(dur), pose, Ease::Linear);
    t.then(s.rng.gen_range(6..10), pose.with_h(80.0), Ease::Smooth);
    s.frame = t.end() + 1;
    s.tracks.push(t);
    PartKind::FastDrag {
        speed_mm_s: speed as f32,
    }
}

fn two_hands_part(s: &mut Script) -> PartKind {
    let a = start_pose(s, 60.0);
    let mut b = start_pose(s, 60.0);
    for _ in 0..20 {
        if (a.x - b.x).hypot(a.y - b.y) > 160.0 {
            break;
        }
        b = start_pose(s, 60.0);
    }
    let t0 = s.frame;
    let mut end = t0;
    for (k, p) in [a, b].into_iter().enumerate() {
        let style = random_style(s);
        let mut t = styled_track(s, style);
        let mut pose = p;
        t.key(t0 + 4 * k as u32, pose, Ease::Smooth);
        pose = pose.with_h(0.0);
        t.then(s.rng.gen_range(8..14), pose, Ease::Linear);
        let d = s.rng.gen_range(20.0..120.0);
        let (nx, ny) = s.random_step(pose.x, pose.y, d);
        pose = pose.at(nx, ny);
        t.then(secs(s.rng.gen_range(0.6..1.4)), pose, Ease::Linear);
        t.then(s.rng.gen_range(8..14), pose.with_h(80.0), Ease::Smooth);
        end = end.max(t.end());
        s.tracks.push(t);
    }
    s.frame = end + 1;
    PartKind::TwoHands
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{render_ids, ID_BACKGROUND};

    #[test]
    fn surface_rigs_are_deterministic_and_within_their_ranges() {
        for seed in 0..12u64 {
            for kind in SurfaceKind::ALL {
                let a = random_surface_rig(kind, seed);
                let b = random_surface_rig(kind, seed);
                assert_eq!(a, b);
                let rig = &a.rig;
                let (x0, x1, y0, y1) = rig.workspace_bounds();
                let c = [0.5 * (x0 + x1), 0.5 * (y0 + y1)];
                let p = rig.pose.position_mm;
                let d = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + p[2].powi(2)).sqrt();
                assert!((650.0..1560.0).contains(&d), "{d}");
                let tilt = 90.0 - rig.pose.pitch_deg;
                assert!((0.0..=40.0).contains(&tilt), "{tilt}");
                for w in &rig.workspace {
                    assert!(inside_image(
                        rig,
                        [w[0], w[1], rig.relief.height(w[0], w[1])],
                        0.0
                    ));
                }
                assert!(rig.room.floor_z_mm().is_some_and(|z| z < -600.0));
            }
        }
    }

    #[test]
    fn the_room_is_in_view_of_most_surface_rigs() {
        let mut with_floor = 0;
        let n = 10;
        for seed in 0..n {
            let r = random_surface_rig(SurfaceKind::Flat, seed);
            let ids = render_ids(&r.rig, &Default::default());
            let room = ids.iter().filter(|&&i| i == ID_BACKGROUND).count();
            if room > 2000 {
                with_floor += 1;
            }
        }
        assert!(with_floor >= n * 7 / 10, "{with_floor} of {n}");
    }

    #[test]
    fn lateral_rigs_are_within_their_ranges() {
        for seed in 0..20 {
            let r = random_lateral_rig(seed);
            let p = &r.rig.pose;
            assert!((20.0..=70.0).contains(&p.position_mm[2]));
            assert!((0.0..=2.0).contains(&p.pitch_deg));
            assert!(p.yaw_deg.abs() <= 3.0 && p.roll_deg.abs() <= 1.0);
            assert!(r.rig.workspace.len() >= 3);
            assert_eq!(r, random_lateral_rig(seed));
        }
    }

    #[test]
    fn calibration_hands_are_closed_with_one_thick_finger_and_frames_repeat() {
        let r = random_surface_rig(SurfaceKind::Curved, 3);
        let scen = random_surface_calibration(&r, 30, 5);
        assert_eq!(scen.targets.len(), 9);
        for t in &scen.targets {
            let scene = scen.scene(t.frame_start);
            assert_eq!(scene.hands.len(), 1);
            let h = &scene.hands[0];
            assert!(h.curled && h.fingers.len() == 1);
            assert!(TIP_RADIUS_MM.contains(&h.shape.tip_radius_mm));
            let f = &h.fingers[0];
            assert!((30.0..=70.0).contains(&f.pitch_deg) && f.touching());
        }
        assert!(scen.scene(29).hands.is_empty());
        let mut a = vec![0u16; scen.frame_len()];
        let mut b = vec![0u16; scen.frame_len()];
        scen.render_frame(40, &mut a);
        scen.render_frame(40, &mut b);
        assert_eq!(a, b);
        scen.render_frame(41, &mut b);
        assert_ne!(a, b);
    }

    #[test]
    fn sessions_have_every_part_and_taps_lift_between() {
        let r = random_surface_rig(SurfaceKind::Flat, 1);
        let (scen, parts) = random_session(&r, 40.0, 2);
        for want in 0..6 {
            assert!(parts.iter().any(|p| matches!(
                (want, p.kind),
                (0, PartKind::Touch)
                    | (1, PartKind::Taps { .. })
                    | (2, PartKind::Hover)
                    | (3, PartKind::DoubleTap)
                    | (4, PartKind::FastDrag { .. })
                    | (5, PartKind::TwoHands)
            )));
        }
        for p in &parts {
            if let PartKind::Taps { count, lift_mm, .. } = p.kind {
                // Count touch onsets of the tapping finger.
                let mut onsets = 0;
                let mut was = false;
                let mut peak = 0.0f32;
                for i in p.frames.0..=p.frames.1 {
                    let t = scen.truth(i);
                    let c = t.contacts.iter().find(|c| c.finger == p.fingers.0);
                    let touching = c.is_some_and(|c| c.touching);
                    if let Some(c) = c {
                        if onsets >= 1 && onsets < count {
                            peak = peak.max(c.height_mm);
                        }
                    }
                    onsets += u32::from(touching && !was);
                    was = touching;
                }
                assert_eq!(onsets, count);
                assert!(peak >= lift_mm - 0.5, "{peak} {lift_mm}");
            }
        }
    }
}
