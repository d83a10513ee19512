//! Writes the frame fixture of the `boards/qemu-mps2` firmware, and the
//! events the host pipeline produces for the same frames.
//!
//! ```text
//! cargo run --release -p omnisurf --example board_fixture [-- BOARD_DIR]
//! ```
//!
//! It calibrates the simulated wall rig (`omnisurf_eval::eval::calibrated`),
//! renders the `demo` scenario, and writes into `BOARD_DIR`
//! (default `boards/qemu-mps2`):
//!
//! - `fixtures/fixture.rs`: the calibration as Rust source (every `f32`
//!   written so that it parses back to the same bits), the frame geometry,
//!   and an index of the frames;
//! - `fixtures/frames.bin`: for every frame, only the image rows the zone
//!   covers, u16 little-endian, deflated one frame at a time (a zlib stream,
//!   made with the png crate's encoder: the rows' bytes as an 8-bit gray
//!   image with filter None, so every row of the inflated stream starts with
//!   one 0 byte);
//! - `expected/host-events.txt`: the host `Pipeline`'s events for the full
//!   frames, with the totals and digest lines, in the text format the
//!   firmware prints.
//!
//! The text format (the firmware writes it with the same arithmetic):
//! `event frame=F t_us=T sensor=S id=I phase=P u=U v=V x_mm=X y_mm=Y h_mm=H`
//! with U..H rounded to hundredths (`round(value * 100)` printed as a
//! decimal with two places), then one `stats` line with the frame counters
//! summed over the run and one `summary` line with the event count and an
//! FNV-1a digest over every event's fields, floats by their bits, so that
//! agreement of the digest means bit-exact agreement.
//!
//! It also runs what the firmware sends: every frame's events go to a gesture
//! `Recogniser` (default config), each gesture printed as a `gesture` line,
//! and every touch, gesture and heartbeat (every third frame, and a last one
//! when the source ends) is encoded as a COBS wire frame and as CAN frames;
//! two more `summary` lines hold the gestures' digest and FNV-1a digests of
//! all wire bytes and of all CAN identifiers and data.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use omnisurf_core::blob::BlobThresholds;
use omnisurf_core::calib::LateralCalibration;
use omnisurf_core::camera::Intrinsics;
use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::gesture::{Gesture, GestureConfig, GestureEvent, GestureStats, Recogniser};
use omnisurf_core::io::FrameInfo;
use omnisurf_core::stats::FrameStats;
use omnisurf_core::tracker::TrackerConfig;
use omnisurf_core::wire::can::{
    CanConfig, CanDrops, CanGesture, CanHeartbeat, CanMessage, CanTouch, CanTouchSurface, Encoder,
};
use omnisurf_core::wire::{
    self, encode_frame, Health, Heartbeat, Message, Repr, Touch, MAX_FRAME_LEN,
};
use omnisurf_core::zone::ZoneSpec;
use omnisurf_runtime::scenarios;

const RIG: &str = "wall";
const SCENARIO: &str = "demo";
const SEED: u64 = 7;
/// The firmware's capacities for gestures: tracks at once, gestures a frame.
const TRACKS: usize = 10;
const GESTURES: usize = 8;
/// A heartbeat every this many frames (10 Hz at 30 frames/s).
const HEARTBEAT_FRAMES: u32 = 3;

fn main() {
    let board = std::env::args_os()
        .nth(1)
        .map_or_else(|| PathBuf::from("boards/qemu-mps2"), PathBuf::from);
    if let Err(e) = write_all(&board) {
        eprintln!("board_fixture: {e}");
        std::process::exit(1);
    }
}

fn write_all(board: &Path) -> Result<(), String> {
    let (pipeline, _) = omnisurf_eval::eval::calibrated(RIG, SEED)?;
    let calib = pipeline.detector().calibration().clone();
    let zone = pipeline.detector().zone().clone();
    let (width, height) = (calib.intrinsics.width, calib.intrinsics.height);

    // The image rows the zone reads: the firmware's DMA fills only these.
    let (mut first, mut last) = (u16::MAX, 0u16);
    for level in 0..zone.spec().rows {
        for (row, _, _) in zone.runs(level, height) {
            first = first.min(row);
            last = last.max(row);
        }
    }
    if first > last {
        return Err("the zone covers no image row".into());
    }
    let rows = last - first + 1;

    let mut scenario = scenarios::lateral(SCENARIO, SEED, 0.0)?;
    let camera = scenario.frames.camera().clone();
    if (camera.intrinsics.width, camera.intrinsics.height) != (width, height) {
        return Err("the scenario's camera differs from the calibration's".into());
    }
    let unit = camera.depth_unit_mm;

    let mut blob = Vec::new();
    let mut index = Vec::new();
    let mut p = Box::new(pipeline.clone());
    let mut report = Report::default();
    let mut buf = Vec::new();
    let mut events: heapless::Vec<TouchEvent, { omnisurf_core::config::MAX_EVENTS }> =
        heapless::Vec::new();
    let mut recogniser = Recogniser::<TRACKS>::new(GestureConfig::default());
    let mut gestures: heapless::Vec<GestureEvent, GESTURES> = heapless::Vec::new();
    let mut last_info: Option<FrameInfo> = None;
    let w = usize::from(width);
    for i in 0..scenario.frames.len() {
        let info = scenario.frames.read(i, &mut buf)?;
        // The fixture: this frame's zone rows, deflated.
        let zone_rows = buf
            .get(usize::from(first) * w..(usize::from(last) + 1) * w)
            .ok_or("frame shorter than its camera")?;
        let bytes: Vec<u8> = zone_rows.iter().flat_map(|v| v.to_le_bytes()).collect();
        let z = deflate(&bytes, 2 * u32::from(width), u32::from(rows))?;
        index.push((blob.len(), z.len(), info.t_us));
        blob.extend_from_slice(&z);
        // The host's events: the full frame through the host pipeline.
        let frame = DepthFrame::new_checked(&buf, width, height, w, unit)
            .map_err(|e| format!("frame {i}: {e}"))?;
        events.clear();
        let stats = p
            .process(&frame, info, &mut events)
            .map_err(|e| format!("frame {i}: {e}"))?;
        report.frame(&stats, &events);
        // What the firmware sends for this frame.
        let t = &report.totals;
        let beat = (t.frames - 1) % HEARTBEAT_FRAMES == 0;
        let (points_dropped, events_dropped) = (t.points_dropped, t.events_dropped);
        gestures.clear();
        let g = recogniser.update(info, &events, &mut gestures);
        report.gesture_stats(&g);
        for e in &events {
            report.link.touch(e, stats.touches_down)?;
        }
        for g in &gestures {
            report.gesture(g)?;
        }
        if beat {
            let h = heartbeat(
                info.index,
                Health::Ok,
                points_dropped,
                events_dropped,
                stats.touches_down,
            );
            report.link.heartbeat(info.t_us, &h)?;
        }
        last_info = Some(info);
    }
    // The source has ended: touches still down are cancelled (as `omnisurf run` does),
    // a waiting tap fires, a last heartbeat says so.
    if let Some(info) = last_info {
        events.clear();
        gestures.clear();
        let stats = p.source_lost(info, &mut events);
        let g = recogniser.update(info, &events, &mut gestures);
        let f = recogniser.finish(info, &mut gestures);
        report.gesture_stats(&g);
        report.gesture_stats(&f);
        report.lost(&stats, &events);
        for e in &events {
            report.link.touch(e, stats.touches_down)?;
        }
        for g in &gestures {
            report.gesture(g)?;
        }
        let t = &report.totals;
        let end = heartbeat(
            info.index,
            Health::Ended,
            t.points_dropped,
            t.events_dropped,
            0,
        );
        report.link.heartbeat(info.t_us, &end)?;
    }

    let fixtures = board.join("fixtures");
    let expected = board.join("expected");
    for dir in [&fixtures, &expected] {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let source = fixture_source(&calib, unit, first, rows, &index, blob.len())?;
    let source_path = fixtures.join("fixture.rs");
    write(&source_path, source.as_bytes())?;
    // Tidy, if rustfmt is at hand; the source is valid either way.
    let _ = std::process::Command::new("rustfmt")
        .args(["--edition", "2021"])
        .arg(&source_path)
        .status();
    write(&fixtures.join("frames.bin"), &blob)?;
    write(&expected.join("host-events.txt"), report.text().as_bytes())?;
    println!(
        "{} frames, zone rows {first}..={last} ({rows} rows of {width}), frames.bin {} bytes, {} events",
        index.len(),
        blob.len(),
        report.events
    );
    Ok(())
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), String> {
    std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))
}

/// `bytes` (rows of `row_bytes`) as one zlib stream: the IDAT data of an
/// 8-bit gray PNG with filter None, the only deflate encoder the host has.
fn deflate(bytes: &[u8], row_bytes: u32, rows: u32) -> Result<Vec<u8>, String> {
    let mut png_bytes = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut png_bytes, row_bytes, rows);
        encoder.set_color(png::ColorType::Grayscale);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Best);
        encoder.set_filter(png::FilterType::NoFilter);
        encoder.set_adaptive_filter(png::AdaptiveFilterType::NonAdaptive);
        let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
        writer.write_image_data(bytes).map_err(|e| e.to_string())?;
    }
    // Chunks after the 8-byte signature: length (BE), type, data, CRC.
    let mut zlib = Vec::new();
    let mut at = 8;
    while let Some(header) = png_bytes.get(at..at + 8) {
        let len = u32::from_be_bytes([header[0], header[1], header[2], header[3]]) as usize;
        let data = png_bytes
            .get(at + 8..at + 8 + len)
            .ok_or("truncated PNG chunk")?;
        if &header[4..8] == b"IDAT" {
            zlib.extend_from_slice(data);
        }
        at += 12 + len;
    }
    Ok(zlib)
}

/// An `f32` as a Rust literal that parses back to the same bits.
fn lit(v: f32) -> Result<String, String> {
    let s = format!("{v:?}");
    match s.parse::<f32>() {
        Ok(back) if back.to_bits() == v.to_bits() => Ok(s),
        _ => Err(format!("{v} does not round-trip as `{s}`")),
    }
}

fn matrix(m: &omnisurf_core::nalgebra::Matrix3<f32>) -> Result<String, String> {
    let mut s = String::from("Matrix3::new(");
    for r in 0..3 {
        for c in 0..3 {
            let _ = write!(s, "{}, ", lit(m[(r, c)])?);
        }
    }
    s.push(')');
    Ok(s)
}

fn fixture_source(
    calib: &LateralCalibration,
    unit: f32,
    first_row: u16,
    rows: u16,
    index: &[(usize, usize, u64)],
    blob_len: usize,
) -> Result<String, String> {
    // Exhaustive patterns: a field added to the core's calibration stops this
    // example from compiling until it writes the field too.
    let LateralCalibration {
        intrinsics: i,
        zone: z,
        to_surface,
        homography,
        workspace,
        merge_distance_mm,
        blobs: b,
        tracker: k,
        masked,
    } = calib;
    if !masked.is_empty() {
        return Err(format!(
            "the calibration masks {} places; the board fixture holds none",
            masked.len()
        ));
    }
    let Intrinsics {
        width: _,
        height: _,
        fx: _,
        fy: _,
        cx: _,
        cy: _,
        distortion,
    } = i;
    if distortion.is_some() {
        return Err("the fixture writer handles rectified cameras only".into());
    }
    let ZoneSpec {
        line: _,
        rows: _,
        min_depth_mm: _,
        max_depth_mm: _,
        band_low_mm: _,
        band_high_mm: _,
    } = z;
    let BlobThresholds {
        min_width_mm: _,
        max_width_mm: _,
        min_points: _,
        touch_height_mm: _,
        release_height_mm: _,
        tip_band_mm: _,
    } = b;
    let TrackerConfig {
        gate: _,
        dwell_frames: _,
        coast_frames: _,
        process_noise: _,
        measurement_noise: _,
    } = k;
    let t = &to_surface.translation;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "// @generated by `cargo run --release -p omnisurf --example board_fixture`: do not edit.\n\
         // The `{SCENARIO}` scenario (seed {SEED}) on the `{RIG}` rig, calibrated by the host.\n\
         \n\
         use omnisurf_core::blob::BlobThresholds;\n\
         use omnisurf_core::calib::LateralCalibration;\n\
         use omnisurf_core::camera::Intrinsics;\n\
         use omnisurf_core::geometry::{{Homography, Polygon, RigidTransform}};\n\
         use omnisurf_core::nalgebra::{{Matrix3, Vector2, Vector3}};\n\
         use omnisurf_core::tracker::TrackerConfig;\n\
         use omnisurf_core::zone::ZoneSpec;\n\
         \n\
         /// What the fixture holds.\n\
         pub const DESCRIPTION: &str = \"`{SCENARIO}` scenario, seed {SEED}, `{RIG}` rig\";\n\
         /// Image width, pixels.\n\
         pub const WIDTH: u16 = {};\n\
         /// Image height, pixels.\n\
         pub const HEIGHT: u16 = {};\n\
         /// Millimetres per depth count.\n\
         pub const DEPTH_UNIT_MM: f32 = {};\n\
         /// First image row the zone covers.\n\
         pub const FIRST_ROW: u16 = {first_row};\n\
         /// Image rows the zone covers (`FIRST_ROW..FIRST_ROW + ROWS`).\n\
         pub const ROWS: u16 = {rows};\n\
         /// Bytes of `frames.bin`.\n\
         pub const BLOB_BYTES: usize = {blob_len};\n\
         /// Per frame: byte offset and length of its zlib stream in `frames.bin`, capture time (us).\n\
         pub const INDEX: [(u32, u32, u64); {}] = [",
        i.width,
        i.height,
        lit(unit)?,
        index.len()
    );
    for (offset, len, t_us) in index {
        let _ = writeln!(s, "    ({offset}, {len}, {t_us}),");
    }
    let _ = writeln!(
        s,
        "];\n\
         \n\
         /// The host's calibration, or `None` if a part does not check (it did on the host).\n\
         pub fn calibration<const Q: usize>() -> Option<LateralCalibration<Q>> {{\n\
         Some(LateralCalibration {{\n\
         intrinsics: Intrinsics::pinhole({}, {}, {}, {}, {}, {}),\n\
         zone: ZoneSpec {{ line: [({}, {}), ({}, {})], rows: {}, min_depth_mm: {}, max_depth_mm: {}, band_low_mm: {}, band_high_mm: {} }},\n\
         to_surface: RigidTransform::new_checked({}, Vector3::new({}, {}, {})).ok()?,\n\
         homography: Homography::new_checked({}).ok()?,\n\
         workspace: Polygon::new_checked(&[",
        i.width,
        i.height,
        lit(i.fx)?,
        lit(i.fy)?,
        lit(i.cx)?,
        lit(i.cy)?,
        lit(z.line[0].0)?,
        lit(z.line[0].1)?,
        lit(z.line[1].0)?,
        lit(z.line[1].1)?,
        z.rows,
        lit(z.min_depth_mm)?,
        lit(z.max_depth_mm)?,
        lit(z.band_low_mm)?,
        lit(z.band_high_mm)?,
        matrix(&to_surface.rotation)?,
        lit(t.x)?,
        lit(t.y)?,
        lit(t.z)?,
        matrix(homography.matrix())?,
    );
    for v in workspace.vertices() {
        let _ = writeln!(s, "Vector2::new({}, {}),", lit(v.x)?, lit(v.y)?);
    }
    let _ = writeln!(
        s,
        "]).ok()?,\n\
         merge_distance_mm: {},\n\
         blobs: BlobThresholds {{ min_width_mm: {}, max_width_mm: {}, min_points: {}, touch_height_mm: {}, release_height_mm: {}, tip_band_mm: {} }},\n\
         tracker: TrackerConfig {{ gate: {}, dwell_frames: {}, coast_frames: {}, process_noise: {}, measurement_noise: {} }},\n\
         masked: heapless::Vec::new(),\n\
         }})\n\
         }}",
        lit(*merge_distance_mm)?,
        lit(b.min_width_mm)?,
        lit(b.max_width_mm)?,
        b.min_points,
        lit(b.touch_height_mm)?,
        lit(b.release_height_mm)?,
        lit(b.tip_band_mm)?,
        lit(k.gate)?,
        k.dwell_frames,
        k.coast_frames,
        lit(k.process_noise)?,
        lit(k.measurement_noise)?,
    );
    Ok(s)
}

/// The events and counters of a run, in the firmware's text format.
#[derive(Default)]
struct Report {
    lines: String,
    totals: Totals,
    digest: Fnv,
    events: u32,
    link: Link,
    gestures_dropped: u32,
    ambiguous: u32,
}

#[derive(Default)]
struct Totals {
    frames: u32,
    pixels_read: u64,
    in_range: u64,
    points_kept: u64,
    points_dropped: u64,
    blobs_found: u64,
    blobs_dropped: u64,
    contacts: u64,
    tracks_refused: u64,
    events_dropped: u64,
}

impl Report {
    fn frame(&mut self, s: &FrameStats, events: &[TouchEvent]) {
        let t = &mut self.totals;
        t.frames += 1;
        t.pixels_read += u64::from(s.pixels_read);
        t.in_range += u64::from(s.in_range);
        t.points_kept += u64::from(s.points_kept);
        t.points_dropped += u64::from(s.points_dropped);
        t.blobs_found += u64::from(s.blobs_found);
        t.blobs_dropped += u64::from(s.blobs_dropped);
        t.contacts += u64::from(s.contacts);
        t.tracks_refused += u64::from(s.tracks_refused);
        self.lost(s, events);
    }

    fn lost(&mut self, s: &FrameStats, events: &[TouchEvent]) {
        self.totals.events_dropped += u64::from(s.events_dropped);
        for e in events {
            self.event(e);
        }
    }

    fn event(&mut self, e: &TouchEvent) {
        let _ = writeln!(
            self.lines,
            "event frame={} t_us={} sensor={} id={} phase={} u={} v={} x_mm={} y_mm={} h_mm={}",
            e.frame,
            e.t_us,
            e.sensor,
            e.id,
            e.phase.as_str(),
            hundredths(e.u),
            hundredths(e.v),
            hundredths(e.x_mm),
            hundredths(e.y_mm),
            hundredths(e.height_mm)
        );
        let d = &mut self.digest;
        d.bytes(&e.frame.to_le_bytes());
        d.bytes(&e.t_us.to_le_bytes());
        d.bytes(&[e.sensor]);
        d.bytes(&e.id.to_le_bytes());
        d.bytes(&[match e.phase {
            Phase::Start => 0,
            Phase::Move => 1,
            Phase::End => 2,
            Phase::Cancel => 3,
        }]);
        for v in [e.u, e.v, e.x_mm, e.y_mm, e.height_mm] {
            d.bytes(&v.to_bits().to_le_bytes());
        }
        self.events += 1;
    }

    fn gesture_stats(&mut self, s: &GestureStats) {
        self.gestures_dropped += u32::from(s.dropped);
        self.ambiguous += u32::from(s.ambiguous);
    }

    /// A gesture event: its line (after the frame's event lines, as the
    /// firmware prints them), its digest, its wire and CAN frames.
    fn gesture(&mut self, g: &GestureEvent) -> Result<(), String> {
        // The firmware prints a frame's gestures after its events: the
        // events of this frame are already in `lines`.
        self.lines.push_str(&gesture_line(g));
        self.lines.push('\n');
        self.link.gesture(g)
    }

    fn text(&self) -> String {
        let t = &self.totals;
        let l = &self.link;
        format!(
            "{}stats frames={} pixels_read={} in_range={} points_kept={} points_dropped={} blobs_found={} blobs_dropped={} contacts={} tracks_refused={} events_dropped={}\n\
             summary events={} digest={:016x}\n\
             summary gestures={} gestures_dropped={} ambiguous={} gesture_digest={:016x}\n\
             summary wire_frames={} wire_bytes={} wire_digest={:016x} can_frames={} can_digest={:016x} heartbeats={}\n",
            self.lines,
            t.frames,
            t.pixels_read,
            t.in_range,
            t.points_kept,
            t.points_dropped,
            t.blobs_found,
            t.blobs_dropped,
            t.contacts,
            t.tracks_refused,
            t.events_dropped,
            self.events,
            self.digest.0,
            l.gestures,
            self.gestures_dropped,
            self.ambiguous,
            l.gesture_digest.0,
            l.wire_frames,
            l.wire_bytes,
            l.wire_digest.0,
            l.can_frames,
            l.can_digest.0,
            l.heartbeats
        )
    }
}

/// `round(v * 100)` as a decimal with two places (the firmware's arithmetic:
/// one f32 multiply, rounding half away from zero).
fn hundredths(v: f32) -> String {
    let n = (v * 100.0).round() as i64;
    let sign = if n < 0 { "-" } else { "" };
    let a = n.unsigned_abs();
    format!("{sign}{}.{:02}", a / 100, a % 100)
}

/// FNV-1a, 64 bits.
struct Fnv(u64);

impl Default for Fnv {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
}

/// The heartbeat after a frame (the firmware's `link::heartbeat`).
fn heartbeat(
    frame: u32,
    health: Health,
    points_dropped: u64,
    events_dropped: u64,
    touches: u16,
) -> Heartbeat {
    let sat = |v: u64| u32::try_from(v).unwrap_or(u32::MAX);
    Heartbeat {
        frame,
        sensor: 0,
        health,
        fps_centi: 3000,
        calibration_id: 0,
        frames_dropped: 0,
        points_dropped: sat(points_dropped),
        events_dropped: sat(events_dropped),
        sink_dropped: 0,
        touches,
        interval_ms: 100,
    }
}

/// The encoders' state and the digests of everything encoded (the
/// firmware's `link::Link`).
struct Link {
    seq: u32,
    gesture_id: u16,
    can: Encoder,
    gestures: u32,
    gesture_digest: Fnv,
    wire_frames: u32,
    wire_bytes: u32,
    wire_digest: Fnv,
    can_frames: u32,
    can_digest: Fnv,
    heartbeats: u32,
}

impl Default for Link {
    fn default() -> Self {
        Self {
            seq: 0,
            gesture_id: 0,
            can: Encoder::new(CanConfig::default()),
            gestures: 0,
            gesture_digest: Fnv::default(),
            wire_frames: 0,
            wire_bytes: 0,
            wire_digest: Fnv::default(),
            can_frames: 0,
            can_digest: Fnv::default(),
            heartbeats: 0,
        }
    }
}

impl Link {
    fn wire(&mut self, t_us: u64, message: Message) -> Result<(), String> {
        let repr = Repr {
            seq: self.seq,
            t_us,
            message,
        };
        self.seq = self.seq.wrapping_add(1);
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&repr, &mut buf).map_err(|e| format!("wire frame: {e}"))?;
        self.wire_digest.bytes(buf.get(..n).unwrap_or(&[]));
        self.wire_frames += 1;
        self.wire_bytes += n as u32;
        Ok(())
    }

    fn can(&mut self, msg: &CanMessage) {
        let f = self.can.encode(msg);
        self.can_digest.bytes(&f.id.raw().to_le_bytes());
        self.can_digest.bytes(&f.data);
        self.can_frames += 1;
    }

    fn touch(&mut self, e: &TouchEvent, fingers: u16) -> Result<(), String> {
        self.wire(e.t_us, Message::Touch(Touch::from_event(e, fingers)))?;
        self.can(&CanMessage::Touch(CanTouch::from_event(e, fingers)));
        self.can(&CanMessage::TouchSurface(CanTouchSurface::from_event(e)));
        Ok(())
    }

    fn gesture(&mut self, g: &GestureEvent) -> Result<(), String> {
        digest_gesture(&mut self.gesture_digest, g);
        self.gestures += 1;
        let w = wire::Gesture::from_event(g, self.gesture_id, 0);
        self.gesture_id = self.gesture_id.wrapping_add(1);
        self.wire(g.t_us, Message::Gesture(w))?;
        self.can(&CanMessage::Gesture(CanGesture::from_wire(&w)));
        Ok(())
    }

    fn heartbeat(&mut self, t_us: u64, h: &Heartbeat) -> Result<(), String> {
        self.wire(t_us, Message::Heartbeat(*h))?;
        self.can(&CanMessage::Heartbeat(CanHeartbeat::from_wire(h)));
        self.can(&CanMessage::Drops(CanDrops::from_wire(h)));
        self.heartbeats += 1;
        Ok(())
    }
}

/// A gesture's parameters as numbers: integers, and floats by their bits.
fn params(g: &Gesture) -> ([u64; 2], [f32; 5]) {
    match *g {
        Gesture::Tap | Gesture::DoubleTap => ([0, 0], [0.0; 5]),
        Gesture::LongPress { held_us } | Gesture::Touch { held_us } => ([held_us, 0], [0.0; 5]),
        Gesture::Drag {
            start,
            end,
            length_px,
            duration_us,
        } => (
            [duration_us, 0],
            [start[0], start[1], end[0], end[1], length_px],
        ),
        Gesture::Swipe {
            direction,
            distance_px,
            speed_px_s,
        } => (
            [direction as u64, 0],
            [distance_px, speed_px_s, 0.0, 0.0, 0.0],
        ),
        Gesture::Pinch { scale } => ([0, 0], [scale, 0.0, 0.0, 0.0, 0.0]),
        Gesture::Rotate { angle_deg } => ([0, 0], [angle_deg, 0.0, 0.0, 0.0, 0.0]),
        Gesture::Pan { du, dv } => ([0, 0], [du, dv, 0.0, 0.0, 0.0]),
    }
}

/// FNV-1a over every field of a gesture event, floats by their bits.
fn digest_gesture(d: &mut Fnv, g: &GestureEvent) {
    d.bytes(&g.frame.to_le_bytes());
    d.bytes(&g.t_us.to_le_bytes());
    d.bytes(&g.start_us.to_le_bytes());
    d.bytes(&[g.sensor, g.kind() as u8, g.fingers.count]);
    for id in g.fingers.ids() {
        d.bytes(&id.to_le_bytes());
    }
    for v in [g.u, g.v] {
        d.bytes(&v.to_bits().to_le_bytes());
    }
    let (ints, floats) = params(&g.gesture);
    for i in ints {
        d.bytes(&i.to_le_bytes());
    }
    for v in floats {
        d.bytes(&v.to_bits().to_le_bytes());
    }
}

/// A gesture event in the firmware's text format (`link::GestureLine`).
fn gesture_line(g: &GestureEvent) -> String {
    let mut s = format!(
        "gesture frame={} t_us={} start_us={} sensor={} kind={} fingers={} ids=",
        g.frame,
        g.t_us,
        g.start_us,
        g.sensor,
        g.kind().as_str(),
        g.fingers.count
    );
    let ids: Vec<String> = g.fingers.ids().iter().map(u16::to_string).collect();
    s.push_str(&ids.join("+"));
    let _ = write!(s, " u={} v={}", hundredths(g.u), hundredths(g.v));
    let _ = match g.gesture {
        Gesture::Tap | Gesture::DoubleTap => Ok(()),
        Gesture::LongPress { held_us } | Gesture::Touch { held_us } => {
            write!(s, " held_us={held_us}")
        }
        Gesture::Drag {
            start,
            end,
            length_px,
            duration_us,
        } => write!(
            s,
            " start={},{} end={},{} length_px={} duration_us={duration_us}",
            hundredths(start[0]),
            hundredths(start[1]),
            hundredths(end[0]),
            hundredths(end[1]),
            hundredths(length_px)
        ),
        Gesture::Swipe {
            direction,
            distance_px,
            speed_px_s,
        } => write!(
            s,
            " direction={} distance_px={} speed_px_s={}",
            direction.as_str(),
            hundredths(distance_px),
            hundredths(speed_px_s)
        ),
        Gesture::Pinch { scale } => write!(s, " scale={}", hundredths(scale)),
        Gesture::Rotate { angle_deg } => write!(s, " angle_deg={}", hundredths(angle_deg)),
        Gesture::Pan { du, dv } => write!(s, " du={} dv={}", hundredths(du), hundredths(dv)),
    };
    s
}
