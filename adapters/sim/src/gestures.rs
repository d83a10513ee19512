//! Scripted gesture sequences with ground truth: every gesture class of
//! `omnisurf_core::gesture` performed by randomised hands on a rig, one after
//! another, and the same motions performed hovering (which must fire nothing).
//!
//! Each instance gets a new hand (random size, handedness, yaw, pitch), a
//! random place in the workspace, and random speeds, distances and durations
//! within the ranges below; instances are separated by
//! [`GAP_FRAMES`] empty frames. [`GestureSession::truth`] says which gesture was
//! performed in which frames.
//!
//! | class | script |
//! |---|---|
//! | tap | down, 5–8 frames of contact, up |
//! | double tap | two such taps ≤ 8 mm apart, lifted 30–45 mm and down again within 8–12 frames (270–400 ms: a quick double tap, as people make them; the gap a recogniser allows is 300–500 ms) |
//! | long press | 1.75–2.2 s of contact |
//! | touch N (1–5) | N fingers 45–60 mm apart (five: two hands, 3 + 2) down together, 0.7–1.1 s, up together |
//! | drag | 90–250 mm in 1–3 straight legs at 60–200 mm/s |
//! | swipe | 180–320 mm at 750–1100 mm/s towards ±u or ±v, lifted while moving |
//! | pinch | two fingers (two hands) 90–150 mm apart spread ×1.5–2, or 170–260 mm apart closed ×0.45–0.65 |
//! | rotate | two fingers (two hands) 120–200 mm apart turned 30–40° either way |
//! | pan | two fingers of one hand 55–75 mm apart moved 130–250 mm together |
//!
//! Hovering instances run the same scripts with every contact pose at a
//! height of 10–40 mm.

use omnisurf_core::gesture::{GestureKind, SwipeDirection};
use rand::Rng;

use crate::hand::HandShape;
use crate::rig::{polygon_contains, Rig};
use crate::scenario::{Ease, Pose, Scenario, Script, Track};

/// Empty frames between instances.
pub const GAP_FRAMES: u32 = 18;

/// Salt of the gesture scripts (the scenario builders use 1–8).
const SALT: u64 = 0x6E57;

/// A gesture class as performed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum GestureClass {
    /// One-finger tap.
    Tap,
    /// One-finger double tap.
    DoubleTap,
    /// One-finger long press.
    LongPress,
    /// One-finger drag.
    Drag,
    /// One-finger swipe.
    Swipe,
    /// Two-finger pinch, in or out.
    Pinch,
    /// Two-finger rotation.
    Rotate,
    /// Two-finger pan.
    Pan,
    /// N fingers down, held, lifted (1–5).
    Touch(u8),
}

impl GestureClass {
    /// Every class, in table order.
    pub const ALL: [Self; 13] = [
        Self::Tap,
        Self::DoubleTap,
        Self::LongPress,
        Self::Drag,
        Self::Swipe,
        Self::Pinch,
        Self::Rotate,
        Self::Pan,
        Self::Touch(1),
        Self::Touch(2),
        Self::Touch(3),
        Self::Touch(4),
        Self::Touch(5),
    ];

    /// The recogniser's kind for this class.
    pub fn kind(self) -> GestureKind {
        match self {
            Self::Tap => GestureKind::Tap,
            Self::DoubleTap => GestureKind::DoubleTap,
            Self::LongPress => GestureKind::LongPress,
            Self::Drag => GestureKind::Drag,
            Self::Swipe => GestureKind::Swipe,
            Self::Pinch => GestureKind::Pinch,
            Self::Rotate => GestureKind::Rotate,
            Self::Pan => GestureKind::Pan,
            Self::Touch(_) => GestureKind::Touch,
        }
    }

    /// Fingers involved.
    pub fn fingers(self) -> u8 {
        match self {
            Self::Pinch | Self::Rotate | Self::Pan => 2,
            Self::Touch(n) => n,
            _ => 1,
        }
    }

    /// A short name: the kind's, with the finger count for touches (`touch3`).
    pub fn name(self) -> String {
        match self {
            Self::Touch(n) => format!("touch{n}"),
            c => c.kind().as_str().to_string(),
        }
    }
}

/// Ground truth of one performed instance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GestureTruth {
    /// What was performed.
    pub class: GestureClass,
    /// Performed hovering (10–40 mm up): must fire nothing.
    pub hover: bool,
    /// First frame of the instance (its hands appear).
    pub frame_start: u32,
    /// Last frame of the instance (its hands are gone after it).
    pub frame_end: u32,
    /// Swipe direction in display coordinates.
    pub direction: Option<SwipeDirection>,
    /// Pinch: spread (`true`, scale > 1) or closed.
    pub pinch_out: Option<bool>,
    /// Rotation, degrees, positive from +u towards +v.
    pub angle_deg: Option<f32>,
    /// Height of the contact poses, mm (0 unless hovering).
    pub floor_mm: f32,
}

/// A gesture session: the scenario to render and what was performed.
#[derive(Debug, Clone, PartialEq)]
pub struct GestureSession {
    /// The frames.
    pub scenario: Scenario,
    /// One entry per instance, in frame order.
    pub truth: Vec<GestureTruth>,
}

/// `per_class` touching instances of every [`GestureClass`] and
/// `hover_per_class` hovering ones, shuffled, on `rig`.
pub fn sequences(rig: &Rig, per_class: usize, hover_per_class: usize, seed: u64) -> GestureSession {
    let mut s = Script::new(rig.clone(), seed, SALT);
    let mut plan: Vec<(GestureClass, bool)> = Vec::new();
    for c in GestureClass::ALL {
        plan.extend(std::iter::repeat_n((c, false), per_class));
        plan.extend(std::iter::repeat_n((c, true), hover_per_class));
    }
    // Fisher–Yates with the script's generator.
    for i in (1..plan.len()).rev() {
        let j = s.rng.gen_range(0..=i);
        plan.swap(i, j);
    }
    let inner = shrink(&rig.workspace, 0.9);
    let mut truth = Vec::with_capacity(plan.len());
    s.frame = 5;
    for (class, hover) in plan {
        let floor = if hover {
            s.rng.gen_range(10.0..40.0)
        } else {
            0.0
        };
        let mut b = Builder {
            s: &mut s,
            inner: &inner,
            floor,
            tracks: Vec::new(),
        };
        let start = b.s.frame;
        let mut t = GestureTruth {
            class,
            hover,
            frame_start: start,
            frame_end: start,
            direction: None,
            pinch_out: None,
            angle_deg: None,
            floor_mm: floor as f32,
        };
        match class {
            GestureClass::Tap => b.taps(1),
            GestureClass::DoubleTap => b.taps(2),
            GestureClass::LongPress => {
                let secs = b.s.rng.gen_range(1.75..2.2);
                b.hold(1, secs);
            }
            GestureClass::Touch(n) => {
                let secs = b.s.rng.gen_range(0.7..1.1);
                b.hold(usize::from(n), secs);
            }
            GestureClass::Drag => b.drag(),
            GestureClass::Swipe => t.direction = Some(b.swipe()),
            GestureClass::Pinch => t.pinch_out = Some(b.pinch()),
            GestureClass::Rotate => t.angle_deg = Some(b.rotate()),
            GestureClass::Pan => b.pan(),
        }
        let end = b.tracks.iter().map(Track::end).max().unwrap_or(start);
        let tracks = std::mem::take(&mut b.tracks);
        s.tracks.extend(tracks);
        t.frame_end = end;
        s.frame = end + 1 + GAP_FRAMES;
        truth.push(t);
    }
    let name = format!("gestures-{}", rig.name);
    GestureSession {
        scenario: s.finish(&name, seed, 0),
        truth,
    }
}

fn shrink(poly: &[[f32; 2]], k: f32) -> Vec<[f32; 2]> {
    let n = poly.len().max(1) as f32;
    let cx = poly.iter().map(|p| p[0]).sum::<f32>() / n;
    let cy = poly.iter().map(|p| p[1]).sum::<f32>() / n;
    poly.iter()
        .map(|p| [cx + k * (p[0] - cx), cy + k * (p[1] - cy)])
        .collect()
}

fn frames(secs: f64) -> u32 {
    (secs * 30.0).round().max(1.0) as u32
}

/// Unit vector towards the little finger of a hand pointing at `yaw_deg`.
fn little(yaw_deg: f64, left: bool) -> (f64, f64) {
    let (s, c) = yaw_deg.to_radians().sin_cos();
    if left {
        (-s, c)
    } else {
        (s, -c)
    }
}

struct Builder<'a> {
    s: &'a mut Script,
    inner: &'a [[f32; 2]],
    floor: f64,
    tracks: Vec<Track>,
}

impl Builder<'_> {
    fn inside(&self, x: f64, y: f64) -> bool {
        polygon_contains(self.inner, x as f32, y as f32)
    }

    /// A random centre such that a disc of `radius` mm around it is inside.
    fn centre(&mut self, radius: f64) -> (f64, f64) {
        let mut xs = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in self.inner {
            let (x, y) = (f64::from(p[0]), f64::from(p[1]));
            xs = (xs.0.min(x), xs.1.max(x), xs.2.min(y), xs.3.max(y));
        }
        for _ in 0..400 {
            let x = self.s.rng.gen_range(xs.0..=xs.1);
            let y = self.s.rng.gen_range(xs.2..=xs.3);
            let ok = (0..12).all(|k| {
                let a = f64::from(k) * std::f64::consts::TAU / 12.0;
                self.inside(x + radius * a.cos(), y + radius * a.sin())
            });
            if ok {
                return (x, y);
            }
        }
        let (cx, cy) = self.s.rig.workspace_centre();
        (f64::from(cx), f64::from(cy))
    }

    fn yaw(&mut self, spread: f64) -> f64 {
        f64::from(self.s.rig.user_yaw_deg) + self.s.rng.gen_range(-spread..=spread)
    }

    fn pitch(&mut self) -> f64 {
        self.s.rng.gen_range(32.0..65.0)
    }

    fn approach(&mut self) -> f64 {
        self.floor + self.s.rng.gen_range(30.0..50.0)
    }

    /// A new hand of `n` fingers `spacing` apart; returns it and its handedness.
    fn hand(&mut self, n: usize, spacing: f64) -> (Track, bool) {
        let shape = HandShape::random(&mut self.s.rng);
        let slot = if n == 1 {
            self.s.rng.gen_range(0..2)
        } else {
            0
        };
        let mut t = self.s.track(shape, slot, n, spacing);
        if n > 1 {
            t.curled = false;
        }
        (t, shape.left)
    }

    /// Display direction (du, dv) as a surface direction (unit).
    fn surface_dir(&self, du: f32, dv: f32) -> (f64, f64) {
        let d = &self.s.rig.display;
        let (x0, y0) = d.from_uv(0.0, 0.0);
        let (x1, y1) = d.from_uv(du, dv);
        let (dx, dy) = (f64::from(x1 - x0), f64::from(y1 - y0));
        let l = dx.hypot(dy).max(1e-9);
        (dx / l, dy / l)
    }

    /// One finger taps `n` times (1 or 2) at one place.
    fn taps(&mut self, n: u32) {
        let (x, y) = self.centre(30.0);
        let (mut t, _) = self.hand(1, 0.0);
        let mut p = Pose {
            x,
            y,
            h: self.floor,
            yaw: self.yaw(25.0),
            pitch: self.pitch(),
        };
        let high = self.approach();
        t.key(self.s.frame, p.with_h(high), Ease::Smooth);
        for k in 0..n {
            // A second tap comes down as quickly as the first went up.
            let down = if k == 0 {
                self.s.rng.gen_range(6..10)
            } else {
                self.s.rng.gen_range(4..7)
            };
            t.then(down, p, Ease::Linear);
            let contact = self.s.rng.gen_range(5..8);
            t.then(contact, p, Ease::Smooth);
            if k + 1 < n {
                let up = self.floor + self.s.rng.gen_range(30.0..45.0);
                let a: f64 = self.s.rng.gen_range(0.0..std::f64::consts::TAU);
                let r: f64 = self.s.rng.gen_range(0.0..8.0);
                t.then(self.s.rng.gen_range(4..7), p.with_h(up), Ease::Smooth);
                p.x += r * a.cos();
                p.y += r * a.sin();
            }
        }
        let high = self.approach();
        t.then(self.s.rng.gen_range(6..10), p.with_h(high), Ease::Smooth);
        self.tracks.push(t);
    }

    /// `n` fingers (1–5) down together, held `secs`, lifted together.
    fn hold(&mut self, n: usize, secs: f64) {
        let spacing = self.s.rng.gen_range(45.0..60.0);
        let (x, y) = self.centre(0.5 * spacing * n as f64 + 20.0);
        let yaw = self.yaw(15.0);
        let pitch = self.pitch();
        // Five fingers are two hands: three and two.
        let parts: &[usize] = match n {
            5 => &[3, 2],
            n => &[n.clamp(1, 4)],
        };
        let high = self.approach();
        let down = self.s.rng.gen_range(6..10);
        let hold = frames(secs);
        let up = self.s.rng.gen_range(6..10);
        let mut offset = 0usize;
        for &m in parts {
            let (mut t, left) = self.hand(m, spacing);
            // Finger slots along one axis; each hand takes the next m.
            let l = little(yaw, false);
            let k = offset as f64 - 0.5 * (n as f64 - 1.0);
            // The hand's own fingers spread towards its little finger.
            let own = little(yaw, left);
            let first = if own == l {
                (x + l.0 * k * spacing, y + l.1 * k * spacing)
            } else {
                let k_last = k + (m as f64 - 1.0);
                (x + l.0 * k_last * spacing, y + l.1 * k_last * spacing)
            };
            let p = Pose {
                x: first.0,
                y: first.1,
                h: self.floor,
                yaw,
                pitch,
            };
            t.key(self.s.frame, p.with_h(high), Ease::Smooth);
            t.then(down, p, Ease::Linear);
            t.then(hold, p, Ease::Smooth);
            t.then(up, p.with_h(high), Ease::Smooth);
            self.tracks.push(t);
            offset += m;
        }
    }

    fn drag(&mut self) {
        let total = self.s.rng.gen_range(90.0..250.0);
        let (x, y) = self.centre(0.6 * total);
        let (mut t, _) = self.hand(1, 0.0);
        let mut p = Pose {
            x,
            y,
            h: self.floor,
            yaw: self.yaw(25.0),
            pitch: self.pitch(),
        };
        let high = self.approach();
        t.key(self.s.frame, p.with_h(high), Ease::Smooth);
        t.then(self.s.rng.gen_range(6..10), p, Ease::Linear);
        t.then(self.s.rng.gen_range(3..7), p, Ease::Linear);
        let legs = self.s.rng.gen_range(1..=3);
        let speed = self.s.rng.gen_range(60.0..200.0);
        // Start half the path back from the centre, so it stays inside.
        let mut a: f64 = self.s.rng.gen_range(0.0..std::f64::consts::TAU);
        for _ in 0..legs {
            let len = total / f64::from(legs);
            let mut next = (p.x + len * a.cos(), p.y + len * a.sin());
            for _ in 0..12 {
                if self.inside(next.0, next.1) {
                    break;
                }
                a += 0.5;
                next = (p.x + len * a.cos(), p.y + len * a.sin());
            }
            let q = Pose {
                x: next.0,
                y: next.1,
                ..p
            };
            t.then(frames(len / speed), q, Ease::Linear);
            p = q;
            a += self.s.rng.gen_range(-1.6..1.6);
        }
        t.then(self.s.rng.gen_range(3..7), p, Ease::Smooth);
        let high = self.approach();
        t.then(self.s.rng.gen_range(6..10), p.with_h(high), Ease::Smooth);
        self.tracks.push(t);
    }

    fn swipe(&mut self) -> SwipeDirection {
        let direction = match self.s.rng.gen_range(0..4) {
            0 => SwipeDirection::Left,
            1 => SwipeDirection::Right,
            2 => SwipeDirection::Up,
            _ => SwipeDirection::Down,
        };
        let (du, dv) = match direction {
            SwipeDirection::Left => (-1.0, 0.0),
            SwipeDirection::Right => (1.0, 0.0),
            SwipeDirection::Up => (0.0, -1.0),
            SwipeDirection::Down => (0.0, 1.0),
        };
        // Up to 15° off the axis.
        let off: f32 = self.s.rng.gen_range(-0.26..0.26);
        let (du, dv) = (du - off * dv, dv + off * du);
        let (ex, ey) = self.surface_dir(du, dv);
        let dist = self.s.rng.gen_range(180.0..320.0);
        let speed = self.s.rng.gen_range(750.0..1100.0);
        let (cx, cy) = self.centre(0.5 * dist + 40.0);
        let (mut t, _) = self.hand(1, 0.0);
        let p0 = Pose {
            x: cx - 0.5 * dist * ex,
            y: cy - 0.5 * dist * ey,
            h: self.floor,
            yaw: self.yaw(25.0),
            pitch: self.pitch(),
        };
        let p1 = Pose {
            x: cx + 0.5 * dist * ex,
            y: cy + 0.5 * dist * ey,
            ..p0
        };
        let high = self.approach();
        t.key(self.s.frame, p0.with_h(high), Ease::Smooth);
        t.then(self.s.rng.gen_range(5..8), p0, Ease::Linear);
        t.then(frames(dist / speed), p1, Ease::Linear);
        // Lifted while still moving.
        let lift = self.s.rng.gen_range(4..7);
        let on = speed * f64::from(lift) / 30.0 * 0.5;
        let p2 = Pose {
            x: p1.x + on * ex,
            y: p1.y + on * ey,
            ..p1
        };
        t.then(lift, p2.with_h(high), Ease::Smooth);
        self.tracks.push(t);
        direction
    }

    /// Two hands, one finger each, at `a` and `b` along the keys of `path`
    /// (each entry: frames from the previous key, the two contact points).
    fn two_hands(&mut self, path: &[(u32, [(f64, f64); 2])]) {
        let Some(&(_, first)) = path.first() else {
            return;
        };
        let high = self.approach();
        let down = self.s.rng.gen_range(6..10);
        let rest = self.s.rng.gen_range(3..6);
        let up = self.s.rng.gen_range(6..10);
        let pitch = [self.pitch(), self.pitch()];
        // The finger on the −x side splays its hand to −x, the other to +x.
        let side = if first[0].0 <= first[1].0 { 1.0 } else { -1.0 };
        let base = f64::from(self.s.rig.user_yaw_deg);
        let yaw = [
            base + side * self.s.rng.gen_range(5.0..20.0),
            base - side * self.s.rng.gen_range(5.0..20.0),
        ];
        for k in 0..2 {
            let (mut t, _) = self.hand(1, 0.0);
            let at = |p: [(f64, f64); 2]| {
                let (x, y) = if k == 0 { p[0] } else { p[1] };
                Pose {
                    x,
                    y,
                    h: self.floor,
                    yaw: yaw[k],
                    pitch: pitch[k],
                }
            };
            let p0 = at(first);
            t.key(self.s.frame, p0.with_h(high), Ease::Smooth);
            t.then(down, p0, Ease::Linear);
            t.then(rest, p0, Ease::Smooth);
            let mut last = p0;
            let n = path.len();
            for (i, &(f, pts)) in path.iter().enumerate().skip(1) {
                last = at(pts);
                let ease = if i + 1 == n {
                    Ease::Smooth
                } else {
                    Ease::Linear
                };
                t.then(f, last, ease);
            }
            t.then(rest, last, Ease::Smooth);
            t.then(up, last.with_h(high), Ease::Smooth);
            self.tracks.push(t);
        }
    }

    /// Returns whether it spread (out).
    fn pinch(&mut self) -> bool {
        let out = self.s.rng.gen_bool(0.5);
        let (d0, d1): (f64, f64) = if out {
            let d0 = self.s.rng.gen_range(90.0..150.0);
            (d0, d0 * self.s.rng.gen_range(1.5..2.0))
        } else {
            let d0 = self.s.rng.gen_range(170.0..260.0);
            (d0, d0 * self.s.rng.gen_range(0.45..0.65))
        };
        let (cx, cy) = self.centre(0.5 * d0.max(d1) + 20.0);
        // The axis within 25° of across the view (x).
        let a: f64 = self.s.rng.gen_range(-25.0f64..25.0).to_radians();
        let (ex, ey) = (a.cos(), a.sin());
        let pts = |d: f64| {
            [
                (cx - 0.5 * d * ex, cy - 0.5 * d * ey),
                (cx + 0.5 * d * ex, cy + 0.5 * d * ey),
            ]
        };
        let speed = self.s.rng.gen_range(120.0..220.0);
        let f = frames(0.5 * (d1 - d0).abs() / speed).max(6);
        self.two_hands(&[(0, pts(d0)), (f, pts(d1))]);
        out
    }

    /// Returns the angle turned in display coordinates, degrees.
    fn rotate(&mut self) -> f32 {
        let d = self.s.rng.gen_range(120.0..200.0);
        let (cx, cy) = self.centre(0.5 * d + 20.0);
        let a0: f64 = self.s.rng.gen_range(-10.0f64..10.0);
        let turn: f64 =
            self.s.rng.gen_range(30.0..40.0) * if self.s.rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        let deg_per_s = self.s.rng.gen_range(45.0..90.0);
        let steps = 8;
        let per = frames(turn.abs() / deg_per_s / f64::from(steps));
        let pts = |deg: f64| {
            let (s, c) = deg.to_radians().sin_cos();
            [
                (cx - 0.5 * d * c, cy - 0.5 * d * s),
                (cx + 0.5 * d * c, cy + 0.5 * d * s),
            ]
        };
        let path: Vec<(u32, [(f64, f64); 2])> = (0..=steps)
            .map(|k| {
                let f = if k == 0 { 0 } else { per };
                (f, pts(a0 + turn * f64::from(k) / f64::from(steps)))
            })
            .collect();
        self.two_hands(&path);
        // The turn in display coordinates: measure it through the display map.
        let disp = |p: (f64, f64)| self.s.rig.display.to_uv(p.0 as f32, p.1 as f32);
        let [a, b] = pts(a0);
        let [c, e] = pts(a0 + turn);
        let (a, b, c, e) = (disp(a), disp(b), disp(c), disp(e));
        let v0 = (b.0 - a.0, b.1 - a.1);
        let v1 = (e.0 - c.0, e.1 - c.1);
        (v0.0 * v1.1 - v0.1 * v1.0)
            .atan2(v0.0 * v1.0 + v0.1 * v1.1)
            .to_degrees()
    }

    fn pan(&mut self) {
        let spacing = self.s.rng.gen_range(55.0..75.0);
        let dist = self.s.rng.gen_range(130.0..250.0);
        let (cx, cy) = self.centre(0.5 * dist + spacing);
        let a: f64 = self.s.rng.gen_range(0.0..std::f64::consts::TAU);
        let (ex, ey) = (a.cos(), a.sin());
        let yaw = self.yaw(15.0);
        let pitch = self.pitch();
        let (mut t, left) = self.hand(2, spacing);
        let l = little(yaw, left);
        let p0 = Pose {
            x: cx - 0.5 * dist * ex - 0.5 * spacing * l.0,
            y: cy - 0.5 * dist * ey - 0.5 * spacing * l.1,
            h: self.floor,
            yaw,
            pitch,
        };
        let p1 = Pose {
            x: p0.x + dist * ex,
            y: p0.y + dist * ey,
            ..p0
        };
        let speed = self.s.rng.gen_range(100.0..200.0);
        let high = self.approach();
        t.key(self.s.frame, p0.with_h(high), Ease::Smooth);
        t.then(self.s.rng.gen_range(6..10), p0, Ease::Linear);
        t.then(self.s.rng.gen_range(3..6), p0, Ease::Smooth);
        t.then(frames(dist / speed), p1, Ease::Smooth);
        t.then(self.s.rng.gen_range(3..6), p1, Ease::Smooth);
        t.then(self.s.rng.gen_range(6..10), p1.with_h(high), Ease::Smooth);
        self.tracks.push(t);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_class_is_performed_and_hovering_never_touches() {
        let rig = Rig::wall();
        let g = sequences(&rig, 2, 1, 3);
        assert_eq!(g.truth.len(), 13 * 3);
        for c in GestureClass::ALL {
            assert_eq!(g.truth.iter().filter(|t| t.class == c).count(), 3);
        }
        let mut prev_end = 0;
        for t in &g.truth {
            assert!(t.frame_start > prev_end, "instances do not overlap");
            prev_end = t.frame_end;
            let mut most = 0;
            for f in t.frame_start..=t.frame_end {
                let truth = g.scenario.truth(f);
                let touching: Vec<_> = truth.contacts.iter().filter(|c| c.touching).collect();
                if t.hover {
                    assert!(touching.is_empty(), "{t:?} frame {f}");
                    for c in &truth.contacts {
                        assert!(c.height_mm >= 9.9, "{t:?}: {c:?}");
                    }
                }
                assert!(touching.iter().all(|c| c.in_workspace), "{t:?} frame {f}");
                most = most.max(touching.len());
            }
            if !t.hover {
                assert_eq!(most, usize::from(t.class.fingers()), "{t:?}");
            }
        }
        assert!(g.scenario.len() > prev_end);
    }

    #[test]
    fn sequences_are_deterministic() {
        let rig = Rig::wall();
        assert_eq!(sequences(&rig, 1, 1, 9), sequences(&rig, 1, 1, 9));
        assert_ne!(
            sequences(&rig, 1, 1, 9).truth,
            sequences(&rig, 1, 1, 10).truth
        );
    }
}
