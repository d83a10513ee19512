//! Invariants of the event stream (issue 8), as property tests on simulated
//! streams with injected faults (frames dropped, frames of the wrong size,
//! time going backwards, the source lost mid-stream):
//!
//! - every `start` is followed by exactly one `end` or `cancel` of the same
//!   id, and nothing else refers to an id that is not down;
//! - an id is never started again while it is down;
//! - no event refers to a point outside the workspace polygon Q;
//! - the JSONL writer's `seq` increases by one per line, from 0.
//!
//! The wall rig is calibrated once from its simulated session (seconds).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // its helpers are test code too

use std::collections::BTreeSet;
use std::sync::OnceLock;

use omnisurf_camera::CameraInfo;
use omnisurf_core::config::MAX_EVENTS;
use omnisurf_core::event::TouchEvent;
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::io::FrameInfo;
use omnisurf_core::nalgebra::Vector2;
use omnisurf_core::pipeline::Pipeline;
use omnisurf_frames::Sequential;
use omnisurf_frames::{Frames, ReadError};
use omnisurf_runtime::jsonl::JsonlWriter;
use omnisurf_runtime::outputs::Outputs;
use omnisurf_runtime::run::{run, RunOptions};
use omnisurf_runtime::sensors::Sensors;
use omnisurf_tests::invariants::{in_polygon, Invariants};
use proptest::prelude::*;

/// Scenarios with touches, several fingers, hovering and noise.
const SCENARIOS: [&str; 5] = ["multi2", "multi3", "hover", "episodes", "fig4"];
/// Frames of each case (rendering costs about 3 ms a frame).
const FRAMES: usize = 150;

fn calibrated() -> &'static Pipeline {
    static PIPELINE: OnceLock<Pipeline> = OnceLock::new();
    PIPELINE.get_or_init(|| {
        omnisurf_eval::eval::calibrated("wall", 1)
            .expect("the simulated wall rig calibrates")
            .0
    })
}

/// Checks a JSONL stream: one JSON object per line, `seq` from 0 up by one,
/// touch lines paired as the core events are.
fn check_jsonl(text: &str, workspace: &[Vector2<f32>]) -> Result<usize, String> {
    let mut down = BTreeSet::new();
    for (n, line) in text.lines().enumerate() {
        let v: serde_json::Value =
            serde_json::from_str(line).map_err(|e| format!("line {n}: {e}: {line}"))?;
        if v["seq"].as_u64() != Some(n as u64) {
            return Err(format!("line {n} has seq {}: {line}", v["seq"]));
        }
        if v["kind"] != "touch" {
            continue;
        }
        let id = v["id"].as_u64().ok_or(format!("line {n}: no id"))?;
        let ok = match v["phase"].as_str() {
            Some("start") => down.insert(id),
            Some("move") => down.contains(&id),
            Some("end" | "cancel") => down.remove(&id),
            _ => false,
        };
        if !ok {
            return Err(format!("line {n}: phase out of order: {line}"));
        }
        let (x, y) = (v["x_mm"].as_f64(), v["y_mm"].as_f64());
        let (Some(x), Some(y)) = (x, y) else {
            return Err(format!("line {n}: no position: {line}"));
        };
        // Two decimals in the file: allow for the rounding.
        let p = Vector2::new(x as f32, y as f32);
        let grown = in_polygon(workspace, p)
            || [(-0.006, 0.0), (0.006, 0.0), (0.0, -0.006), (0.0, 0.006)]
                .iter()
                .any(|&(dx, dy)| in_polygon(workspace, p + Vector2::new(dx, dy)));
        if !grown {
            return Err(format!("line {n}: outside the workspace: {line}"));
        }
    }
    Ok(text.lines().count())
}

/// A fault injected before a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fault {
    /// The frame never arrives.
    Drop,
    /// The frame arrives half as wide and high.
    WrongSize,
    /// The frame's time stamp is a second earlier.
    Backwards,
    /// The source is lost before this frame, and comes back with it.
    Lost,
}

fn fault() -> impl Strategy<Value = Fault> {
    prop_oneof![
        Just(Fault::Drop),
        Just(Fault::WrongSize),
        Just(Fault::Backwards),
        Just(Fault::Lost)
    ]
}

/// Runs `frames` frames of a scenario through a fresh copy of the
/// calibrated pipeline with `faults`, checking every event and the JSONL.
fn run_case(name: &str, seed: u64, faults: &[(usize, Fault)]) -> Result<(), String> {
    let mut scenario =
        omnisurf_runtime::scenarios::lateral(name, seed, 6.0).map_err(|e| e.to_string())?;
    let mut pipeline = Box::new(calibrated().clone());
    let mut check = Invariants::new(pipeline.detector().calibration().workspace.vertices());
    let camera = scenario.frames.camera().clone();
    let (w, h) = (camera.intrinsics.width, camera.intrinsics.height);
    let shared = Shared::default();
    let mut sink = JsonlWriter::new(shared.clone());
    let mut events: heapless::Vec<TouchEvent, MAX_EVENTS> = heapless::Vec::new();
    let mut buf = Vec::new();
    let (mut refused, mut wrong) = (0, 0);
    let mut last = FrameInfo { index: 0, t_us: 0 };
    let mut emit = |events: &[TouchEvent], check: &mut Invariants, down: u16| {
        for e in events {
            check.event(e)?;
            sink.event(e, down).map_err(|e| e.to_string())?;
        }
        Ok::<_, String>(())
    };
    for i in 0..scenario.frames.len().min(FRAMES) {
        let mut info = scenario
            .frames
            .read(i, &mut buf)
            .map_err(|e| e.to_string())?;
        let here: Vec<Fault> = faults
            .iter()
            .filter(|(at, _)| *at == i)
            .map(|&(_, f)| f)
            .collect();
        if here.contains(&Fault::Lost) {
            events.clear();
            let stats = pipeline.source_lost(last, &mut events);
            emit(&events, &mut check, stats.touches_down)?;
            if check.down() != 0 || stats.touches_down != 0 {
                return Err(format!(
                    "touches left down after source_lost: {}",
                    check.down()
                ));
            }
        }
        if here.contains(&Fault::Drop) {
            continue;
        }
        if here.contains(&Fault::Backwards) {
            info.t_us = info.t_us.saturating_sub(1_000_000);
        }
        let (fw, fh) = if here.contains(&Fault::WrongSize) {
            (w / 2, h / 2)
        } else {
            (w, h)
        };
        let frame = DepthFrame::new_checked(&buf, fw, fh, usize::from(fw), camera.depth_unit_mm)
            .map_err(|e| e.to_string())?;
        events.clear();
        match pipeline.process(&frame, info, &mut events) {
            Ok(stats) => {
                if stats.events_dropped != 0 {
                    return Err(format!(
                        "frame {i}: {} events dropped",
                        stats.events_dropped
                    ));
                }
                emit(&events, &mut check, stats.touches_down)?;
                if usize::from(stats.touches_down) != check.down() {
                    return Err(format!(
                        "frame {i}: {} touches down, events say {}",
                        stats.touches_down,
                        check.down()
                    ));
                }
            }
            Err(_) if (fw, fh) != (w, h) => refused += 1,
            Err(e) => return Err(format!("frame {i} refused: {e}")),
        }
        wrong += usize::from((fw, fh) != (w, h));
        last = info;
    }
    events.clear();
    let stats = pipeline.source_lost(last, &mut events);
    emit(&events, &mut check, stats.touches_down)?;
    if check.down() != 0 {
        return Err(format!("touches never ended: {}", check.down()));
    }
    if check.starts != check.finishes {
        return Err(format!("{} starts, {} ends", check.starts, check.finishes));
    }
    if refused != wrong {
        return Err(format!("{wrong} wrong-size frames, {refused} refused"));
    }
    let lines = sink.written();
    let text = String::from_utf8(shared.0.lock().unwrap().clone()).map_err(|e| e.to_string())?;
    let n = check_jsonl(&text, check.workspace())?;
    if n as u64 != lines {
        return Err(format!("writer counted {lines} lines, file has {n}"));
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 10, ..ProptestConfig::default() })]

    #[test]
    fn event_invariants_hold_under_faults(
        scenario in 0..SCENARIOS.len(),
        seed in any::<u64>(),
        faults in proptest::collection::vec((0..FRAMES, fault()), 0..16),
    ) {
        let name = SCENARIOS[scenario];
        if let Err(e) = run_case(name, seed, &faults) {
            return Err(TestCaseError::fail(format!("{name} seed {seed}: {e}")));
        }
    }
}

/// Frames with bad frames mixed in, as a source gives them: unreadable
/// frames and frames of the wrong size.
struct Faulty {
    inner: Box<dyn Frames + Send>,
    bad: BTreeSet<usize>,
    short: BTreeSet<usize>,
    limit: usize,
}

impl Frames for Faulty {
    fn camera(&self) -> &CameraInfo {
        self.inner.camera()
    }
    fn len(&self) -> usize {
        self.inner.len().min(self.limit)
    }
    fn read(&mut self, index: usize, buf: &mut Vec<u16>) -> Result<FrameInfo, ReadError> {
        if self.bad.contains(&index) {
            return Err(ReadError::Store(format!("frame {index}: corrupt").into()));
        }
        let info = self.inner.read(index, buf)?;
        if self.short.contains(&index) {
            buf.truncate(buf.len() / 4);
        }
        Ok(info)
    }
}

/// The host's frame loop drops and counts bad frames, and its JSONL keeps
/// `seq` and the pairing of events, ending with touches cancelled.
#[test]
fn run_drops_and_counts_bad_frames_and_its_jsonl_keeps_the_invariants() {
    let pipeline = calibrated();
    for (name, seed) in [("multi3", 7), ("episodes", 11)] {
        let scenario = omnisurf_runtime::scenarios::lateral(name, seed, 6.0).unwrap();
        let mut frames = Faulty {
            inner: scenario.frames,
            bad: [3, 40, 41, 90].into(),
            short: [10, 60, 61, 62].into(),
            limit: FRAMES,
        };
        let mut check = Invariants::new(pipeline.detector().calibration().workspace.vertices());
        let mut sensors = Sensors::single(pipeline.detector().calibration().clone(), 0).unwrap();
        let shared = Shared::default();
        let mut outputs = Outputs {
            jsonl: Some(JsonlWriter::new(Box::new(shared.clone()))),
            ..Outputs::default()
        };
        let mut failure = None;
        let summary = run(
            vec![Box::new(Sequential::new(&mut frames))],
            &mut sensors,
            &mut outputs,
            RunOptions::default(),
            |_, _, events| {
                for e in events {
                    if let Err(err) = check.event(e) {
                        failure.get_or_insert(err);
                    }
                }
            },
        )
        .unwrap();
        assert_eq!(failure, None, "{name}");
        assert_eq!(summary.frames_dropped, 8, "{name}: {summary:?}");
        assert_eq!(summary.frames, FRAMES as u64 - 8, "{name}");
        assert!(check.down() == 0, "{name}: touches left down");
        assert!(summary.touches > 0, "{name}: no touches at all");
        let text = String::from_utf8(shared.0.lock().unwrap().clone()).unwrap();
        let lines = check_jsonl(&text, check.workspace()).unwrap();
        assert_eq!(
            lines as u64,
            outputs.jsonl.as_ref().map_or(0, |j| j.written())
        );
        let last: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
        assert_eq!(last["kind"], "status");
        assert_eq!(last["health"], "ended");
        assert_eq!(last["frames_dropped"], 8);
    }
}

/// A writer whose bytes can be read while the `JsonlWriter` owns it.
#[derive(Clone, Default)]
struct Shared(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

impl std::io::Write for Shared {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}
