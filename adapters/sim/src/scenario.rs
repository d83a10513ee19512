//! Scripted recordings with ground truth: hands move through keyframes, frames
//! are rendered on demand, 30 frames a second.
//!
//! Every builder is deterministic from its `seed`: hand sizes, poses, paths
//! and the sensor noise. A [`Scenario`] holds only the script (a few kB per
//! minute), so long runs are rendered one frame at a time
//! ([`Scenario::render_frame`], [`Scenario::frames`]); [`Scenario::record`]
//! renders everything into memory on all cores.

use std::cell::RefCell;

use omnisurf_core::camera::Intrinsics;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

use crate::array::SensorArray;
use crate::hand::{FingerPose, Hand, HandShape, Scene};
use crate::math::{mix64, smoothstep};
use crate::render::{render, Noise, Scratch};
use crate::rig::{polygon_contains, Rig};

/// Frames per second of every scenario.
pub const FPS: u32 = 30;

/// Timestamp of frame `i` at 30 fps, microseconds (rounded to the nearest,
/// as `omnisurf_replay::default_t_us` assumes).
pub fn frame_time_us(i: u32) -> u64 {
    let fps = u64::from(FPS);
    (u64::from(i) * 1_000_000 + fps / 2) / fps
}

/// Ground truth for one finger in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactTruth {
    /// Stable finger id (unique within a scenario; a new hand gets new ids).
    pub finger: u32,
    /// Display coordinates of the contact point (the surface point under the
    /// finger's lowest point).
    pub u: f32,
    /// Display coordinates of the contact point.
    pub v: f32,
    /// Surface coordinates of the contact point, mm.
    pub x_mm: f32,
    /// Surface coordinates of the contact point, mm.
    pub y_mm: f32,
    /// Height of the finger's lowest point above the surface, mm.
    pub height_mm: f32,
    /// `height_mm <= TOUCH_HEIGHT_MM` (0.5 mm).
    pub touching: bool,
    /// Camera depth (z along the optical axis) of the contact point, mm.
    pub depth_mm: f32,
    /// Depth-image point (column, row) where the contact point projects.
    pub image: Option<(f32, f32)>,
    /// Whether the contact point lies inside the rig's workspace polygon.
    pub in_workspace: bool,
}

/// Ground truth for one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTruth {
    /// Frame index.
    pub frame: u32,
    /// Timestamp, microseconds.
    pub t_us: u64,
    /// Index into the scenario's targets of the target held in this frame.
    pub target: Option<u32>,
    /// Every extended finger in view, touching or not.
    pub contacts: Vec<ContactTruth>,
}

/// A span of frames in which one fingertip is held still at a display point
/// (a calibration / grid target, or a sensitivity hold at `height_mm`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetSpan {
    /// First frame of the hold.
    pub frame_start: u32,
    /// Last frame of the hold (inclusive).
    pub frame_end: u32,
    /// Display coordinates of the target.
    pub u: f32,
    /// Display coordinates of the target.
    pub v: f32,
    /// Height of the fingertip during the hold, mm (0 for touches).
    pub height_mm: f32,
    /// Which target point this is (grid index; repeated holds share it).
    pub point: u32,
}

/// A scenario rendered into memory.
#[derive(Debug, Clone, PartialEq)]
pub struct SimRecording {
    /// Scenario name.
    pub name: String,
    /// Depth camera intrinsics.
    pub camera: Intrinsics,
    /// Size of one depth unit, mm.
    pub depth_unit_mm: f32,
    /// Image width.
    pub width: u16,
    /// Image height.
    pub height: u16,
    /// Depth frames, row-major, 0 = no reading.
    pub frames: Vec<Vec<u16>>,
    /// Timestamps, microseconds.
    pub t_us: Vec<u64>,
    /// Ground truth, one per frame.
    pub truth: Vec<FrameTruth>,
    /// Target spans (calibration, grid, sensitivity).
    pub targets: Vec<TargetSpan>,
    /// The rig it was rendered with (its ground truth: pose, display, zone).
    pub rig: Rig,
}

/// How a pose moves from one key to the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Ease {
    /// Constant velocity (drags, traces).
    Linear,
    /// Starts and stops at rest (descents, lifts, moves between targets).
    Smooth,
}

/// Reference pose of a hand: the first extended finger's contact point and
/// height, the fingers' yaw and pitch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pose {
    pub(crate) x: f64,
    pub(crate) y: f64,
    pub(crate) h: f64,
    pub(crate) yaw: f64,
    pub(crate) pitch: f64,
}

impl Pose {
    fn lerp(&self, o: &Self, t: f64) -> Self {
        let l = |a: f64, b: f64| a + (b - a) * t;
        Self {
            x: l(self.x, o.x),
            y: l(self.y, o.y),
            h: l(self.h, o.h),
            yaw: l(self.yaw, o.yaw),
            pitch: l(self.pitch, o.pitch),
        }
    }

    pub(crate) fn with_h(mut self, h: f64) -> Self {
        self.h = h;
        self
    }

    pub(crate) fn at(mut self, x: f64, y: f64) -> Self {
        self.x = x;
        self.y = y;
        self
    }

    fn dist(&self, o: &Self) -> f64 {
        (self.x - o.x).hypot(self.y - o.y)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Key {
    frame: u32,
    pose: Pose,
    /// Interpolation towards the next key.
    ease: Ease,
}

/// An extended finger of a track: its id and offset from the reference pose
/// (across the hand towards the little finger, and along the finger).
#[derive(Debug, Clone, Copy, PartialEq)]
struct FingerSlot {
    id: u32,
    across: f64,
    along: f64,
    dh: f64,
}

/// One hand from its first key to its last.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Track {
    shape: HandShape,
    first_slot: u8,
    pub(crate) curled: bool,
    fingers: Vec<FingerSlot>,
    keys: Vec<Key>,
}

impl Track {
    pub(crate) fn key(&mut self, frame: u32, pose: Pose, ease: Ease) {
        if let Some(last) = self.keys.last_mut() {
            if frame <= last.frame {
                last.pose = pose;
                last.ease = ease;
                return;
            }
        }
        self.keys.push(Key { frame, pose, ease });
    }

    /// Adds a key `frames` after the last one.
    pub(crate) fn then(&mut self, frames: u32, pose: Pose, ease: Ease) {
        let f = self.end() + frames.max(1);
        self.key(f, pose, ease);
    }

    /// Heights of the extended fingers above the reference pose's, in order.
    pub(crate) fn set_finger_heights(&mut self, dh: &[f64]) {
        for (f, &d) in self.fingers.iter_mut().zip(dh) {
            f.dh = d;
        }
    }

    fn start(&self) -> u32 {
        self.keys.first().map_or(0, |k| k.frame)
    }

    pub(crate) fn end(&self) -> u32 {
        self.keys.last().map_or(0, |k| k.frame)
    }

    fn pose_at(&self, frame: u32) -> Option<Pose> {
        let idx = self.keys.partition_point(|k| k.frame <= frame);
        let k0 = self.keys.get(idx.checked_sub(1)?)?;
        let Some(k1) = self.keys.get(idx) else {
            return (frame == k0.frame).then_some(k0.pose);
        };
        let t = f64::from(frame - k0.frame) / f64::from(k1.frame - k0.frame);
        let t = match k0.ease {
            Ease::Linear => t,
            Ease::Smooth => smoothstep(t),
        };
        Some(k0.pose.lerp(&k1.pose, t))
    }

    fn hand_at(&self, frame: u32) -> Option<Hand> {
        let p = self.pose_at(frame)?;
        let (s, c) = p.yaw.to_radians().sin_cos();
        let right = (s, -c);
        let little = if self.shape.left {
            (-right.0, -right.1)
        } else {
            right
        };
        let fingers = self
            .fingers
            .iter()
            .map(|f| FingerPose {
                id: f.id,
                contact_mm: [
                    (p.x + little.0 * f.across + c * f.along) as f32,
                    (p.y + little.1 * f.across + s * f.along) as f32,
                ],
                height_mm: (p.h + f.dh).max(0.0) as f32,
                yaw_deg: p.yaw as f32,
                pitch_deg: p.pitch as f32,
            })
            .collect();
        Some(Hand {
            shape: self.shape,
            fingers,
            first_slot: self.first_slot,
            curled: self.curled,
        })
    }
}

/// A scripted recording: a rig, a sensor model and hands moving through keys.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name ("calibration-wall", "grid", …).
    pub name: String,
    /// The camera rig.
    pub rig: Rig,
    /// The sensor model (default: [`Noise::default`]).
    pub noise: Noise,
    /// Seed of the script and of the noise.
    pub seed: u64,
    /// Number of frames.
    pub n_frames: u32,
    /// Target spans, in frame order.
    pub targets: Vec<TargetSpan>,
    /// More sensor effects after the renderer's (correlated noise, depth
    /// jitter, clustered dropouts, flying pixels at every depth edge);
    /// `None` for every preset scenario.
    pub extra: Option<crate::sensor::SensorExtra>,
    tracks: Vec<Track>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

impl Scenario {
    /// Number of frames.
    pub fn len(&self) -> u32 {
        self.n_frames
    }

    /// Whether there are no frames.
    pub fn is_empty(&self) -> bool {
        self.n_frames == 0
    }

    /// Pixels per frame.
    pub fn frame_len(&self) -> usize {
        usize::from(self.rig.intrinsics.width) * usize::from(self.rig.intrinsics.height)
    }

    /// The first `n` frames only (targets that end later are dropped).
    pub fn take(mut self, n: u32) -> Self {
        self.n_frames = self.n_frames.min(n);
        let end = self.n_frames;
        self.targets.retain(|t| t.frame_end < end);
        self
    }

    /// The same script seen through another sensor model.
    pub fn with_noise(mut self, noise: Noise) -> Self {
        self.noise = noise;
        self
    }

    /// The same hands seen by sensor `sensor` of an array, `rig`: its pose
    /// and workspace, and noise of its own.
    pub fn seen_by(&self, rig: &Rig, sensor: u8) -> Self {
        Self {
            name: format!("{}-{}", self.name, rig.name),
            rig: rig.clone(),
            seed: mix64(self.seed ^ mix64(0xA77A_0000 + u64::from(sensor))),
            ..self.clone()
        }
    }

    /// Timestamp of frame `i`, microseconds.
    pub fn t_us(&self, i: u32) -> u64 {
        frame_time_us(i)
    }

    /// The hands in frame `i`.
    pub fn scene(&self, i: u32) -> Scene {
        let hands = self
            .tracks
            .iter()
            .filter(|t| t.start() <= i && i <= t.end())
            .filter_map(|t| t.hand_at(i))
            .collect();
        Scene { hands }
    }

    /// Ground truth of frame `i`.
    pub fn truth(&self, i: u32) -> FrameTruth {
        let scene = self.scene(i);
        let rig = &self.rig;
        let contacts = scene
            .hands
            .iter()
            .flat_map(|h| h.fingers.iter())
            .map(|f| {
                let [x, y] = f.contact_mm;
                let (u, v) = rig.display.to_uv(x, y);
                ContactTruth {
                    finger: f.id,
                    u,
                    v,
                    x_mm: x,
                    y_mm: y,
                    height_mm: f.height_mm,
                    touching: f.touching(),
                    depth_mm: rig.camera_depth([x, y, rig.relief.height(x, y)]),
                    image: rig.project_world([x, y, rig.relief.height(x, y)]),
                    in_workspace: rig.workspace_contains(x, y),
                }
            })
            .collect();
        let k = self.targets.partition_point(|t| t.frame_start <= i);
        let target = k
            .checked_sub(1)
            .and_then(|k| self.targets.get(k).map(|t| (k, t)))
            .and_then(|(k, t)| (i <= t.frame_end).then_some(k as u32));
        FrameTruth {
            frame: i,
            t_us: self.t_us(i),
            target,
            contacts,
        }
    }

    /// Seed of the noise of frame `i`.
    fn frame_seed(&self, i: u32) -> u64 {
        mix64(self.seed ^ 0x5EED_F4A3_0000_0000 ^ mix64(u64::from(i)))
    }

    /// Renders frame `i` into `out` (`frame_len()` pixels), reusing `scratch`.
    pub fn render_frame_with(&self, i: u32, out: &mut [u16], scratch: &mut Scratch) {
        let scene = self.scene(i);
        render(
            &self.rig,
            &self.noise,
            &scene,
            self.frame_seed(i),
            out,
            scratch,
        );
        if let Some(extra) = &self.extra {
            extra.apply(&self.rig, out, self.frame_seed(i));
        }
    }

    /// The same script with more sensor effects (see [`Scenario::extra`]).
    pub fn with_extra(mut self, extra: Option<crate::sensor::SensorExtra>) -> Self {
        self.extra = extra;
        self
    }

    /// Renders frame `i` into `out` (`frame_len()` pixels).
    pub fn render_frame(&self, i: u32, out: &mut [u16]) {
        SCRATCH.with(|s| match s.try_borrow_mut() {
            Ok(mut s) => self.render_frame_with(i, out, &mut s),
            Err(_) => self.render_frame_with(i, out, &mut Scratch::default()),
        });
    }

    /// The frames one at a time: `(index, depth)`; memory stays at one frame.
    pub fn frames(&self) -> impl Iterator<Item = (u32, Vec<u16>)> + '_ {
        let mut scratch = Scratch::default();
        (0..self.n_frames).map(move |i| {
            let mut buf = vec![0u16; self.frame_len()];
            self.render_frame_with(i, &mut buf, &mut scratch);
            (i, buf)
        })
    }

    /// Renders frames `range` into memory on all cores, in order.
    pub fn render_range(&self, range: core::ops::Range<u32>) -> Vec<Vec<u16>> {
        let n = range.len();
        let threads = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .clamp(1, 16)
            .min(n.max(1));
        let chunk = n.div_ceil(threads).max(1);
        let start = range.start;
        let mut out: Vec<Vec<u16>> = Vec::with_capacity(n);
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..threads)
                .map(|k| {
                    let lo = start + (k * chunk).min(n) as u32;
                    let hi = start + ((k + 1) * chunk).min(n) as u32;
                    s.spawn(move || {
                        let mut scratch = Scratch::default();
                        (lo..hi)
                            .map(|i| {
                                let mut buf = vec![0u16; self.frame_len()];
                                self.render_frame_with(i, &mut buf, &mut scratch);
                                buf
                            })
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            for (k, h) in handles.into_iter().enumerate() {
                match h.join() {
                    Ok(frames) => out.extend(frames),
                    Err(_) => {
                        // A worker cannot panic (rendering does not), but stay whole.
                        let lo = start + (k * chunk).min(n) as u32;
                        let hi = start + ((k + 1) * chunk).min(n) as u32;
                        out.extend((lo..hi).map(|i| {
                            let mut buf = vec![0u16; self.frame_len()];
                            self.render_frame(i, &mut buf);
                            buf
                        }));
                    }
                }
            }
        });
        out
    }

    /// Renders everything into memory (all cores).
    pub fn record(&self) -> SimRecording {
        let k = &self.rig.intrinsics;
        SimRecording {
            name: self.name.clone(),
            camera: *k,
            depth_unit_mm: self.rig.depth_unit_mm,
            width: k.width,
            height: k.height,
            frames: self.render_range(0..self.n_frames),
            t_us: (0..self.n_frames).map(frame_time_us).collect(),
            truth: (0..self.n_frames).map(|i| self.truth(i)).collect(),
            targets: self.targets.clone(),
            rig: self.rig.clone(),
        }
    }
}

// ---------------------------------------------------------------------------
// Script building

pub(crate) struct Script {
    pub(crate) rig: Rig,
    pub(crate) rng: SmallRng,
    pub(crate) tracks: Vec<Track>,
    targets: Vec<TargetSpan>,
    next_finger: u32,
    /// First free frame.
    pub(crate) frame: u32,
    /// The workspace shrunk towards its centre, where paths stay.
    inner: Vec<[f32; 2]>,
}

fn frames_for(dist_mm: f64, speed_mm_s: f64) -> u32 {
    ((dist_mm / speed_mm_s.max(1.0)) * f64::from(FPS))
        .ceil()
        .clamp(1.0, 1e6) as u32
}

fn secs(s: f64) -> u32 {
    (s * f64::from(FPS)).round().max(1.0) as u32
}

impl Script {
    pub(crate) fn new(rig: Rig, seed: u64, salt: u64) -> Self {
        let inner = shrink(&rig.workspace, 0.9);
        Self {
            rig,
            rng: SmallRng::seed_from_u64(mix64(seed ^ mix64(salt))),
            tracks: Vec::new(),
            targets: Vec::new(),
            next_finger: 1,
            frame: 0,
            inner,
        }
    }

    pub(crate) fn finish(mut self, name: &str, seed: u64, tail: u32) -> Scenario {
        let end = self
            .tracks
            .iter()
            .map(Track::end)
            .max()
            .unwrap_or(0)
            .max(self.frame)
            + tail;
        self.targets.sort_by_key(|t| t.frame_start);
        Scenario {
            name: name.into(),
            rig: self.rig,
            noise: Noise::default(),
            seed,
            n_frames: end,
            targets: self.targets,
            extra: None,
            tracks: self.tracks,
        }
    }

    /// The id the next finger will get.
    pub(crate) fn next_finger_id(&self) -> u32 {
        self.next_finger
    }

    /// A new track of `n` parallel fingers `spacing` mm apart.
    pub(crate) fn track(
        &mut self,
        shape: HandShape,
        first_slot: u8,
        n: usize,
        spacing: f64,
    ) -> Track {
        let fingers = (0..n)
            .map(|k| {
                let id = self.next_finger;
                self.next_finger += 1;
                FingerSlot {
                    id,
                    across: k as f64 * spacing,
                    along: 0.0,
                    dh: 0.0,
                }
            })
            .collect();
        Track {
            shape,
            first_slot,
            curled: true,
            fingers,
            keys: Vec::new(),
        }
    }

    fn random_slot(&mut self) -> u8 {
        match self.rng.gen_range(0..20) {
            0..=13 => 0,
            14..=18 => 1,
            _ => 2,
        }
    }

    pub(crate) fn random_yaw(&mut self, spread: f64) -> f64 {
        f64::from(self.rig.user_yaw_deg) + self.rng.gen_range(-spread..=spread)
    }

    pub(crate) fn random_pitch(&mut self) -> f64 {
        self.rng.gen_range(30.0..70.0)
    }

    fn inside(&self, x: f64, y: f64) -> bool {
        polygon_contains(&self.inner, x as f32, y as f32)
    }

    pub(crate) fn random_point(&mut self) -> (f64, f64) {
        let (x0, x1, y0, y1) = bounds(&self.inner);
        for _ in 0..200 {
            let x = self.rng.gen_range(x0..=x1);
            let y = self.rng.gen_range(y0..=y1);
            if self.inside(x, y) {
                return (x, y);
            }
        }
        let (cx, cy) = self.rig.workspace_centre();
        (f64::from(cx), f64::from(cy))
    }

    /// A point about `dist` mm from (x, y) in a random direction, inside.
    pub(crate) fn random_step(&mut self, x: f64, y: f64, dist: f64) -> (f64, f64) {
        for _ in 0..40 {
            let a: f64 = self.rng.gen_range(0.0..std::f64::consts::TAU);
            let (nx, ny) = (x + dist * a.cos(), y + dist * a.sin());
            if self.inside(nx, ny) {
                return (nx, ny);
            }
        }
        let (cx, cy) = self.rig.workspace_centre();
        let (dx, dy) = (f64::from(cx) - x, f64::from(cy) - y);
        let l = dx.hypot(dy).max(1e-6);
        let d = dist.min(l);
        (x + dx / l * d, y + dy / l * d)
    }

    /// The surface point at fractions of the display (or of the rig's
    /// target area, if it has one).
    pub(crate) fn display_xy(&self, fu: f32, fv: f32) -> (f64, f64) {
        let d = &self.rig.display;
        let [u0, v0, u1, v1] = self.rig.targets_uv.unwrap_or([
            0.0,
            0.0,
            f32::from(d.width_px),
            f32::from(d.height_px),
        ]);
        let (x, y) = d.from_uv(u0 + fu * (u1 - u0), v0 + fv * (v1 - v0));
        (f64::from(x), f64::from(y))
    }

    pub(crate) fn push_target(&mut self, start: u32, end: u32, x: f64, y: f64, h: f64, point: u32) {
        let (u, v) = self.rig.display.to_uv(x as f32, y as f32);
        self.targets.push(TargetSpan {
            frame_start: start,
            frame_end: end,
            u,
            v,
            height_mm: h as f32,
            point,
        });
    }
}

fn bounds(poly: &[[f32; 2]]) -> (f64, f64, f64, f64) {
    let mut b = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in poly {
        let (x, y) = (f64::from(p[0]), f64::from(p[1]));
        b = (b.0.min(x), b.1.max(x), b.2.min(y), b.3.max(y));
    }
    b
}

fn shrink(poly: &[[f32; 2]], k: f32) -> Vec<[f32; 2]> {
    let n = poly.len().max(1) as f32;
    let cx = poly.iter().map(|p| p[0]).sum::<f32>() / n;
    let cy = poly.iter().map(|p| p[1]).sum::<f32>() / n;
    poly.iter()
        .map(|p| [cx + k * (p[0] - cx), cy + k * (p[1] - cy)])
        .collect()
}

/// x range of a convex polygon at height y.
fn x_range(poly: &[[f32; 2]], y: f32) -> Option<(f32, f32)> {
    let n = poly.len();
    let mut r: Option<(f32, f32)> = None;
    for i in 0..n {
        let (Some(a), Some(b)) = (poly.get(i), poly.get((i + 1) % n)) else {
            continue;
        };
        if (a[1] <= y && b[1] >= y) || (b[1] <= y && a[1] >= y) {
            let x = if (b[1] - a[1]).abs() < 1e-6 {
                a[0]
            } else {
                a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
            };
            r = Some(r.map_or((x, x), |(lo, hi)| (lo.min(x), hi.max(x))));
        }
    }
    r
}

/// Salt per scenario kind, so different scenarios with one seed differ.
mod salt {
    pub const CALIBRATION: u64 = 1;
    pub const GRID: u64 = 2;
    pub const SENSITIVITY: u64 = 3;
    pub const EPISODES: u64 = 4;
    pub const HOVER: u64 = 5;
    pub const MULTI: u64 = 6;
    pub const FIG4: u64 = 7;
    pub const DEMO: u64 = 8;
    pub const CROSSINGS: u64 = 9;
}

/// Calibration (TR-459 Sec. 3.1), for any rig: a fingertip traced, touching,
/// around the workspace boundary and in a serpentine over it (for the plane fit
/// and the hull Q), then 13 targets held 20 frames each — a 3x3 grid at 10, 50
/// and 90 % of the display's width and height plus four at 30/70 % — with the
/// hand lifted out of view between them and its pose varied a little.
pub fn calibration(rig: &Rig, seed: u64) -> Scenario {
    let mut s = Script::new(rig.clone(), seed, salt::CALIBRATION);
    let shape = HandShape::random(&mut s.rng);
    let base_yaw = s.random_yaw(20.0);
    let base_pitch: f64 = s.rng.gen_range(38.0..58.0);
    // Trace: boundary (inset 3 %) then serpentine rows.
    let edge = shrink(&s.rig.workspace, 0.97);
    let mut path: Vec<(f64, f64)> = edge
        .iter()
        .map(|p| (f64::from(p[0]), f64::from(p[1])))
        .collect();
    if let Some(&first) = path.first() {
        path.push(first);
    }
    let (_, _, y0, y1) = bounds(&edge);
    let rows = 6;
    for k in 0..rows {
        let y = y0 + (y1 - y0) * (k as f64 + 0.5) / rows as f64;
        if let Some((a, b)) = x_range(&edge, y as f32) {
            let (a, b) = (f64::from(a), f64::from(b));
            if k % 2 == 0 {
                path.extend([(a, y), (b, y)]);
            } else {
                path.extend([(b, y), (a, y)]);
            }
        }
    }
    let mut t = s.track(shape, 0, 1, 0.0);
    let (px, py) = path.first().copied().unwrap_or((0.0, 1000.0));
    let start = Pose {
        x: px,
        y: py,
        h: 60.0,
        yaw: base_yaw,
        pitch: base_pitch,
    };
    t.key(s.frame + 5, start, Ease::Smooth);
    t.then(12, start.with_h(0.0), Ease::Linear);
    let speed = 350.0;
    let mut prev = start.with_h(0.0);
    for &(x, y) in path.iter().skip(1) {
        let yaw = base_yaw + s.rng.gen_range(-12.0..12.0);
        let pitch = (base_pitch + s.rng.gen_range(-8.0..8.0)).clamp(30.0, 70.0);
        let next = Pose {
            x,
            y,
            h: 0.0,
            yaw,
            pitch,
        };
        t.then(frames_for(prev.dist(&next), speed), next, Ease::Linear);
        prev = next;
    }
    t.then(12, prev.with_h(80.0), Ease::Smooth);
    s.frame = t.end() + 1;
    s.tracks.push(t);
    // Targets.
    let mut fr: Vec<(f32, f32)> = Vec::new();
    for fv in [0.1, 0.5, 0.9] {
        for fu in [0.1, 0.5, 0.9] {
            fr.push((fu, fv));
        }
    }
    fr.extend([(0.3, 0.3), (0.7, 0.3), (0.7, 0.7), (0.3, 0.7)]);
    for (k, (fu, fv)) in fr.into_iter().enumerate() {
        let (x, y) = s.display_xy(fu, fv);
        let yaw = base_yaw + s.rng.gen_range(-10.0..10.0);
        let pitch = (base_pitch + s.rng.gen_range(-8.0..8.0)).clamp(30.0, 70.0);
        let pose = Pose {
            x,
            y,
            h: 0.0,
            yaw,
            pitch,
        };
        let mut t = s.track(shape, 0, 1, 0.0);
        t.key(s.frame + 10, pose.with_h(60.0), Ease::Smooth);
        t.then(10, pose, Ease::Linear);
        let hs = t.end();
        t.then(19, pose, Ease::Smooth);
        let he = t.end();
        t.then(10, pose.with_h(60.0), Ease::Smooth);
        s.push_target(hs, he, x, y, 0.0, k as u32);
        s.frame = t.end() + 1;
        s.tracks.push(t);
    }
    let name = format!("calibration-{}", rig.name);
    s.finish(&name, seed, 10)
}

/// Paper experiment 1 (TR-459 Sec. 4.1.1) on [`Rig::wall`]: 160 targets, a 16 x 10
/// grid over the display inset 5 % from its edges, visited in serpentine order;
/// each is touched and held 12 frames, the finger lifted to 45 mm between.
/// `FrameTruth::target` says which target is held.
pub fn grid(seed: u64) -> Scenario {
    grid_on(&Rig::wall(), seed)
}

/// [`grid`] on another rig.
pub fn grid_on(rig: &Rig, seed: u64) -> Scenario {
    let mut s = Script::new(rig.clone(), seed, salt::GRID);
    let shape = HandShape::random(&mut s.rng);
    let slot = s.random_slot();
    let base_yaw = s.random_yaw(20.0);
    let base_pitch: f64 = s.rng.gen_range(35.0..60.0);
    let (nu, nv) = (16, 10);
    let mut t = s.track(shape, slot, 1, 0.0);
    t.first_slot = slot;
    let mut prev: Option<Pose> = None;
    for j in 0..nv {
        for k in 0..nu {
            let i = if j % 2 == 0 { k } else { nu - 1 - k };
            let fu = 0.05 + 0.9 * i as f32 / (nu - 1) as f32;
            let fv = 0.05 + 0.9 * j as f32 / (nv - 1) as f32;
            let (x, y) = s.display_xy(fu, fv);
            let yaw = base_yaw + s.rng.gen_range(-10.0..10.0);
            let pitch = (base_pitch + s.rng.gen_range(-7.0..7.0)).clamp(30.0, 70.0);
            let pose = Pose {
                x,
                y,
                h: 0.0,
                yaw,
                pitch,
            };
            match prev {
                None => t.key(s.frame + 5, pose.with_h(45.0), Ease::Smooth),
                Some(p) => t.then(
                    frames_for(p.dist(&pose), 450.0).max(5),
                    pose.with_h(45.0),
                    Ease::Smooth,
                ),
            }
            t.then(8, pose, Ease::Linear);
            let hs = t.end();
            t.then(11, pose, Ease::Smooth);
            let he = t.end();
            t.then(8, pose.with_h(45.0), Ease::Smooth);
            s.push_target(hs, he, x, y, 0.0, (j * nu + i) as u32);
            prev = Some(pose.with_h(45.0));
        }
    }
    s.frame = t.end() + 1;
    s.tracks.push(t);
    s.finish("grid", seed, 5)
}

/// Heights of the sensitivity experiment (TR-459 Sec. 4.2), mm.
pub const SENSITIVITY_HEIGHTS_MM: [f32; 5] = [0.0, 3.16, 6.33, 9.5, 19.0];

/// Paper experiment 4.2 on [`Rig::bench`]: the 16 grid points x heights
/// [`SENSITIVITY_HEIGHTS_MM`]; the finger comes down from 80 mm, is held still
/// 15 frames at the height, goes back up and out of view. (The Lego blocks of
/// the paper are not rendered, as the paper removed them from the depth.)
/// One target span per hold, with its height; `point` is the grid index.
pub fn sensitivity(seed: u64) -> Scenario {
    sensitivity_on(&Rig::bench(), seed)
}

/// [`sensitivity`] on another rig (its [`Rig::sensitivity_points`]).
pub fn sensitivity_on(rig: &Rig, seed: u64) -> Scenario {
    let mut s = Script::new(rig.clone(), seed, salt::SENSITIVITY);
    let shape = HandShape::random(&mut s.rng);
    let slot = s.random_slot();
    let base_yaw = s.random_yaw(20.0);
    let base_pitch: f64 = s.rng.gen_range(35.0..60.0);
    for (k, [x, y]) in rig.sensitivity_points().into_iter().enumerate() {
        for h in SENSITIVITY_HEIGHTS_MM {
            let yaw = base_yaw + s.rng.gen_range(-10.0..10.0);
            let pitch = (base_pitch + s.rng.gen_range(-7.0..7.0)).clamp(30.0, 70.0);
            let pose = Pose {
                x: f64::from(x),
                y: f64::from(y),
                h: f64::from(h),
                yaw,
                pitch,
            };
            let mut t = s.track(shape, slot, 1, 0.0);
            t.key(s.frame + 6, pose.with_h(80.0), Ease::Smooth);
            t.then(12, pose, Ease::Linear);
            let hs = t.end();
            t.then(14, pose, Ease::Smooth);
            let he = t.end();
            t.then(12, pose.with_h(80.0), Ease::Smooth);
            s.push_target(hs, he, pose.x, pose.y, pose.h, k as u32);
            s.frame = t.end() + 1;
            s.tracks.push(t);
        }
    }
    s.finish("sensitivity", seed, 6)
}

/// Random touch episodes for precision and recall, at least `duration_s` long:
/// a new random hand (size, finger, yaw, pitch) per episode comes in at ~60 mm,
/// descends, touches, holds or drags along a path for 0.3–2 s, lifts, hovers,
/// maybe touches again, and leaves; about a quarter of the time is hover-only
/// periods at 10–40 mm (for false touches per minute).
pub fn episodes(rig: &Rig, duration_s: f32, seed: u64) -> Scenario {
    let mut s = Script::new(rig.clone(), seed, salt::EPISODES);
    let total = secs(f64::from(duration_s.max(0.0)));
    while s.frame < total {
        if s.rng.gen_bool(0.25) {
            hover_period(&mut s, 2.0, 6.0);
        } else {
            touch_episode(&mut s);
        }
        s.frame += secs(s.rng.gen_range(0.2..1.0));
    }
    let name = format!("episodes-{}", rig.name);
    s.finish(&name, seed, 0)
}

fn touch_episode(s: &mut Script) {
    let shape = HandShape::random(&mut s.rng);
    let slot = s.random_slot();
    let mut t = s.track(shape, slot, 1, 0.0);
    let (x, y) = s.random_point();
    let mut pose = Pose {
        x,
        y,
        h: s.rng.gen_range(50.0..70.0),
        yaw: s.random_yaw(30.0),
        pitch: s.random_pitch(),
    };
    t.key(s.frame, pose, Ease::Smooth);
    let touches = s.rng.gen_range(1..=3);
    for n in 0..touches {
        // Come down.
        let dwell = s.rng.gen_range(3..9);
        let dist = s.rng.gen_range(0.0..15.0);
        let (nx, ny) = s.random_step(pose.x, pose.y, dist);
        t.then(dwell, pose.at(nx, ny), Ease::Smooth);
        pose = pose.at(nx, ny).with_h(0.0);
        t.then(s.rng.gen_range(6..16), pose, Ease::Linear);
        // Hold or drag.
        let dur = s.rng.gen_range(0.3..2.0);
        if s.rng.gen_bool(0.5) {
            let steps = s.rng.gen_range(1..=3);
            let per = secs(dur / f64::from(steps));
            for _ in 0..steps {
                let dist = s.rng.gen_range(0.0..1.5);
                let (jx, jy) = s.random_step(pose.x, pose.y, dist);
                pose = pose.at(jx, jy);
                t.then(per, pose, Ease::Linear);
            }
        } else {
            let speed = s.rng.gen_range(50.0..300.0);
            let segs = s.rng.gen_range(1..=3);
            let per = dur / f64::from(segs);
            for _ in 0..segs {
                let (dx, dy) = s.random_step(pose.x, pose.y, speed * per);
                let yaw = pose.yaw + s.rng.gen_range(-8.0..8.0);
                let next = Pose {
                    x: dx,
                    y: dy,
                    yaw,
                    ..pose
                };
                t.then(secs(per), next, Ease::Linear);
                pose = next;
            }
        }
        // Lift and hover.
        pose = pose.with_h(s.rng.gen_range(40.0..80.0));
        t.then(s.rng.gen_range(6..16), pose, Ease::Smooth);
        if n + 1 < touches {
            let hover = s.rng.gen_range(0.3..2.0);
            let dist = s.rng.gen_range(10.0..150.0);
            let (hx, hy) = s.random_step(pose.x, pose.y, dist);
            pose = Pose {
                x: hx,
                y: hy,
                h: s.rng.gen_range(20.0..60.0),
                ..pose
            };
            t.then(secs(hover), pose, Ease::Smooth);
        }
    }
    s.frame = t.end() + 1;
    s.tracks.push(t);
}

/// A hand hovering at 10–40 mm for `lo`–`hi` seconds, never touching.
fn hover_period(s: &mut Script, lo: f64, hi: f64) {
    let shape = HandShape::random(&mut s.rng);
    let slot = s.random_slot();
    let mut t = s.track(shape, slot, 1, 0.0);
    let (x, y) = s.random_point();
    let mut pose = Pose {
        x,
        y,
        h: s.rng.gen_range(10.0..40.0),
        yaw: s.random_yaw(30.0),
        pitch: s.random_pitch(),
    };
    t.key(s.frame, pose, Ease::Smooth);
    let dur = s.rng.gen_range(lo..hi);
    let legs = s.rng.gen_range(2..=5);
    for _ in 0..legs {
        let dist = s.rng.gen_range(20.0..250.0);
        let (nx, ny) = s.random_step(pose.x, pose.y, dist);
        let yaw = pose.yaw + s.rng.gen_range(-10.0..10.0);
        let pitch = (pose.pitch + s.rng.gen_range(-8.0..8.0)).clamp(30.0, 70.0);
        pose = Pose {
            x: nx,
            y: ny,
            h: s.rng.gen_range(10.0..40.0),
            yaw,
            pitch,
        };
        t.then(secs(dur / f64::from(legs)), pose, Ease::Smooth);
    }
    s.frame = t.end() + 1;
    s.tracks.push(t);
}

/// Fingers hovering at 10–40 mm and moving around, never touching, for
/// `duration_s` seconds (a new hand every 2–8 s).
pub fn hover(rig: &Rig, duration_s: f32, seed: u64) -> Scenario {
    let mut s = Script::new(rig.clone(), seed, salt::HOVER);
    let total = secs(f64::from(duration_s.max(0.0)));
    while s.frame < total {
        hover_period(&mut s, 2.0, 8.0);
        s.frame += secs(s.rng.gen_range(0.1..0.5));
    }
    let name = format!("hover-{}", rig.name);
    s.finish(&name, seed, 0)
}

/// Two fingers of one hand, 50 mm apart, touching and tracing parallel lines
/// (TR-459 Sec. 4.3.1): lines along the view direction in the near, middle and
/// far parts of the workspace (fingers side by side), lines across it (one
/// finger behind the other: self-occlusion), and crossing cases (two hands
/// whose fingers pass each other in the image at different depths).
pub fn multi2(rig: &Rig, seed: u64) -> Scenario {
    multi(rig, 2, seed)
}

/// [`multi2`] with three fingers.
pub fn multi3(rig: &Rig, seed: u64) -> Scenario {
    multi(rig, 3, seed)
}

const MULTI_SPACING_MM: f64 = 50.0;

fn multi(rig: &Rig, n: usize, seed: u64) -> Scenario {
    let mut s = Script::new(rig.clone(), seed, salt::MULTI + n as u64);
    let (x0, x1, y0, y1) = bounds(&s.inner);
    let cx = 0.5 * (x0 + x1);
    let span = (n - 1) as f64 * MULTI_SPACING_MM;
    let len = 300.0f64.min(0.8 * (y1 - y0));
    let yaw0 = f64::from(rig.user_yaw_deg);
    // Along the view direction: fingers side by side across it.
    for region in 0..3 {
        let ys = y0 + 30.0 + (y1 - y0 - 60.0 - len) * f64::from(region) / 2.0;
        let shape = HandShape::random(&mut s.rng);
        let mut t = s.track(shape, 0, n, MULTI_SPACING_MM);
        t.curled = false;
        let yaw = yaw0 + s.rng.gen_range(-5.0..5.0);
        let pitch = s.rng.gen_range(35.0..60.0);
        // The reference finger is the first; centre the group on cx.
        let (sy, cy) = yaw.to_radians().sin_cos();
        let little = if shape.left { (-sy, cy) } else { (sy, -cy) };
        let x = cx - little.0 * span / 2.0;
        let (a, b) = if region % 2 == 0 {
            (ys, ys + len)
        } else {
            (ys + len, ys)
        };
        let p0 = Pose {
            x,
            y: a - little.1 * span / 2.0,
            h: 0.0,
            yaw,
            pitch,
        };
        let p1 = Pose {
            y: b - little.1 * span / 2.0,
            ..p0
        };
        trace(&mut s, t, &[p0, p1], 150.0);
    }
    // Across the view direction: one finger behind the other.
    for region in 0..3 {
        let yc = y0 + 60.0 + (y1 - y0 - 120.0 - span) * f64::from(region) / 2.0;
        let shape = HandShape::random(&mut s.rng);
        let mut t = s.track(shape, 0, n, MULTI_SPACING_MM);
        t.curled = false;
        // Pointing along -x so that "across the hand" is along the view.
        let mut yaw = 180.0 + s.rng.gen_range(-5.0..5.0);
        let cy = f64::to_radians(yaw).cos();
        let little_y = if shape.left { cy } else { -cy };
        if little_y < 0.0 {
            // Keep the first finger nearest the camera: turn the hand around.
            yaw -= 180.0;
        }
        let half = 0.5 * len.min(x1 - x0 - 100.0).max(100.0);
        let (xr0, xr1) = x_range(&s.inner, (yc + span) as f32)
            .zip(x_range(&s.inner, yc as f32))
            .map_or((cx - half, cx + half), |((a0, b0), (a1, b1))| {
                (f64::from(a0.max(a1)) + 20.0, f64::from(b0.min(b1)) - 20.0)
            });
        let (a, b) = ((cx - half).max(xr0), (cx + half).min(xr1));
        let (a, b) = if region % 2 == 0 { (a, b) } else { (b, a) };
        let pitch = s.rng.gen_range(35.0..60.0);
        let p0 = Pose {
            x: a,
            y: yc,
            h: 0.0,
            yaw,
            pitch,
        };
        let p1 = Pose { x: b, ..p0 };
        trace(&mut s, t, &[p0, p1], 150.0);
    }
    // Crossing: two hands, different depths, passing in the image.
    for (k, depth_gap) in [(0, 250.0), (1, 150.0)] {
        let yn = y0 + 80.0 + (y1 - y0 - 330.0) * f64::from(k) * 0.8;
        let yf = yn + depth_gap;
        let na = if n > 2 { n - 1 } else { 1 };
        let half = 0.35 * (x1 - x0);
        let yaw_a = yaw0 + s.rng.gen_range(-20.0..-5.0);
        let yaw_b = yaw0 + s.rng.gen_range(5.0..20.0);
        let sa = HandShape::random(&mut s.rng);
        let sb = HandShape::random(&mut s.rng);
        let mut ta = s.track(sa, 0, na, MULTI_SPACING_MM);
        let mut tb = s.track(sb, 1, 1, 0.0);
        ta.curled = false;
        let pitch_a = s.rng.gen_range(35.0..60.0);
        let pitch_b = s.rng.gen_range(35.0..60.0);
        let frames = frames_for(2.0 * half, 120.0);
        let start = s.frame + 5;
        for (t, from, to, y, yaw, pitch) in [
            (&mut ta, cx - half, cx + half, yn, yaw_a, pitch_a),
            (&mut tb, cx + half, cx - half, yf, yaw_b, pitch_b),
        ] {
            let p0 = Pose {
                x: from,
                y,
                h: 0.0,
                yaw,
                pitch,
            };
            t.key(start, p0.with_h(50.0), Ease::Smooth);
            t.then(10, p0, Ease::Linear);
            t.then(frames, Pose { x: to, ..p0 }, Ease::Linear);
            t.then(10, Pose { x: to, ..p0 }.with_h(50.0), Ease::Smooth);
        }
        s.frame = ta.end().max(tb.end()) + 10;
        s.tracks.push(ta);
        s.tracks.push(tb);
    }
    s.finish(&format!("multi{n}-{}", rig.name), seed, 5)
}

/// Comes down at the first pose, traces the poly-line at `speed` mm/s, lifts.
fn trace(s: &mut Script, mut t: Track, path: &[Pose], speed: f64) {
    let Some(&p0) = path.first() else { return };
    t.key(s.frame + 5, p0.with_h(50.0), Ease::Smooth);
    t.then(10, p0, Ease::Linear);
    let mut prev = p0;
    for &p in path.iter().skip(1) {
        t.then(frames_for(prev.dist(&p), speed), p, Ease::Linear);
        prev = p;
    }
    t.then(10, prev.with_h(50.0), Ease::Smooth);
    s.frame = t.end() + 10;
    s.tracks.push(t);
}

/// The case of TR-459 Fig. 4: two fingers of two hands, both touching, imaged
/// side by side and overlapping in the depth image but 300 mm apart in depth.
/// Held near and far in the workspace, then the far finger slides across
/// behind the near one.
pub fn fig4(rig: &Rig, seed: u64) -> Scenario {
    let mut s = Script::new(rig.clone(), seed, salt::FIG4);
    let (x0, x1, y0, y1) = bounds(&s.inner);
    let cx = 0.5 * (x0 + x1);
    let gap = 300.0;
    let k = rig.intrinsics;
    let (fx, ccx) = (f64::from(k.fx), f64::from(k.cx));
    let cases = [
        (y0 + 40.0, false),
        (0.5 * (y0 + y1) - gap / 2.0, false),
        ((y1 - gap - 20.0).max(y0), false),
        (y0 + 60.0, true),
    ];
    for (yn, slide) in cases {
        let yf = yn + gap;
        let sa = HandShape::random(&mut s.rng);
        let sb = HandShape::random(&mut s.rng);
        let mut ta = s.track(sa, 0, 1, 0.0);
        let mut tb = s.track(sb, 0, 1, 0.0);
        let yaw_a = s.random_yaw(15.0);
        let yaw_b = s.random_yaw(15.0);
        let pa = Pose {
            x: cx,
            y: yn,
            h: 0.0,
            yaw: yaw_a,
            pitch: s.rng.gen_range(35.0..60.0),
        };
        // Image column of the near finger, and where the far one is imaged
        // against it, a tenth of its width hidden.
        let za = f64::from(rig.camera_depth([cx as f32, yn as f32, 0.0]));
        let zb = f64::from(rig.camera_depth([cx as f32, yf as f32, 0.0]));
        let ua = ccx + fx * cx / za;
        let wa = 2.0 * f64::from(sa.tip_radius_mm) * fx / za;
        let wb = 2.0 * f64::from(sb.tip_radius_mm) * fx / zb;
        let ub = ua + 0.5 * wa + 0.4 * wb;
        let xb = (ub - ccx) * zb / fx;
        let pb = Pose {
            x: xb,
            y: yf,
            h: 0.0,
            yaw: yaw_b,
            pitch: s.rng.gen_range(35.0..60.0),
        };
        let start = s.frame + 5;
        ta.key(start, pa.with_h(50.0), Ease::Smooth);
        ta.then(10, pa, Ease::Linear);
        tb.key(start + 4, pb.with_h(50.0), Ease::Smooth);
        tb.then(10, pb, Ease::Linear);
        if slide {
            let reach = 2.5 * (xb - cx).abs().max(10.0) + 30.0;
            tb.then(
                30,
                Pose {
                    x: cx - reach,
                    ..pb
                },
                Ease::Linear,
            );
            tb.then(
                45,
                Pose {
                    x: cx + reach,
                    ..pb
                },
                Ease::Linear,
            );
            tb.then(20, pb, Ease::Linear);
        } else {
            tb.then(60, pb, Ease::Smooth);
        }
        let hold_end = tb.end();
        ta.key(hold_end, pa, Ease::Smooth);
        ta.then(10, pa.with_h(50.0), Ease::Smooth);
        tb.then(10, pb.with_h(50.0), Ease::Smooth);
        s.frame = ta.end().max(tb.end()) + 10;
        s.tracks.push(ta);
        s.tracks.push(tb);
    }
    s.finish(&format!("fig4-{}", rig.name), seed, 5)
}

/// A short (150-frame) scene: one finger touches and drags, a two-finger hand
/// joins (three fingers down at once), both lift, a third hand taps.
pub fn demo(rig: &Rig, seed: u64) -> Scenario {
    let mut s = Script::new(rig.clone(), seed, salt::DEMO);
    let (x0, x1, y0, y1) = bounds(&s.inner);
    let (w, d) = (x1 - x0, y1 - y0);
    // Hand 1: single finger, drags across the near half.
    let shape = HandShape::random(&mut s.rng);
    let mut t = s.track(shape, 0, 1, 0.0);
    let p = Pose {
        x: x0 + 0.25 * w,
        y: y0 + 0.3 * d,
        h: 0.0,
        yaw: s.random_yaw(20.0),
        pitch: s.random_pitch(),
    };
    t.key(4, p.with_h(55.0), Ease::Smooth);
    t.key(16, p, Ease::Linear);
    t.key(
        70,
        Pose {
            x: x0 + 0.45 * w,
            y: y0 + 0.45 * d,
            ..p
        },
        Ease::Linear,
    );
    t.key(
        80,
        Pose {
            x: x0 + 0.45 * w,
            y: y0 + 0.45 * d,
            ..p
        }
        .with_h(60.0),
        Ease::Smooth,
    );
    s.tracks.push(t);
    // Hand 2: two fingers 45 mm apart, far side.
    let shape = HandShape::random(&mut s.rng);
    let mut t = s.track(shape, 0, 2, 45.0);
    let p = Pose {
        x: x0 + 0.6 * w,
        y: y0 + 0.7 * d,
        h: 0.0,
        yaw: s.random_yaw(15.0),
        pitch: s.random_pitch(),
    };
    t.key(40, p.with_h(55.0), Ease::Smooth);
    t.key(54, p, Ease::Linear);
    t.key(
        112,
        Pose {
            x: x0 + 0.5 * w,
            y: y0 + 0.55 * d,
            ..p
        },
        Ease::Linear,
    );
    t.key(
        124,
        Pose {
            x: x0 + 0.5 * w,
            y: y0 + 0.55 * d,
            ..p
        }
        .with_h(60.0),
        Ease::Smooth,
    );
    s.tracks.push(t);
    // Hand 3: a tap.
    let shape = HandShape::random(&mut s.rng);
    let mut t = s.track(shape, 0, 1, 0.0);
    let p = Pose {
        x: x0 + 0.3 * w,
        y: y0 + 0.6 * d,
        h: 0.0,
        yaw: s.random_yaw(20.0),
        pitch: s.random_pitch(),
    };
    t.key(122, p.with_h(50.0), Ease::Smooth);
    t.key(130, p, Ease::Smooth);
    t.key(138, p, Ease::Smooth);
    t.key(146, p.with_h(50.0), Ease::Smooth);
    s.tracks.push(t);
    s.frame = 150;
    s.finish(&format!("demo-{}", rig.name), seed, 0)
}

/// Hand-overs on a sensor array (TR-459 Sec. 3.3): `n` fingertips each
/// touching down near the middle of one sensor's area, dragging across the
/// seam into the middle of the neighbour's (at 150–400 mm/s, a little
/// diagonally), and lifting. On an array with several seams, one hand crosses
/// each seam at the same time, all in the same direction and at the same
/// speed, so the hands stay a sensor spacing apart.
pub fn crossings(array: &SensorArray, n: usize, seed: u64) -> Scenario {
    let mut s = Script::new(array.world(), seed, salt::CROSSINGS);
    let centres: Vec<f64> = array
        .sensors
        .iter()
        .map(|r| f64::from(r.pose.position_mm[0]))
        .collect();
    let (_, _, y0, y1) = s.rig.workspace_bounds();
    let (y0, y1) = (f64::from(y0) + 60.0, f64::from(y1) - 60.0);
    let mut done = 0;
    while done < n && centres.len() >= 2 {
        let rightwards = s.rng.gen_bool(0.5);
        let speed = s.rng.gen_range(150.0..400.0);
        let mut end = s.frame;
        for pair in centres.windows(2) {
            if done >= n {
                break;
            }
            let (from, to) = if rightwards {
                (pair[0], pair[1])
            } else {
                (pair[1], pair[0])
            };
            let shape = HandShape::random(&mut s.rng);
            let mut t = s.track(shape, 0, 1, 0.0);
            let y = s.rng.gen_range(y0..y1);
            let y_end = (y + s.rng.gen_range(-120.0..120.0)).clamp(y0, y1);
            let pose = Pose {
                x: from + s.rng.gen_range(-60.0..60.0),
                y,
                h: s.rng.gen_range(50.0..70.0),
                yaw: s.random_yaw(20.0),
                pitch: s.random_pitch(),
            };
            t.key(s.frame + s.rng.gen_range(0..6), pose, Ease::Smooth);
            t.then(s.rng.gen_range(10..16), pose.with_h(0.0), Ease::Linear);
            let down = pose.with_h(0.0);
            let across = down.at(to + s.rng.gen_range(-60.0..60.0), y_end);
            t.then(frames_for(down.dist(&across), speed), across, Ease::Linear);
            t.then(s.rng.gen_range(4..10), across, Ease::Linear);
            t.then(12, across.with_h(70.0), Ease::Smooth);
            end = end.max(t.end());
            s.tracks.push(t);
            done += 1;
        }
        s.frame = end + s.rng.gen_range(4..12);
    }
    let name = format!("crossings-{}", array.name);
    s.finish(&name, seed, 10)
}
