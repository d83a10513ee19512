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
//! The text format (written by `omnisurf-board-report`, the firmware's own
//! code, so that both print alike):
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

use omnisurf_board_report::link::{heartbeat, GestureLine, Link, HEARTBEAT_FRAMES};
use omnisurf_board_report::report::{Digest, EventLine, Totals};
use omnisurf_core::blob::BlobThresholds;
use omnisurf_core::calib::LateralCalibration;
use omnisurf_core::camera::Intrinsics;
use omnisurf_core::event::TouchEvent;
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::gesture::{GestureConfig, GestureEvent, GestureStats, Recogniser};
use omnisurf_core::io::FrameInfo;
use omnisurf_core::stats::FrameStats;
use omnisurf_core::tracker::TrackerConfig;
use omnisurf_core::wire::Health;
use omnisurf_core::zone::ZoneSpec;
use omnisurf_runtime::scenarios;

const RIG: &str = "wall";
const SCENARIO: &str = "demo";
const SEED: u64 = 7;
/// The firmware's capacities for gestures: tracks at once, gestures a frame.
const TRACKS: usize = 10;
const GESTURES: usize = 8;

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
    let (pipeline, _) = omnisurf_eval::eval::calibrated(RIG, SEED).map_err(|e| e.to_string())?;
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

    let mut scenario = scenarios::lateral(SCENARIO, SEED, 0.0).map_err(|e| e.to_string())?;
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
        let info = scenario
            .frames
            .read(i, &mut buf)
            .map_err(|e| e.to_string())?;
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

/// The events and counters of a run, in the firmware's text format (its
/// lines, totals, digests and encoders are the firmware's own,
/// `omnisurf-board-report`).
#[derive(Default)]
struct Report {
    lines: String,
    totals: Totals,
    digest: Digest,
    events: u32,
    link: Link,
    gestures_dropped: u32,
    ambiguous: u32,
}

impl Report {
    fn frame(&mut self, s: &FrameStats, events: &[TouchEvent]) {
        self.totals.frame(s);
        self.events(events);
    }

    fn lost(&mut self, s: &FrameStats, events: &[TouchEvent]) {
        self.totals.lost(s);
        self.events(events);
    }

    fn events(&mut self, events: &[TouchEvent]) {
        for e in events {
            let _ = writeln!(self.lines, "{}", EventLine(e));
            self.digest.event(e);
            self.events += 1;
        }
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
        let _ = writeln!(self.lines, "{}", GestureLine(g));
        Ok(self.link.gesture(g)?)
    }

    fn text(&self) -> String {
        let l = &self.link;
        format!(
            "{}{}\n\
             summary events={} digest={:016x}\n\
             summary gestures={} gestures_dropped={} ambiguous={} gesture_digest={:016x}\n\
             summary wire_frames={} wire_bytes={} wire_digest={:016x} can_frames={} can_digest={:016x} heartbeats={}\n",
            self.lines,
            self.totals,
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
