//! Writes the checked-in seed corpora (`seeds/<target>/`) from real runs:
//! the simulator's wall rig calibrated as `omnisurf calibrate` does, its
//! frames, its recording files:
//!
//! ```text
//! cargo run --release -p omnisurf-fuzz --example seeds
//! ```
//!
//! Seeds are kept small (a few kB to a few tens of kB each).

use std::fs;
use std::path::Path;

use omnisurf_calib::calib_file::{CalibrationFile, PlaneSection, SensorCalibration};
use omnisurf_camera::CameraInfo;
use omnisurf_core::calib::LateralCalibration;
use omnisurf_core::camera::Intrinsics;
use omnisurf_core::geometry::{Homography, Polygon, RigidTransform};
use omnisurf_core::nalgebra::{Matrix3, Vector2, Vector3};
use omnisurf_core::zone::ZoneSpec;
use omnisurf_fuzz::{flag, level, mode, FrameHead, Header, Writer};
use omnisurf_replay::{write_camera, write_png16, write_targets};

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn put(dir: &Path, name: &str, bytes: &[u8]) -> Result<()> {
    fs::create_dir_all(dir)?;
    fs::write(dir.join(name), bytes)?;
    println!("{}/{name}: {} bytes", dir.display(), bytes.len());
    Ok(())
}

/// The core unit tests' small level camera (64x48, L on row 25).
fn small_calibration() -> Result<LateralCalibration> {
    let square = [
        Vector2::new(-500.0, 0.0),
        Vector2::new(500.0, 0.0),
        Vector2::new(500.0, 3000.0),
        Vector2::new(-500.0, 3000.0),
    ];
    Ok(LateralCalibration {
        intrinsics: Intrinsics::pinhole(64, 48, 600.0, 600.0, 31.5, 23.5),
        zone: ZoneSpec {
            line: [(0.0, 25.0), (63.0, 25.0)],
            rows: 6,
            min_depth_mm: 500.0,
            max_depth_mm: 2000.0,
            band_low_mm: -10.0,
            band_high_mm: 25.0,
        },
        to_surface: RigidTransform::new_checked(level(), Vector3::new(0.0, 0.0, 2.5))?,
        homography: Homography::new_checked(Matrix3::identity())?,
        workspace: Polygon::new_checked(&square)?,
        merge_distance_mm: 15.0,
        blobs: Default::default(),
        tracker: Default::default(),
        masked: Default::default(),
    })
}

fn rects(w: &mut Writer, flags: u8, dt_us: i32, blocks: &[(u16, u16, u16, u16, u16)]) {
    FrameHead {
        flags,
        dt_us,
        mode: mode::RECTS,
        ..FrameHead::default()
    }
    .write(w);
    w.u8(blocks.len() as u8);
    for &(x, y, bw, bh, v) in blocks {
        [x, y, bw, bh, v].iter().for_each(|&f| w.u16(f));
    }
}

fn main() -> Result<()> {
    let seeds = Path::new("seeds");

    // --- pipeline, small camera: a touch that starts, moves and ends; two
    // fingers adjacent in the image; a wrong-size frame; the source lost.
    let small = small_calibration()?;
    let mut w = Writer::default();
    Header::of(&small, 0, 1.0).write(&mut w);
    for i in 0..6u16 {
        rects(&mut w, 0, 33_333, &[(28 + i, 20, 8, 6, 1000)]);
    }
    for _ in 0..7 {
        rects(&mut w, 0, 33_333, &[]);
    }
    rects(
        &mut w,
        0,
        33_333,
        &[(20, 20, 10, 6, 1000), (30, 20, 8, 6, 1300)],
    );
    put(&seeds.join("pipeline"), "small-touch-end", &w.out)?;

    let mut w = Writer::default();
    let mut h = Header::of(&small, 3, 1.0);
    h.rotation_mode = 0; // level times a small quaternion
    h.quaternion = [1.0, 0.001, -0.002, 0.0005];
    h.distorted = 1;
    h.distortion = [0.05, -0.01, 0.001, 0.0, 0.0];
    h.write(&mut w);
    for _ in 0..5 {
        rects(
            &mut w,
            0,
            33_333,
            &[(28, 20, 8, 6, 1000), (45, 21, 9, 5, 1500)],
        );
    }
    FrameHead {
        flags: flag::SIZE,
        dt_us: 33_333,
        size: [32, 24],
        stride_pad: 3,
        mode: mode::RUNS,
    }
    .write(&mut w);
    w.u16(1);
    w.u16(200);
    w.u16(900);
    rects(&mut w, flag::LOST, -100_000, &[(28, 20, 8, 6, 1000)]);
    FrameHead {
        flags: flag::DROP,
        dt_us: 33_333,
        ..FrameHead::default()
    }
    .write(&mut w);
    for _ in 0..5 {
        rects(&mut w, 0, 0, &[(28, 20, 8, 6, 1000)]);
    }
    put(&seeds.join("pipeline"), "small-faults", &w.out)?;

    // --- pipeline, the simulator's wall rig as calibrated from its session,
    // with the zone rows of real multi-touch frames.
    eprintln!("calibrating the simulated wall rig (seconds)...");
    let (pipeline, _) = omnisurf_eval::eval::calibrated("wall", 1)?;
    let calib = pipeline.detector().calibration().clone();
    let (cw, ch) = (calib.intrinsics.width, calib.intrinsics.height);
    let zone = pipeline.detector().zone();
    let rows: Vec<u16> = (0..calib.zone.rows)
        .flat_map(|level| {
            zone.runs(level, ch)
                .map(|(row, _, _)| row)
                .collect::<Vec<_>>()
        })
        .collect();
    let (first, last) = (
        *rows.iter().min().ok_or("empty zone")?,
        *rows.iter().max().ok_or("empty zone")?,
    );
    let mut scenario = omnisurf_runtime::scenarios::lateral("multi2", 1, 0.0)?;
    let camera = scenario.frames.camera().clone();
    // Frames where a finger touches, from a little before its first touch.
    let touching = scenario
        .truth
        .iter()
        .position(|t| t.contacts.iter().any(|c| c.touching))
        .unwrap_or(0);
    let start = touching.saturating_sub(2);
    let mut buf = Vec::new();
    let mut zone_frames = Vec::new();
    for i in start..(start + 8).min(scenario.frames.len()) {
        scenario.frames.read(i, &mut buf)?;
        zone_frames.push(buf.clone());
    }
    for (name, frames, lost_at) in [("wall-multi2", 5, None), ("wall-multi2-lost", 7, Some(5))] {
        let mut w = Writer::default();
        Header::of(&calib, 0, camera.depth_unit_mm).write(&mut w);
        for (k, px) in zone_frames.iter().take(frames).enumerate() {
            FrameHead {
                flags: if lost_at == Some(k) { flag::LOST } else { 0 },
                dt_us: 33_333,
                mode: mode::RUNS,
                ..FrameHead::default()
            }
            .write(&mut w);
            // Pixels outside the zone rows or the depth range do not change
            // what the pipeline does: zero them, and write the frame as runs.
            let (a, b) = (
                usize::from(first) * usize::from(cw),
                (usize::from(last) + 1) * usize::from(cw),
            );
            let (lo, hi) = (calib.zone.min_depth_mm, calib.zone.max_depth_mm);
            let keep = |i: usize, v: u16| {
                let mm = f32::from(v) * camera.depth_unit_mm;
                (a..b).contains(&i) && mm >= lo && mm <= hi
            };
            let mut runs: Vec<(u16, u16)> = Vec::new();
            for (i, &v) in px.iter().enumerate() {
                let v = if keep(i, v) { v } else { 0 };
                match runs.last_mut() {
                    Some((n, last)) if *last == v && *n < u16::MAX => *n += 1,
                    _ => runs.push((1, v)),
                }
            }
            w.u16(runs.len() as u16);
            runs.iter().for_each(|&(n, v)| {
                w.u16(n);
                w.u16(v)
            });
        }
        for _ in 0..3 {
            FrameHead {
                dt_us: 33_333,
                mode: mode::REPEAT,
                ..FrameHead::default()
            }
            .write(&mut w);
        }
        put(&seeds.join("pipeline"), name, &w.out)?;
    }

    // --- calib_file: the calibration file of that run, and two broken ones.
    let sensor = SensorCalibration::from_core(
        0,
        camera.depth_unit_mm,
        &calib,
        PlaneSection {
            normal: [0.0, -1.0, 0.0],
            offset_mm: 0.0,
            inliers: 1000,
        },
        0.5,
        9,
    );
    let file = CalibrationFile {
        version: omnisurf_calib::calib_file::VERSION,
        sensor: vec![sensor],
    };
    let tmp = std::env::temp_dir().join(format!("omnisurf-seeds-{}", std::process::id()));
    fs::create_dir_all(&tmp)?;
    file.save(&tmp.join("calibration.toml"))?;
    let text = fs::read_to_string(tmp.join("calibration.toml"))?;
    let cf = seeds.join("calib_file");
    put(&cf, "wall.toml", text.as_bytes())?;
    put(&cf, "truncated.toml", &text.as_bytes()[..text.len() / 2])?;
    let nan = text.replacen("matrix = [", "matrix = [\n    [nan, 0.0, 0.0],", 1);
    put(&cf, "nan-homography.toml", nan.as_bytes())?;

    // --- recording: a PNG cropped from a real frame around the zone, the
    // rig's camera.toml, a fakenect PGM, INDEX.txt, frames.csv, truth, targets.
    let rec = seeds.join("recording");
    let (x0, y0, pw, ph) = (
        288usize,
        usize::from(first.saturating_sub(8)),
        48usize,
        24usize,
    );
    let px = &zone_frames[zone_frames.len() / 2];
    let crop: Vec<u16> = (0..ph)
        .flat_map(|r| {
            let at = (y0 + r) * usize::from(cw) + x0;
            px[at..at + pw].to_vec()
        })
        .collect();
    write_png16(&tmp.join("f.png"), pw as u32, ph as u32, &crop)?;
    let mut bytes = vec![0u8, 1u8];
    bytes.extend(fs::read(tmp.join("f.png"))?);
    put(&rec, "png-frame", &bytes)?;

    write_camera(&camera, &tmp.join("camera.toml"))?;
    let mut bytes = vec![1u8, 0b0010_0011];
    bytes.extend(fs::read(tmp.join("camera.toml"))?);
    put(&rec, "camera-toml", &bytes)?;

    // 16x8 PGM of raw disparity from the same crop: mm -> raw 11-bit.
    let options = (15u8 << 4) | (7 << 1) | 1;
    let mut bytes = vec![2u8, options];
    for r in 0..8 {
        for c in 0..16 {
            let mm = f64::from(crop[(r + 8) * pw + c + 16]);
            let raw = if mm > 0.0 {
                ((1000.0 / mm - 3.330_949_516_1) / -0.003_071_101_6).clamp(0.0, 2047.0) as u16
            } else {
                2047
            };
            bytes.extend(raw.to_le_bytes());
        }
    }
    put(&rec, "fakenect-pgm", &bytes)?;

    let index = "r-1294158981.123456-1000.ppm\nd-1294158981.123456-1001.pgm\na-1294158981.2-1002.dump\nd-1294158981.156789-2001.pgm\n";
    put(
        &rec,
        "index-txt",
        &[&[3u8, 0][..], index.as_bytes()].concat(),
    )?;

    let mut sim = omnisurf_runtime::scenarios::lateral("fig4", 1, 0.0)?;
    let out = tmp.join("rec");
    sim.frames = Box::new(Truncated(sim.frames, 4));
    omnisurf_runtime::scenarios::write(&sim, &out)?;
    let csv = fs::read_to_string(out.join("frames.csv"))?;
    put(
        &rec,
        "frames-csv",
        &[&[4u8, 3][..], csv.as_bytes()].concat(),
    )?;
    let truth = fs::read_to_string(out.join("truth.jsonl"))?;
    let truth: String = truth.lines().take(3).map(|l| format!("{l}\n")).collect();
    put(
        &rec,
        "truth-jsonl",
        &[&[5u8, 0][..], truth.as_bytes()].concat(),
    )?;
    let session = omnisurf_runtime::scenarios::lateral("calibration-wall", 1, 0.0)?;
    write_targets(
        &tmp.join("targets.csv"),
        &session.targets[..4.min(session.targets.len())],
    )?;
    let targets = fs::read(tmp.join("targets.csv"))?;
    put(&rec, "targets-csv", &[&[6u8, 0][..], &targets[..]].concat())?;
    fs::remove_dir_all(&tmp)?;

    // The pipeline seeds must reach the tracker: each makes events.
    for entry in fs::read_dir(seeds.join("pipeline"))? {
        let path = entry?.path();
        let events = omnisurf_fuzz::pipeline_case(&fs::read(&path)?);
        println!("{}: {events} events", path.display());
        if events == 0 {
            return Err(format!("{} produces no events", path.display()).into());
        }
    }
    Ok(())
}

/// The first `n` frames of a source.
struct Truncated(Box<dyn omnisurf_frames::Frames + Send>, usize);

impl omnisurf_frames::Frames for Truncated {
    fn camera(&self) -> &CameraInfo {
        self.0.camera()
    }
    fn len(&self) -> usize {
        self.0.len().min(self.1)
    }
    fn read(
        &mut self,
        index: usize,
        buf: &mut Vec<u16>,
    ) -> std::result::Result<omnisurf_core::io::FrameInfo, omnisurf_frames::ReadError> {
        self.0.read(index, buf)
    }
}
