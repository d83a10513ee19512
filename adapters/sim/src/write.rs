//! Writing scenarios as recording directories (with `omnisurf-replay`).
//!
//! A written directory holds what `omnisurf-replay` reads (`camera.toml`,
//! `frames/NNNNNN.png`, `frames.csv`, `truth.jsonl`) and, beside it:
//! - `targets.csv` — the touch holds (height 0) as `frame_start,frame_end,u,v`,
//!   the input of `omnisurf calibrate --targets` (only if there are any);
//! - `spans.csv` — every hold, with `height_mm` and the grid `point` index
//!   (the sensitivity experiment's holds above the surface too);
//! - `sim.toml` — the rig's ground truth: camera pose, the transform {R, t}
//!   from camera to surface frame, the homography H to display coordinates,
//!   the horizon L, τh, the workspace and the depth range.

use std::fmt::Write as _;
use std::fs;
use std::path::Path;
use std::sync::mpsc;

use omnisurf_camera::CameraInfo;
use omnisurf_replay::{
    write_targets, RecordingWriter, ReplayError, Target, TruthContact, TruthFrame,
};

use crate::hand::TOUCH_HEIGHT_MM;
use crate::rig::Rig;
use crate::scenario::{FrameTruth, Scenario, SimRecording, TargetSpan};

/// The `camera.toml` of a rig.
pub fn camera_info(rig: &Rig) -> CameraInfo {
    CameraInfo {
        intrinsics: rig.intrinsics,
        depth_unit_mm: rig.depth_unit_mm,
        name: Some(format!(
            "omnisurf-sim {} (Xtion / Kinect v1 model)",
            rig.name
        )),
    }
}

/// One frame's truth as `truth.jsonl` holds it.
pub fn replay_truth(t: &FrameTruth) -> TruthFrame {
    TruthFrame {
        frame: t.frame,
        contacts: t
            .contacts
            .iter()
            .map(|c| TruthContact {
                u: c.u,
                v: c.v,
                height_mm: c.height_mm,
                touching: c.touching,
                finger: Some(c.finger),
            })
            .collect(),
    }
}

/// The touch holds (height at most [`TOUCH_HEIGHT_MM`]) as calibration targets.
pub fn replay_targets(spans: &[TargetSpan]) -> Vec<Target> {
    spans
        .iter()
        .filter(|t| t.height_mm <= TOUCH_HEIGHT_MM)
        .map(|t| Target {
            frame_start: t.frame_start,
            frame_end: t.frame_end,
            u: t.u,
            v: t.v,
        })
        .collect()
}

/// Frames rendered ahead of the writer.
const QUEUE: usize = 8;

/// Renders `scenario` and writes it to `dir` (see the module docs); returns
/// the number of frames written. Frames are rendered on a second thread while
/// the first encodes, one frame in memory at a time per queue slot.
pub fn write_scenario(scenario: &Scenario, dir: &Path) -> Result<usize, ReplayError> {
    write_scenario_with_progress(scenario, dir, &mut |_, _| {})
}

/// [`write_scenario`], calling `progress(frames_written, total)` after each frame.
pub fn write_scenario_with_progress(
    scenario: &Scenario,
    dir: &Path,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<usize, ReplayError> {
    let mut writer = RecordingWriter::create(dir, &camera_info(&scenario.rig))?;
    let total = scenario.len() as usize;
    let result = std::thread::scope(|s| {
        let (tx, rx) = mpsc::sync_channel::<(u32, Vec<u16>)>(QUEUE);
        s.spawn(move || {
            for frame in scenario.frames() {
                if tx.send(frame).is_err() {
                    break; // the writer stopped on an error
                }
            }
        });
        for (i, pixels) in rx {
            writer.write_frame(&pixels, scenario.t_us(i))?;
            writer.write_truth(&replay_truth(&scenario.truth(i)))?;
            progress(i as usize + 1, total);
        }
        Ok(())
    });
    result?;
    let n = writer.finish()?;
    write_extras(
        dir,
        &scenario.rig,
        &scenario.targets,
        &scenario.name,
        scenario.seed,
        n,
    )?;
    Ok(n)
}

/// Writes an in-memory recording to `dir` (see the module docs).
pub fn write_recording(rec: &SimRecording, dir: &Path) -> Result<usize, ReplayError> {
    let camera = CameraInfo {
        intrinsics: rec.camera,
        depth_unit_mm: rec.depth_unit_mm,
        name: Some(format!("omnisurf-sim {}", rec.name)),
    };
    let mut writer = RecordingWriter::create(dir, &camera)?;
    for ((pixels, &t), truth) in rec.frames.iter().zip(&rec.t_us).zip(&rec.truth) {
        writer.write_frame(pixels, t)?;
        writer.write_truth(&replay_truth(truth))?;
    }
    let n = writer.finish()?;
    write_extras(dir, &rec.rig, &rec.targets, &rec.name, 0, n)?;
    Ok(n)
}

fn write_extras(
    dir: &Path,
    rig: &Rig,
    spans: &[TargetSpan],
    name: &str,
    seed: u64,
    frames: usize,
) -> Result<(), ReplayError> {
    let targets = replay_targets(spans);
    if !targets.is_empty() {
        write_targets(&dir.join("targets.csv"), &targets)?;
    }
    if !spans.is_empty() {
        let mut csv = String::from("frame_start,frame_end,u,v,height_mm,point\n");
        for t in spans {
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{}",
                t.frame_start, t.frame_end, t.u, t.v, t.height_mm, t.point
            );
        }
        let path = dir.join("spans.csv");
        fs::write(&path, csv).map_err(|e| ReplayError::io(&path, e))?;
    }
    let path = dir.join("sim.toml");
    fs::write(&path, sim_toml(rig, name, seed, frames)).map_err(|e| ReplayError::io(&path, e))
}

/// A TOML float (always with a decimal point or exponent).
fn f(x: f32) -> String {
    if x.is_finite() {
        format!("{x:?}")
    } else {
        "nan".into()
    }
}

fn arr(xs: &[f32]) -> String {
    let items: Vec<String> = xs.iter().map(|&x| f(x)).collect();
    format!("[{}]", items.join(", "))
}

/// The rig's ground truth as TOML.
pub fn sim_toml(rig: &Rig, scenario: &str, seed: u64, frames: usize) -> String {
    let mut s = String::new();
    let p = &rig.pose;
    let tr = p.surface_transform();
    let r = tr.rotation;
    let d = &rig.display;
    let [(c0, r0), (c1, r1)] = rig.horizon_line();
    let _ = writeln!(s, "# Ground truth of an omnisurf-sim recording.\n[sim]");
    let _ = writeln!(
        s,
        "scenario = \"{scenario}\"\nseed = {seed}\nframes = {frames}\nfps = {}",
        crate::scenario::FPS
    );
    let _ = writeln!(s, "touch_height_mm = {}", f(TOUCH_HEIGHT_MM));
    let _ = writeln!(s, "\n[rig]\nname = \"{}\"", rig.name);
    let _ = writeln!(s, "camera_position_mm = {}", arr(&p.position_mm));
    let _ = writeln!(
        s,
        "yaw_deg = {}\npitch_deg = {}\nroll_deg = {}",
        f(p.yaw_deg),
        f(p.pitch_deg),
        f(p.roll_deg)
    );
    let _ = writeln!(
        s,
        "depth_range_mm = {}",
        arr(&[rig.depth_range_mm.0, rig.depth_range_mm.1])
    );
    let _ = writeln!(s, "horizon_line = [{}, {}]", arr(&[c0, r0]), arr(&[c1, r1]));
    let _ = writeln!(s, "zone_rows = {}", rig.zone_rows());
    let ws: Vec<String> = rig.workspace.iter().map(|v| arr(v)).collect();
    let _ = writeln!(s, "workspace_mm = [{}]", ws.join(", "));
    let _ = writeln!(s, "# surface = R * camera + t (rows of R)");
    let _ = writeln!(
        s,
        "surface_from_camera_r = [{}, {}, {}]",
        arr(&[r[(0, 0)], r[(0, 1)], r[(0, 2)]]),
        arr(&[r[(1, 0)], r[(1, 1)], r[(1, 2)]]),
        arr(&[r[(2, 0)], r[(2, 1)], r[(2, 2)]])
    );
    let t = tr.translation;
    let _ = writeln!(s, "surface_from_camera_t = {}", arr(&[t.x, t.y, t.z]));
    let _ = writeln!(
        s,
        "\n[display]\nwidth_px = {}\nheight_px = {}",
        d.width_px, d.height_px
    );
    let _ = writeln!(
        s,
        "origin_mm = {}\nmm_per_px = {}",
        arr(&d.origin_mm),
        f(d.mm_per_px)
    );
    let _ = writeln!(
        s,
        "u_axis = {}\nv_axis = {}",
        arr(&d.u_axis),
        arr(&d.v_axis)
    );
    if let Ok(h) = d.homography() {
        let m = h.matrix();
        let _ = writeln!(
            s,
            "# display [u v 1] ~ H [x y 1] (surface mm; rows of H)\nhomography = [{}, {}, {}]",
            arr(&[m[(0, 0)], m[(0, 1)], m[(0, 2)]]),
            arr(&[m[(1, 0)], m[(1, 1)], m[(1, 2)]]),
            arr(&[m[(2, 0)], m[(2, 1)], m[(2, 2)]])
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use omnisurf_replay::{read_targets, Recording};

    #[test]
    fn a_written_scenario_reads_back() {
        let dir = tempfile::tempdir();
        assert!(dir.is_ok());
        let Ok(dir) = dir else { return };
        let rig = Rig::bench();
        let scen = crate::calibration(&rig, 4);
        // Enough frames for the first target hold.
        let first_end = scen.targets.first().map_or(0, |t| t.frame_end);
        let n = scen
            .targets
            .get(1)
            .map_or(first_end + 1, |t| t.frame_end + 1);
        let scen = scen.take(n);
        let written = write_scenario(&scen, dir.path());
        assert_eq!(written.as_ref().ok(), Some(&(n as usize)), "{written:?}");
        let rec = Recording::open(dir.path());
        assert!(rec.is_ok(), "{:?}", rec.err());
        let Ok(rec) = rec else { return };
        assert_eq!(rec.len(), n as usize);
        assert_eq!(rec.camera().intrinsics, rig.intrinsics);
        let mut buf = Vec::new();
        let mut expect = vec![0u16; scen.frame_len()];
        for i in [0, n / 2, n - 1] {
            assert!(rec.read_frame(i as usize, &mut buf).is_ok());
            scen.render_frame(i, &mut expect);
            assert!(buf == expect, "frame {i} differs after the round trip");
            assert_eq!(rec.t_us(i as usize), scen.t_us(i));
        }
        let truth = rec.truth();
        let truth = truth.ok().flatten().unwrap_or_default();
        assert_eq!(truth.len(), n as usize);
        let i = scen.targets.first().map_or(0, |t| t.frame_start);
        assert_eq!(truth.get(i as usize), Some(&replay_truth(&scen.truth(i))));
        let targets = read_targets(&dir.path().join("targets.csv")).unwrap_or_default();
        assert_eq!(targets, replay_targets(&scen.targets));
        assert_eq!(targets.len(), 2);
        let toml = fs::read_to_string(dir.path().join("sim.toml")).unwrap_or_default();
        assert!(toml.contains("zone_rows = ") && toml.contains("homography = "));
        let parsed = toml.parse::<toml::Table>();
        assert!(parsed.is_ok(), "{parsed:?}");
        let zone = parsed
            .ok()
            .and_then(|t| t.get("rig")?.get("zone_rows")?.as_integer());
        assert_eq!(zone, Some(i64::from(rig.zone_rows())));
    }

    #[test]
    fn an_in_memory_recording_writes_too() {
        let Ok(dir) = tempfile::tempdir() else { return };
        let rec = crate::demo(&Rig::wall(), 2).take(6).record();
        assert_eq!(write_recording(&rec, dir.path()).ok(), Some(6));
        let back = Recording::open(dir.path());
        assert!(back.as_ref().is_ok_and(|r| r.len() == 6));
        let mut buf = Vec::new();
        assert!(back.is_ok_and(|r| r.read_frame(5, &mut buf).is_ok()));
        assert!(rec.frames.get(5).is_some_and(|f| *f == buf));
    }
}
