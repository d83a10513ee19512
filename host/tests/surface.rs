//! The surface method end to end through the command line: simulate a
//! curved panel seen at an angle → `calibrate --mode surface` → `run` →
//! the touch events match the simulator's truth.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // its helpers are test code too

use std::path::Path;

use omnisurf_replay::read_truth;

mod common;
use common::ok;

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

#[derive(Debug)]
struct Touch {
    frame: u32,
    u: f32,
    v: f32,
}

#[test]
fn sim_calibrate_run_on_a_curved_panel_matches_the_truth() {
    let dir = tempfile::tempdir().expect("temp dir");
    let cal = dir.path().join("cal");
    let ses = dir.path().join("session");
    let calib = dir.path().join("calib.toml");
    let events = dir.path().join("events.jsonl");
    ok(&[
        "sim",
        "surface",
        "--scenario",
        "calibration-curved-angled",
        "--seed",
        "5",
        "--out",
        s(&cal),
    ]);
    let report = ok(&[
        "calibrate",
        "--mode",
        "surface",
        "--source",
        &format!("replay:{}", s(&cal)),
        "--targets",
        s(&cal.join("targets.csv")),
        "--out",
        s(&calib),
    ]);
    assert!(
        report.contains("surface fit: RMS") && report.contains("control points"),
        "{report}"
    );
    let rms: f64 = report
        .split("RMS ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|r| r.parse().ok())
        .expect("RMS printed");
    assert!(rms <= 1.5, "{report}");
    ok(&[
        "sim",
        "surface",
        "--scenario",
        "session-curved-angled",
        "--seed",
        "9",
        "--duration",
        "8",
        "--out",
        s(&ses),
    ]);
    ok(&[
        "run",
        "--source",
        &format!("replay:{}", s(&ses)),
        "--calib",
        s(&calib),
        "--sink",
        &format!("jsonl:{}", s(&events)),
    ]);
    let touches: Vec<(String, Touch)> = std::fs::read_to_string(&events)
        .expect("events written")
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|e| e["kind"] == "touch")
        .map(|e| {
            let t = Touch {
                frame: e["frame"].as_u64().unwrap_or(0) as u32,
                u: e["u"].as_f64().unwrap_or(f64::NAN) as f32,
                v: e["v"].as_f64().unwrap_or(f64::NAN) as f32,
            };
            (e["phase"].as_str().unwrap_or("").to_string(), t)
        })
        .collect();
    let starts: Vec<&Touch> = touches
        .iter()
        .filter(|(p, _)| p == "start")
        .map(|(_, t)| t)
        .collect();
    let truth = read_truth(&ses.join("truth.jsonl")).expect("truth");
    // Every start lies within 20 mm (display px are 1 mm) of a finger that
    // touches or is less than 10 mm up (the method's touch sensitivity; the
    // requirement is about hovers of 10 mm and more).
    let near_touch = |t: &Touch| {
        truth
            .iter()
            .filter(|f| f.frame + 3 >= t.frame && f.frame <= t.frame)
            .any(|f| {
                f.contacts
                    .iter()
                    .any(|c| c.height_mm < 10.0 && (c.u - t.u).hypot(c.v - t.v) <= 20.0)
            })
    };
    let good = starts.iter().filter(|t| near_touch(t)).count();
    // Every touch episode held 10 frames or more had a touch down near the
    // finger during it.
    let mut open: std::collections::BTreeMap<u32, (u32, u32)> = Default::default();
    let mut episodes = Vec::new();
    for f in &truth {
        for c in &f.contacts {
            let id = c.finger.unwrap_or(0);
            if c.touching && (0.0..=600.0).contains(&c.u) && (0.0..=440.0).contains(&c.v) {
                open.entry(id).or_insert((f.frame, 0)).1 += 1;
            } else if let Some((start, n)) = open.remove(&id) {
                episodes.push((id, start, n));
            }
        }
    }
    episodes.extend(open.into_iter().map(|(id, (start, n))| (id, start, n)));
    let held: Vec<_> = episodes.iter().filter(|e| e.2 >= 10).collect();
    let down_near = |&(id, start, n): &(u32, u32, u32)| {
        touches
            .iter()
            .filter(|(p, _)| p == "start" || p == "move")
            .any(|(_, t)| {
                t.frame >= start
                    && t.frame < start + n
                    && truth.iter().find(|f| f.frame == t.frame).is_some_and(|f| {
                        f.contacts
                            .iter()
                            .any(|c| c.finger == Some(id) && (c.u - t.u).hypot(c.v - t.v) <= 20.0)
                    })
            })
    };
    let found = held.iter().filter(|e| down_near(e)).count();
    // No touch stays down on a hovering finger: every start or move lies on
    // a finger that was less than 10 mm up in that frame or the 5 before it
    // (the tracker's coast after a lift).
    let hovering: Vec<&Touch> = touches
        .iter()
        .filter(|(p, _)| p == "start" || p == "move")
        .map(|(_, t)| t)
        .filter(|t| {
            !truth
                .iter()
                .filter(|f| f.frame + 5 >= t.frame && f.frame <= t.frame)
                .any(|f| {
                    f.contacts
                        .iter()
                        .any(|c| c.height_mm < 10.0 && (c.u - t.u).hypot(c.v - t.v) <= 20.0)
                })
        })
        .collect();
    assert!(
        hovering.is_empty(),
        "touches down on a hovering finger: {hovering:?}"
    );
    assert!(
        !held.is_empty() && !starts.is_empty(),
        "{held:?} {starts:?}"
    );
    assert!(
        good * 10 >= starts.len() * 9,
        "{good} of {} starts near a touch: {starts:?}",
        starts.len()
    );
    assert!(
        found + 1 >= held.len(),
        "{found} of {} held touches were down (one miss allowed: the evaluation measures the rate)",
        held.len()
    );
}
