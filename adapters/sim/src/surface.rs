//! Surface-method scenes: a camera 0.8–1.5 m from a flat, curved, concave,
//! convex or bumpy surface ([`Relief`]), seen from above or at an angle, with
//! hands of one to five fingers touching it or hovering over it.

use rand::Rng;

use crate::hand::HandShape;
use crate::relief::{Relief, SurfaceExtent};
use crate::rig::{xtion_intrinsics, CameraPose, Display, Rig};
use crate::scenario::{Ease, Pose, Scenario, Script};

/// The five surface types of the evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SurfaceKind {
    /// A flat table.
    Flat,
    /// A cylindrical panel (radius 700 mm).
    Curved,
    /// A bowl (sphere radius 900 mm).
    Concave,
    /// A dome (sphere radius 900 mm).
    Convex,
    /// Rounded bricks (240 x 120 mm, 5 mm crowns).
    Bumpy,
}

impl SurfaceKind {
    /// All of them, in table order.
    pub const ALL: [Self; 5] = [
        Self::Flat,
        Self::Curved,
        Self::Concave,
        Self::Convex,
        Self::Bumpy,
    ];

    /// Lower-case name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Flat => "flat",
            Self::Curved => "curved",
            Self::Concave => "concave",
            Self::Convex => "convex",
            Self::Bumpy => "bumpy",
        }
    }

    /// The relief, centred on the world origin.
    pub fn relief(&self) -> Relief {
        match self {
            Self::Flat => Relief::Flat,
            Self::Curved => Relief::Cylinder {
                radius_mm: 700.0,
                centre_x: 0.0,
            },
            Self::Concave => Relief::Bowl {
                radius_mm: 900.0,
                centre: [0.0, 0.0],
            },
            Self::Convex => Relief::Dome {
                radius_mm: 900.0,
                centre: [0.0, 0.0],
            },
            Self::Bumpy => Relief::Bricks {
                amplitude_mm: 5.0,
                size_mm: [240.0, 120.0],
            },
        }
    }
}

/// Where the camera is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// 1.0 m straight above the workspace centre.
    Above,
    /// 1.25 m away, 50° above the surface, from the -y side; the user
    /// reaches in from -x.
    Angled,
}

impl View {
    /// Both views.
    pub const ALL: [Self; 2] = [Self::Above, Self::Angled];

    /// Lower-case name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Above => "above",
            Self::Angled => "angled",
        }
    }
}

/// A surface rig: Xtion intrinsics, the relief, a 600 x 440 mm workspace
/// centred on the origin and a 1 mm/px display over it.
pub fn surface_rig(kind: SurfaceKind, view: View) -> Rig {
    let (hw, hh) = (300.0f32, 220.0f32);
    let (pose, user_yaw) = match view {
        View::Above => (
            CameraPose {
                position_mm: [0.0, 0.0, 1000.0],
                yaw_deg: 0.0,
                pitch_deg: 90.0,
                roll_deg: 0.0,
            },
            90.0,
        ),
        View::Angled => {
            let (d, e) = (1250.0f32, 50f32.to_radians());
            (
                CameraPose {
                    position_mm: [0.0, -d * e.cos(), d * e.sin()],
                    yaw_deg: 0.0,
                    pitch_deg: 50.0,
                    roll_deg: 0.0,
                },
                0.0,
            )
        }
    };
    Rig {
        name: format!("{}-{}", kind.name(), view.name()),
        intrinsics: xtion_intrinsics(),
        pose,
        depth_unit_mm: 1.0,
        display: Display {
            width_px: (2.0 * hw) as u16,
            height_px: (2.0 * hh) as u16,
            origin_mm: [-hw, -hh],
            mm_per_px: 1.0,
            u_axis: [1.0, 0.0],
            v_axis: [0.0, 1.0],
        },
        workspace: vec![[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]],
        surface: SurfaceExtent {
            x_min: -520.0,
            x_max: 520.0,
            y_min: -420.0,
            y_max: 420.0,
        },
        background_mm: None,
        user_yaw_deg: user_yaw,
        depth_range_mm: (500.0, 2000.0),
        targets_uv: None,
        relief: kind.relief(),
        room: Default::default(),
    }
}

fn secs(s: f64) -> u32 {
    (s * f64::from(crate::scenario::FPS)).round().max(1.0) as u32
}

/// Calibration recording of a surface rig: `empty_frames` frames of the
/// empty surface, then 9 targets (a 3x3 grid at 15, 50 and 85 % of the
/// display) each touched and held for 20 frames by one finger.
pub fn surface_calibration(rig: &Rig, empty_frames: u32, seed: u64) -> Scenario {
    let mut s = Script::new(rig.clone(), seed, 0x5_0000 + 1);
    s.frame = empty_frames;
    let shape = HandShape::random(&mut s.rng);
    let mut k = 0u32;
    for fv in [0.15, 0.5, 0.85] {
        for fu in [0.15, 0.5, 0.85] {
            let (x, y) = s.display_xy(fu, fv);
            let pose = Pose {
                x,
                y,
                h: 0.0,
                yaw: s.random_yaw(15.0),
                pitch: s.rng.gen_range(45.0..65.0),
            };
            let mut t = s.track(shape, 0, 1, 0.0);
            t.key(s.frame + 4, pose.with_h(70.0), Ease::Smooth);
            t.then(10, pose, Ease::Linear);
            let hs = t.end();
            t.then(19, pose, Ease::Smooth);
            let he = t.end();
            t.then(10, pose.with_h(90.0), Ease::Smooth);
            s.push_target(hs, he, x, y, 0.0, k);
            k += 1;
            s.frame = t.end() + 1;
            s.tracks.push(t);
        }
    }
    let name = format!("calibration-{}", rig.name);
    s.finish(&name, seed, 4)
}

/// Evaluation session of about `duration_s` seconds: one hand at a time with
/// 1–5 extended fingers 28–34 mm apart, each finger touching (half of
/// them), hovering 10–40 mm up (four in ten) or 1–10 mm up (one in ten);
/// the hand comes down, slides 30–150 mm/s over the surface, and lifts.
pub fn surface_session(rig: &Rig, duration_s: f32, seed: u64) -> Scenario {
    let mut s = Script::new(rig.clone(), seed, 0x5_0000 + 2);
    let total = secs(f64::from(duration_s.max(0.0)));
    while s.frame < total {
        let shape = HandShape::random(&mut s.rng);
        let n = s.rng.gen_range(1..=5usize);
        let spacing = s.rng.gen_range(28.0..34.0);
        let mut t = s.track(shape, 0, n, spacing);
        let heights: Vec<f64> = (0..n)
            .map(|_| match s.rng.gen_range(0..10) {
                0..=4 => 0.0,
                5..=8 => s.rng.gen_range(10.0..40.0),
                _ => s.rng.gen_range(1.0..10.0),
            })
            .collect();
        t.set_finger_heights(&heights);
        // Keep the whole hand inside: start near the centre band.
        let (x, y) = s.random_point();
        let (cx, cy) = rig.workspace_centre();
        let (x, y) = (0.6 * x + 0.4 * f64::from(cx), 0.6 * y + 0.4 * f64::from(cy));
        let mut pose = Pose {
            x,
            y,
            h: s.rng.gen_range(50.0..70.0),
            yaw: s.random_yaw(25.0),
            pitch: s.rng.gen_range(45.0..70.0),
        };
        t.key(s.frame, pose, Ease::Smooth);
        pose = pose.with_h(0.0);
        t.then(s.rng.gen_range(8..14), pose, Ease::Linear);
        let dur = s.rng.gen_range(0.6..1.6);
        let speed = s.rng.gen_range(30.0..150.0);
        let (nx, ny) = s.random_step(pose.x, pose.y, speed * dur);
        let (nx, ny) = (
            0.7 * nx + 0.3 * f64::from(cx),
            0.7 * ny + 0.3 * f64::from(cy),
        );
        pose = pose.at(nx, ny);
        t.then(secs(dur), pose, Ease::Linear);
        t.then(s.rng.gen_range(8..14), pose.with_h(80.0), Ease::Smooth);
        s.frame = t.end() + s.rng.gen_range(2..6);
        s.tracks.push(t);
    }
    let name = format!("session-{}", rig.name);
    s.finish(&name, seed, 0)
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;
    use crate::geom::Solid;
    use crate::math::V3;
    use crate::render::{render_depth, Noise};

    #[test]
    fn rays_meet_each_relief_at_its_height() {
        for kind in SurfaceKind::ALL {
            let relief = kind.relief();
            for &(x, y) in &[(0.0, 0.0), (120.0, -80.0), (-250.0, 190.0)] {
                let target = V3::new(x, y, relief.height64(x, y));
                let o = V3::new(30.0, -700.0, 900.0);
                let (t, _) = relief.hit(o, (target - o) * 0.01).expect("hit");
                let p = o + (target - o) * (0.01 * t);
                assert!((p - target).len() < 0.05, "{kind:?} ({x}, {y}): {p:?}");
            }
        }
    }

    #[test]
    fn the_empty_surface_renders_at_its_depth_and_a_touching_finger_sits_on_it() {
        for view in View::ALL {
            let rig = surface_rig(SurfaceKind::Concave, view);
            let depth = render_depth(&rig, &Noise::none(), &Default::default(), 1);
            let (u, v) = rig
                .project_world([100.0, 50.0, rig.relief.height(100.0, 50.0)])
                .expect("visible");
            let want = rig.camera_depth([100.0, 50.0, rig.relief.height(100.0, 50.0)]);
            let got = f32::from(depth[v.round() as usize * 640 + u.round() as usize]);
            assert!((got - want).abs() < 3.0, "{view:?}: {got} vs {want}");
            let scen = surface_session(&rig, 4.0, 3);
            let hand = scen.scene(12);
            for h in &hand.hands {
                let solids = rig.relief.drape(h);
                for (f, solid) in h.fingers.iter().zip(&solids) {
                    let Solid::Cone(c) = solid else {
                        panic!("finger is a cone")
                    };
                    let tip = c.a;
                    let n = rig.relief.normal(tip.x, tip.y);
                    let base = V3::new(tip.x, tip.y, rig.relief.height64(tip.x, tip.y));
                    let gap = (tip - base).dot(n) - c.ra;
                    assert!(
                        (gap - f64::from(f.height_mm)).abs() < 0.6,
                        "{gap} vs {}",
                        f.height_mm
                    );
                }
            }
        }
    }
}
