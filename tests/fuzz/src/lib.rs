//! Shared parts of the fuzz targets: the byte layout of a `pipeline` case
//! (decoded by the target, encoded by `examples/seeds.rs`) and the event
//! invariants every target that runs the pipeline checks.
//!
//! A `pipeline` input is a fixed-layout header (every field little-endian,
//! read in the order of [`Header`]; missing bytes read as zero) followed by
//! up to [`MAX_FRAMES`] frame records. Floats are raw `f32` bits, so the
//! fuzzer's bit flips reach NaN, infinities and huge values directly, while
//! a seed written from a real calibration starts deep inside the pipeline.

pub mod surface;

use omnisurf_core::config::MAX_EVENTS;
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::io::FrameInfo;
use omnisurf_core::pipeline::Pipeline;

use omnisurf_core::blob::BlobThresholds;
use omnisurf_core::calib::LateralCalibration;
use omnisurf_core::camera::{Distortion, Intrinsics};
use omnisurf_core::event::TouchEvent;
use omnisurf_core::geometry::{Homography, Polygon, RigidTransform};
use omnisurf_core::nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector2, Vector3};
use omnisurf_core::tracker::TrackerConfig;
use omnisurf_core::zone::ZoneSpec;
use omnisurf_tests::invariants::Invariants;

/// Frame records read from one input.
pub const MAX_FRAMES: usize = 24;
/// Workspace vertex slots in the header (more than the core holds, so
/// `TooManyVertices` is reachable).
pub const VERTEX_SLOTS: usize = 20;
/// Largest frame buffer a case may ask for, pixels.
pub const MAX_PIXELS: usize = 1 << 19;

/// Reads little-endian fields; past the end every field is zero.
pub struct Reader<'a> {
    data: &'a [u8],
}

impl<'a> Reader<'a> {
    /// Reads from `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Self { data }
    }
    /// Whether every byte has been read.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        let n = N.min(self.data.len());
        out[..n].copy_from_slice(&self.data[..n]);
        self.data = &self.data[n..];
        out
    }
    /// One byte.
    pub fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    /// Two bytes.
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    /// Four bytes, signed.
    pub fn i32(&mut self) -> i32 {
        i32::from_le_bytes(self.take())
    }
    /// Four bytes as `f32` bits.
    pub fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
}

/// Writes what [`Reader`] reads.
#[derive(Default)]
pub struct Writer {
    /// The bytes so far.
    pub out: Vec<u8>,
}

impl Writer {
    /// One byte.
    pub fn u8(&mut self, v: u8) {
        self.out.push(v);
    }
    /// Two bytes.
    pub fn u16(&mut self, v: u16) {
        self.out.extend_from_slice(&v.to_le_bytes());
    }
    /// Four bytes, signed.
    pub fn i32(&mut self, v: i32) {
        self.out.extend_from_slice(&v.to_le_bytes());
    }
    /// An `f32`.
    pub fn f32(&mut self, v: f32) {
        self.out.extend_from_slice(&v.to_le_bytes());
    }
}

/// The calibration part of a case, field for field as laid out in the input.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// Camera width, height.
    pub size: [u16; 2],
    /// fx, fy, cx, cy.
    pub pinhole: [f32; 4],
    /// Non-zero: use the distortion.
    pub distorted: u8,
    /// k1 k2 p1 p2 k3.
    pub distortion: [f32; 5],
    /// L: x0 y0 x1 y1.
    pub line: [f32; 4],
    /// τh.
    pub rows: u16,
    /// τa, τc, band low, band high.
    pub depths: [f32; 4],
    /// 0: rotation is the level camera times the quaternion; else the raw matrix.
    pub rotation_mode: u8,
    /// w x y z.
    pub quaternion: [f32; 4],
    /// Row-major 3x3.
    pub rotation: [f32; 9],
    /// t.
    pub translation: [f32; 3],
    /// Row-major H.
    pub homography: [f32; 9],
    /// Vertices used.
    pub vertex_count: u8,
    /// Vertex slots (x, y).
    pub vertices: [[f32; 2]; VERTEX_SLOTS],
    /// τd.
    pub merge_distance_mm: f32,
    /// τs, τb.
    pub widths: [f32; 2],
    /// Fewest points of a fingertip.
    pub min_points: u16,
    /// Touch height, release height, tip band.
    pub heights: [f32; 3],
    /// Gate.
    pub gate: f32,
    /// Dwell, coast.
    pub frames: [u8; 2],
    /// Process and measurement noise.
    pub noise: [f32; 2],
    /// Sensor number.
    pub sensor: u8,
    /// Depth unit of the frames, mm.
    pub depth_unit_mm: f32,
}

/// The camera looking along the surface: camera z (forward) is surface y,
/// camera y (down) is surface -z.
pub fn level() -> Matrix3<f32> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0)
}

fn rows3(m: [f32; 9]) -> Matrix3<f32> {
    Matrix3::from_row_slice(&m)
}

impl Header {
    /// Reads a header.
    pub fn read(r: &mut Reader<'_>) -> Self {
        let size = [r.u16(), r.u16()];
        let pinhole = [r.f32(), r.f32(), r.f32(), r.f32()];
        let distorted = r.u8();
        let distortion = [r.f32(), r.f32(), r.f32(), r.f32(), r.f32()];
        let line = [r.f32(), r.f32(), r.f32(), r.f32()];
        let rows = r.u16();
        let depths = [r.f32(), r.f32(), r.f32(), r.f32()];
        let rotation_mode = r.u8();
        let quaternion = [r.f32(), r.f32(), r.f32(), r.f32()];
        let rotation = std::array::from_fn(|_| r.f32());
        let translation = [r.f32(), r.f32(), r.f32()];
        let homography = std::array::from_fn(|_| r.f32());
        let vertex_count = r.u8();
        let vertices = std::array::from_fn(|_| [r.f32(), r.f32()]);
        Self {
            size,
            pinhole,
            distorted,
            distortion,
            line,
            rows,
            depths,
            rotation_mode,
            quaternion,
            rotation,
            translation,
            homography,
            vertex_count,
            vertices,
            merge_distance_mm: r.f32(),
            widths: [r.f32(), r.f32()],
            min_points: r.u16(),
            heights: [r.f32(), r.f32(), r.f32()],
            gate: r.f32(),
            frames: [r.u8(), r.u8()],
            noise: [r.f32(), r.f32()],
            sensor: r.u8(),
            depth_unit_mm: r.f32(),
        }
    }

    /// Writes it back in the same layout.
    pub fn write(&self, w: &mut Writer) {
        self.size.iter().for_each(|&v| w.u16(v));
        self.pinhole.iter().for_each(|&v| w.f32(v));
        w.u8(self.distorted);
        self.distortion.iter().for_each(|&v| w.f32(v));
        self.line.iter().for_each(|&v| w.f32(v));
        w.u16(self.rows);
        self.depths.iter().for_each(|&v| w.f32(v));
        w.u8(self.rotation_mode);
        self.quaternion.iter().for_each(|&v| w.f32(v));
        self.rotation.iter().for_each(|&v| w.f32(v));
        self.translation.iter().for_each(|&v| w.f32(v));
        self.homography.iter().for_each(|&v| w.f32(v));
        w.u8(self.vertex_count);
        self.vertices.iter().flatten().for_each(|&v| w.f32(v));
        w.f32(self.merge_distance_mm);
        self.widths.iter().for_each(|&v| w.f32(v));
        w.u16(self.min_points);
        self.heights.iter().for_each(|&v| w.f32(v));
        w.f32(self.gate);
        self.frames.iter().for_each(|&v| w.u8(v));
        self.noise.iter().for_each(|&v| w.f32(v));
        w.u8(self.sensor);
        w.f32(self.depth_unit_mm);
    }

    /// The header of a core calibration (raw rotation, all its vertices).
    pub fn of(calib: &LateralCalibration, sensor: u8, depth_unit_mm: f32) -> Self {
        let i = &calib.intrinsics;
        let d = i.distortion.unwrap_or_default();
        let z = &calib.zone;
        let m = |m: &Matrix3<f32>| std::array::from_fn(|k| m[(k / 3, k % 3)]);
        let mut vertices = [[0.0; 2]; VERTEX_SLOTS];
        for (slot, v) in vertices.iter_mut().zip(calib.workspace.vertices()) {
            *slot = [v.x, v.y];
        }
        Self {
            size: [i.width, i.height],
            pinhole: [i.fx, i.fy, i.cx, i.cy],
            distorted: u8::from(i.distortion.is_some()),
            distortion: [d.k1, d.k2, d.p1, d.p2, d.k3],
            line: [z.line[0].0, z.line[0].1, z.line[1].0, z.line[1].1],
            rows: z.rows,
            depths: [
                z.min_depth_mm,
                z.max_depth_mm,
                z.band_low_mm,
                z.band_high_mm,
            ],
            rotation_mode: 1,
            quaternion: [1.0, 0.0, 0.0, 0.0],
            rotation: m(&calib.to_surface.rotation),
            translation: calib.to_surface.translation.into(),
            homography: m(calib.homography.matrix()),
            vertex_count: calib.workspace.vertices().len() as u8,
            vertices,
            merge_distance_mm: calib.merge_distance_mm,
            widths: [calib.blobs.min_width_mm, calib.blobs.max_width_mm],
            min_points: calib.blobs.min_points,
            heights: [
                calib.blobs.touch_height_mm,
                calib.blobs.release_height_mm,
                calib.blobs.tip_band_mm,
            ],
            gate: calib.tracker.gate,
            frames: [calib.tracker.dwell_frames, calib.tracker.coast_frames],
            noise: [calib.tracker.process_noise, calib.tracker.measurement_noise],
            sensor,
            depth_unit_mm,
        }
    }

    /// The calibration it describes, unchecked: `None` only where the core's
    /// own constructors (rigid transform, homography, polygon) refuse it,
    /// which is the file loader's path too.
    pub fn calibration(&self) -> Option<LateralCalibration> {
        let [fx, fy, cx, cy] = self.pinhole;
        let [k1, k2, p1, p2, k3] = self.distortion;
        let intrinsics = Intrinsics {
            distortion: (self.distorted != 0).then_some(Distortion { k1, k2, p1, p2, k3 }),
            ..Intrinsics::pinhole(self.size[0], self.size[1], fx, fy, cx, cy)
        };
        let rotation = if self.rotation_mode == 0 {
            let [w, x, y, z] = self.quaternion;
            let q = Quaternion::new(w, x, y, z);
            if !(q.norm() > 1e-6 && q.norm().is_finite()) {
                return None;
            }
            level()
                * UnitQuaternion::from_quaternion(q)
                    .to_rotation_matrix()
                    .into_inner()
        } else {
            rows3(self.rotation)
        };
        let to_surface =
            RigidTransform::new_checked(rotation, Vector3::from(self.translation)).ok()?;
        let homography = Homography::new_checked(rows3(self.homography)).ok()?;
        let n = usize::from(self.vertex_count).min(VERTEX_SLOTS);
        let vertices: Vec<Vector2<f32>> = self.vertices[..n]
            .iter()
            .map(|&[x, y]| Vector2::new(x, y))
            .collect();
        let workspace = Polygon::new_checked(&vertices).ok()?;
        let [l0, l1, l2, l3] = self.line;
        let [a, c, lo, hi] = self.depths;
        Some(LateralCalibration {
            intrinsics,
            zone: ZoneSpec {
                line: [(l0, l1), (l2, l3)],
                rows: self.rows,
                min_depth_mm: a,
                max_depth_mm: c,
                band_low_mm: lo,
                band_high_mm: hi,
            },
            to_surface,
            homography,
            workspace,
            merge_distance_mm: self.merge_distance_mm,
            blobs: BlobThresholds {
                min_width_mm: self.widths[0],
                max_width_mm: self.widths[1],
                min_points: self.min_points,
                touch_height_mm: self.heights[0],
                release_height_mm: self.heights[1],
                tip_band_mm: self.heights[2],
            },
            tracker: TrackerConfig {
                gate: self.gate,
                dwell_frames: self.frames[0],
                coast_frames: self.frames[1],
                process_noise: self.noise[0],
                measurement_noise: self.noise[1],
            },
            masked: heapless::Vec::new(),
        })
    }
}

/// How a frame record's pixels are given.
pub mod mode {
    /// The previous frame's pixels again.
    pub const REPEAT: u8 = 0;
    /// Runs: `n: u16`, then `n` times `(len: u16, value: u16)` from pixel 0.
    pub const RUNS: u8 = 1;
    /// Rows: `first: u16, n: u16`, then `n * stride` raw pixels.
    pub const ROWS: u8 = 2;
    /// Rectangles on an empty frame: `n: u8`, then `n` times
    /// `(x: u16, y: u16, w: u16, h: u16, value: u16)`.
    pub const RECTS: u8 = 3;
}

/// Flags of a frame record.
pub mod flag {
    /// The source is lost before this frame (touches down are cancelled).
    pub const LOST: u8 = 1;
    /// The frame is dropped unread (a gap in the stream).
    pub const DROP: u8 = 2;
    /// The frame has its own width and height (usually the wrong size).
    pub const SIZE: u8 = 4;
}

/// One frame record's fixed part.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameHead {
    /// [`flag`]s.
    pub flags: u8,
    /// Time step, µs (may be negative or zero).
    pub dt_us: i32,
    /// Width and height when [`flag::SIZE`] is set.
    pub size: [u16; 2],
    /// Padding pixels per row; 255 means a stride one less than the width.
    pub stride_pad: u8,
    /// A [`mode`].
    pub mode: u8,
}

impl FrameHead {
    /// Reads the fixed part of a frame record.
    pub fn read(r: &mut Reader<'_>) -> Self {
        Self {
            flags: r.u8(),
            dt_us: r.i32(),
            size: [r.u16(), r.u16()],
            stride_pad: r.u8(),
            mode: r.u8(),
        }
    }
    /// Writes it.
    pub fn write(&self, w: &mut Writer) {
        w.u8(self.flags);
        w.i32(self.dt_us);
        self.size.iter().for_each(|&v| w.u16(v));
        w.u8(self.stride_pad);
        w.u8(self.mode);
    }
}

/// Checks every event; a broken invariant is the fuzz finding (a panic).
#[allow(clippy::panic)]
fn check_all(check: &mut Invariants, events: &[TouchEvent]) {
    for e in events {
        if let Err(e) = check.event(e) {
            panic!("{e}");
        }
    }
}

/// Runs one `pipeline` input (the body of the fuzz target); returns the
/// number of events it produced. Panics on a finding.
pub fn pipeline_case(data: &[u8]) -> usize {
    let mut produced = 0;

    let mut r = Reader::new(data);
    let header = Header::read(&mut r);
    let Some(calib) = header.calibration() else {
        return 0;
    };
    // Both constructors must agree on what they accept.
    let checked = calib.clone().new_checked();
    let pipeline = Pipeline::<2048, 32, 10, 16>::new(calib.clone(), header.sensor);
    assert_eq!(checked.is_ok(), pipeline.is_ok());
    let Ok(pipeline) = pipeline else {
        return 0;
    };
    let mut pipeline = Box::new(pipeline);
    let mut check = Invariants::new(calib.workspace.vertices());
    let mut events: heapless::Vec<TouchEvent, MAX_EVENTS> = heapless::Vec::new();
    let mut pixels: Vec<u16> = Vec::new();
    let mut t_us: u64 = 0;
    let (cam_w, cam_h) = (calib.intrinsics.width, calib.intrinsics.height);

    for index in 0..MAX_FRAMES as u32 {
        if r.is_empty() {
            break;
        }
        let head = FrameHead::read(&mut r);
        t_us = t_us.saturating_add_signed(i64::from(head.dt_us));
        let info = FrameInfo { index, t_us };
        if head.flags & flag::LOST != 0 {
            events.clear();
            let stats = pipeline.source_lost(info, &mut events);
            check_all(&mut check, &events);
            produced += events.len();
            assert_eq!(stats.touches_down, 0, "touches down after source_lost");
            if stats.events_dropped == 0 {
                assert_eq!(check.down(), 0, "a touch not cancelled: {events:?}");
            }
            check.reset();
        }
        let (w, h) = if head.flags & flag::SIZE != 0 {
            (head.size[0], head.size[1])
        } else {
            (cam_w, cam_h)
        };
        let stride = match head.stride_pad {
            255 => usize::from(w).saturating_sub(1),
            pad => usize::from(w) + usize::from(pad),
        };
        let len = stride
            .saturating_mul(usize::from(h).saturating_sub(1))
            .saturating_add(usize::from(w));
        if len > MAX_PIXELS {
            // Too large to allocate per execution; the frame is skipped,
            // but its record is still consumed below.
            read_pixels(&mut r, head.mode, &mut Vec::new(), 0, 0);
            continue;
        }
        if head.mode != mode::REPEAT || pixels.len() != len {
            pixels.clear();
            pixels.resize(len, 0);
        }
        read_pixels(&mut r, head.mode, &mut pixels, stride, usize::from(w));
        if head.flags & flag::DROP != 0 {
            continue;
        }
        let unit = header.depth_unit_mm;
        let Ok(frame) = DepthFrame::new_checked(&pixels, w, h, stride, unit) else {
            continue;
        };
        events.clear();
        let Ok(stats) = pipeline.process(&frame, info, &mut events) else {
            assert!(
                (w, h) != (cam_w, cam_h),
                "a frame of the right size refused"
            );
            continue;
        };
        check_all(&mut check, &events);
        produced += events.len();
        if stats.events_dropped != 0 {
            check.reset();
        } else {
            assert_eq!(usize::from(stats.touches_down), check.down());
        }
        assert!(usize::from(stats.touches_down) <= 10);
    }
    events.clear();
    pipeline.source_lost(FrameInfo { index: 0, t_us }, &mut events);
    check_all(&mut check, &events);
    produced += events.len();
    produced
}

/// Fills `pixels` as the record's mode says (`stride` pixels a row).
fn read_pixels(r: &mut Reader<'_>, how: u8, pixels: &mut [u16], stride: usize, width: usize) {
    match how {
        mode::RUNS => {
            let n = r.u16();
            let mut at = 0usize;
            for _ in 0..n {
                let (run, value) = (usize::from(r.u16()), r.u16());
                let end = at.saturating_add(run).min(pixels.len());
                if let Some(s) = pixels.get_mut(at..end) {
                    s.fill(value);
                }
                at = end;
            }
        }
        mode::ROWS => {
            let (first, n) = (usize::from(r.u16()), usize::from(r.u16()));
            let start = first.saturating_mul(stride);
            // Cap what is consumed so that an empty input ends the loop.
            for k in 0..n.saturating_mul(stride).min(MAX_PIXELS) {
                let v = r.u16();
                if let Some(p) = pixels.get_mut(start + k) {
                    *p = v;
                }
                if r.is_empty() {
                    break;
                }
            }
        }
        mode::RECTS => {
            let n = r.u8();
            for _ in 0..n {
                let (x, y, w, h, value) = (r.u16(), r.u16(), r.u16(), r.u16(), r.u16());
                let (x, y) = (usize::from(x), usize::from(y));
                let x_end = (x + usize::from(w)).min(width);
                for row in y..y + usize::from(h) {
                    let Some(s) = pixels.get_mut(row * stride + x.min(x_end)..row * stride + x_end)
                    else {
                        break;
                    };
                    s.fill(value);
                }
            }
        }
        _ => {}
    }
}
