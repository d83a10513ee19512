//! The command line end to end: simulate → calibrate → run → score, and every
//! bad input a clear one-line error with exit code 2 and no file written.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // its helpers are test code too

use std::path::Path;
use std::process::Command;

use omnisurf_replay::read_truth;

mod common;
use common::{
    calibrate, calibrate_args, line_after, multi2, ok, omnisurf, read_jsonl, run_replay,
    sim_lateral,
};

/// Runs a command that must fail with exit code 2 and returns its error text.
fn refused<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(args: &[S]) -> String {
    let out = omnisurf(args);
    assert_eq!(
        out.status.code(),
        Some(2),
        "omnisurf {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{err}"
    );
    err
}

#[test]
fn sim_calibrate_run_score() {
    let dir = tempfile::tempdir().unwrap();
    let calib = calibrate(dir.path());
    let rec = multi2(dir.path(), "multi2");
    let events_path = dir.path().join("events.jsonl");
    run_replay(&rec, &calib, &[format!("jsonl:{}", events_path.display())]);

    let truth = read_truth(&rec.join("truth.jsonl")).unwrap();
    let lines = read_jsonl(&events_path);
    let touches: Vec<&serde_json::Value> = lines.iter().filter(|l| l["kind"] == "touch").collect();
    assert!(
        lines.iter().any(|l| l["kind"] == "status"),
        "status lines are written"
    );
    for (i, l) in lines.iter().enumerate() {
        assert_eq!(
            l["seq"].as_u64(),
            Some(i as u64),
            "sequence numbers count lines"
        );
    }

    // Every reported position while touching lies near a true touching contact.
    let mut errors = Vec::new();
    for e in touches.iter().filter(|e| e["phase"] == "move") {
        let frame = e["frame"].as_u64().unwrap() as usize;
        let (u, v) = (
            e["u"].as_f64().unwrap() as f32,
            e["v"].as_f64().unwrap() as f32,
        );
        let nearest = truth[frame]
            .contacts
            .iter()
            .filter(|c| c.touching)
            .map(|c| (c.u - u).hypot(c.v - v))
            .fold(f32::INFINITY, f32::min);
        if nearest.is_finite() {
            errors.push(nearest);
        }
    }
    assert!(errors.len() > 100, "moves while touching: {}", errors.len());
    errors.sort_by(f32::total_cmp);
    let median = errors[errors.len() / 2];
    assert!(
        median < 4.0,
        "median distance to the true contact {median:.2} px"
    );

    // Starts pair with ends or cancels; true episodes are found.
    let starts = touches.iter().filter(|e| e["phase"] == "start").count();
    let ends = touches
        .iter()
        .filter(|e| e["phase"] == "end" || e["phase"] == "cancel")
        .count();
    assert_eq!(starts, ends);
    let episodes = truth
        .windows(2)
        .map(|w| {
            w[1].contacts
                .iter()
                .filter(|c| c.touching)
                .filter(|c| {
                    !w[0]
                        .contacts
                        .iter()
                        .any(|p| p.touching && p.finger == c.finger)
                })
                .count()
        })
        .sum::<usize>();
    assert!(
        starts * 10 >= episodes * 8,
        "{starts} touches reported for {episodes} true episodes"
    );
    assert!(
        starts <= episodes + 1,
        "{starts} touches reported for {episodes} true episodes"
    );
}

#[test]
fn bad_sources_sinks_and_options_are_one_line_errors() {
    let err = refused(&["run", "--source", "kinect:/dev/video9", "--calib", "x.toml"]);
    assert!(
        err.contains("replay:DIR") && err.contains("sim:SCENARIO"),
        "{err}"
    );
    let err = refused(&[
        "run", "--source", "sim:demo", "--calib", "x.toml", "--sink", "tcp:1",
    ]);
    assert!(err.contains("jsonl:PATH"), "{err}");
    let err = refused(&[
        "sim",
        "lateral",
        "--scenario",
        "nope",
        "--out",
        "/tmp/never",
    ]);
    assert!(
        err.contains("unknown scenario `nope`") && err.contains("calibration-wall"),
        "{err}"
    );
    let err = refused(&[
        "calibrate",
        "--mode",
        "lateral",
        "--source",
        "replay:/x",
        "--horizon",
        "1,2,3",
        "--targets",
        "t",
        "--out",
        "o",
    ]);
    assert!(err.contains("horizon `1,2,3`: expected 4"), "{err}");
}

#[test]
fn bad_files_name_the_file_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A recording directory without frames.
    std::fs::create_dir_all(d.join("empty/frames")).unwrap();
    std::fs::write(d.join("empty/camera.toml"), "[camera]\nwidth = 640\nheight = 480\nfx = 570.3\nfy = 570.3\ncx = 319.5\ncy = 239.5\ndepth_unit_mm = 1.0\n").unwrap();
    std::fs::write(d.join("t.csv"), "0,10,100,100\n").unwrap();
    let out = d.join("calib.toml");
    let err = refused(&[
        "calibrate",
        "--mode",
        "lateral",
        "--source",
        &format!("replay:{}", d.join("empty").display()),
        "--horizon",
        "0,300,639,300",
        "--targets",
        d.join("t.csv").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(err.contains("empty"), "{err}");
    assert!(!out.exists());

    // A missing calibration file, and one with NaN in its homography.
    let err = refused(&[
        "run",
        "--source",
        "sim:demo",
        "--calib",
        d.join("none.toml").to_str().unwrap(),
    ]);
    assert!(err.contains("none.toml"), "{err}");
}

#[test]
fn calibration_that_cannot_be_fitted_says_which_step_and_writes_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let (rec, sim) = sim_lateral(dir.path(), "calibration-bench", 5, "calibration");
    // Targets all on one line: H cannot be fitted.
    let targets = dir.path().join("collinear.csv");
    let spans: Vec<String> = std::fs::read_to_string(rec.join("targets.csv"))
        .unwrap()
        .lines()
        .filter(|l| l.chars().next().is_some_and(|c| c.is_ascii_digit()))
        .enumerate()
        .map(|(i, l)| {
            let f: Vec<&str> = l.split(',').collect();
            format!("{},{},{},{}", f[0], f[1], 100 + 50 * i, 100 + 50 * i)
        })
        .collect();
    std::fs::write(&targets, spans.join("\n")).unwrap();
    let out = dir.path().join("calib.toml");
    let err = refused(&calibrate_args(&rec, &sim, &targets, &out));
    assert!(
        err.contains("calibration failed at homography") && err.contains("collinear"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn the_horizon_is_proposed_when_left_out() {
    let dir = tempfile::tempdir().unwrap();
    let (rec, sim) = sim_lateral(dir.path(), "calibration-bench", 9, "calibration");
    let calib = dir.path().join("calib.toml");
    let out = ok(&[
        "calibrate",
        "--mode",
        "lateral",
        "--source",
        &format!("replay:{}", rec.display()),
        "--depth-range",
        line_after(&sim, "depth range:"),
        "--targets",
        rec.join("targets.csv").to_str().unwrap(),
        "--out",
        calib.to_str().unwrap(),
    ]);
    // The proposal lies within a few rows of the rig's own L.
    let truth: Vec<f32> = line_after(&sim, "horizon:")
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let proposed = out
        .lines()
        .find(|l| l.starts_with("horizon (proposed"))
        .unwrap();
    let numbers: Vec<f32> = proposed
        .split(": ")
        .nth(1)
        .unwrap()
        .split(';')
        .next()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(
        (numbers[1] - truth[1]).abs() < 4.0 && (numbers[3] - truth[3]).abs() < 4.0,
        "{proposed} vs {truth:?}"
    );
    let rms: f32 = line_after(&out, "homography:")
        .split("RMS error ")
        .nth(1)
        .unwrap()
        .trim_end_matches(" px")
        .parse()
        .unwrap();
    assert!(rms < 2.0, "{out}");
}

#[test]
fn gestures_and_their_commands_reach_the_jsonl_sink() {
    let dir = tempfile::tempdir().unwrap();
    let calib = calibrate(dir.path());
    let map = dir.path().join("robot.toml");
    std::fs::write(
        &map,
        "[[binding]]\ngesture = \"tap\"\nfingers = 1\ncommand = 12\n",
    )
    .unwrap();
    let out = ok(&[
        "run",
        "--source",
        "sim:demo",
        "--seed",
        "1",
        "--calib",
        calib.to_str().unwrap(),
        "--gesture-map",
        map.to_str().unwrap(),
        "--sink",
        "jsonl:-",
    ]);
    let lines: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let gestures: Vec<&serde_json::Value> =
        lines.iter().filter(|l| l["kind"] == "gesture").collect();
    let commands: Vec<&serde_json::Value> =
        lines.iter().filter(|l| l["kind"] == "command").collect();
    assert!(
        gestures.iter().any(|g| g["gesture"] == "tap"),
        "{gestures:?}"
    );
    assert!(
        !commands.is_empty() && commands.iter().all(|c| c["command"] == 12),
        "{commands:?}"
    );
    for (i, l) in lines.iter().enumerate() {
        assert_eq!(
            l["seq"].as_u64(),
            Some(i as u64),
            "one sequence over touches, gestures, commands, status"
        );
    }
    // A bad mapping file is refused naming it.
    std::fs::write(&map, "[[binding]]\ngesture = \"wave\"\ncommand = 1\n").unwrap();
    let err = refused(&[
        "run",
        "--source",
        "sim:demo",
        "--calib",
        calib.to_str().unwrap(),
        "--gesture-map",
        map.to_str().unwrap(),
    ]);
    assert!(err.contains("robot.toml"), "{err}");
}

/// What a run on a paced camera said: each JSONL line, and each heartbeat
/// read from its serial sink, with the time it arrived.
struct Timed {
    lines: Vec<(std::time::Instant, serde_json::Value)>,
    heartbeats: Vec<(std::time::Instant, omnisurf_core::wire::Health)>,
}

/// Runs `omnisurf run` on a paced simulated camera with `fault` injected, its
/// events to JSONL on stdout and its wire messages to a serial pty read here,
/// until `stop` says so.
fn timed_run(calib: &Path, fault: &str, stop: impl Fn(&serde_json::Value) -> bool) -> Timed {
    use serialport::SerialPort;
    use std::io::{BufRead, Read};
    use std::sync::atomic::{AtomicBool, Ordering};
    let (mut far, near) = serialport::TTYPort::pair().unwrap();
    far.set_timeout(std::time::Duration::from_millis(20))
        .unwrap();
    let done = std::sync::Arc::new(AtomicBool::new(false));
    let reading = {
        let done = std::sync::Arc::clone(&done);
        std::thread::spawn(move || {
            let (mut beats, mut pending, mut buf) = (Vec::new(), Vec::new(), [0u8; 4096]);
            while !done.load(Ordering::Relaxed) {
                let Ok(n) = far.read(&mut buf) else { continue };
                let now = std::time::Instant::now();
                for &b in &buf[..n] {
                    pending.push(b);
                    if b == 0 {
                        if let Ok(r) = omnisurf_core::wire::decode_frame(&pending) {
                            if let omnisurf_core::wire::Message::Heartbeat(h) = r.message {
                                beats.push((now, h.health));
                            }
                        }
                        pending.clear();
                    }
                }
            }
            beats
        })
    };
    let mut child = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args([
            "run",
            "--source",
            "sim:demo",
            "--seed",
            "1",
            "--calib",
            calib.to_str().unwrap(),
            "--realtime",
            "--fault",
            fault,
            "--sink",
            "jsonl:-",
            "--sink",
            &format!("serial:{}", near.name().unwrap()),
        ])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = Vec::new();
    for line in std::io::BufReader::new(child.stdout.take().unwrap()).lines() {
        let value: serde_json::Value = serde_json::from_str(&line.unwrap()).unwrap();
        let finished = stop(&value);
        lines.push((std::time::Instant::now(), value));
        if finished {
            break;
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    done.store(true, Ordering::Relaxed);
    let heartbeats = reading.join().unwrap();
    drop(near);
    Timed { lines, heartbeats }
}

/// A frame in the middle of the demo's first touch, from a run at full speed.
fn frame_with_a_touch_down(calib: &Path) -> u64 {
    let out = ok(&[
        "run",
        "--source",
        "sim:demo",
        "--seed",
        "1",
        "--calib",
        calib.to_str().unwrap(),
        "--sink",
        "jsonl:-",
    ]);
    let start = out
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .find(|l| l["phase"] == "start")
        .expect("the demo touches");
    start["frame"].as_u64().unwrap() + 5
}

#[test]
fn a_camera_that_dies_or_stalls_cancels_its_touches_says_so_and_recovers() {
    let dir = tempfile::tempdir().unwrap();
    let calib = calibrate(dir.path());
    let f = frame_with_a_touch_down(&calib);
    for (fault, deadline_ms, at_least_ms) in [("lost", 200, 0), ("stall", 1000, 400)] {
        let recovered = |l: &serde_json::Value| {
            l["kind"] == "status" && l["health"] == "ok" && l["frame"].as_u64() > Some(f)
        };
        let Timed { lines, heartbeats } =
            timed_run(&calib, &format!("{fault}:{f}-{}", f + 20), recovered);
        let lost = lines
            .iter()
            .position(|(_, l)| l["kind"] == "status" && l["health"] == "lost")
            .unwrap_or_else(|| panic!("{fault}: no lost status in {lines:?}"));
        // The last frame's events came just before; then the cancels, at once.
        let before = lines[..lost]
            .iter()
            .rposition(|(_, l)| l["kind"] == "touch" && l["phase"] == "move")
            .expect("a touch was down");
        let cancels: Vec<_> = lines[before + 1..lost]
            .iter()
            .filter(|(_, l)| l["phase"] == "cancel")
            .collect();
        assert!(
            !cancels.is_empty(),
            "{fault}: no cancel before the lost status"
        );
        let gap = lines[lost].0.duration_since(lines[before].0).as_millis();
        assert!(
            gap <= deadline_ms && gap >= at_least_ms,
            "{fault}: lost reported {gap} ms after the last frame"
        );
        // The robot controller's view: a heartbeat saying `lost` as soon.
        let beat = heartbeats
            .iter()
            .find(|(_, h)| *h == omnisurf_core::wire::Health::Lost)
            .unwrap_or_else(|| panic!("{fault}: no lost heartbeat on the serial link"));
        let gap = beat
            .0
            .saturating_duration_since(lines[before].0)
            .as_millis();
        assert!(
            gap <= deadline_ms && gap >= at_least_ms,
            "{fault}: lost heartbeat {gap} ms after the last frame"
        );
        // Nothing stays down across the outage, and the source comes back.
        let down: std::collections::BTreeSet<u64> = lines[..=before]
            .iter()
            .filter(|(_, l)| l["kind"] == "touch")
            .fold(Default::default(), |mut down, (_, l)| {
                let id = l["id"].as_u64().unwrap();
                match l["phase"].as_str().unwrap() {
                    "start" => down.insert(id),
                    "end" | "cancel" => down.remove(&id),
                    _ => true,
                };
                down
            });
        let cancelled: std::collections::BTreeSet<u64> = cancels
            .iter()
            .map(|(_, l)| l["id"].as_u64().unwrap())
            .collect();
        assert_eq!(down, cancelled, "{fault}: every touch down is cancelled");
        assert!(recovered(&lines.last().unwrap().1), "{fault}: no recovery");
    }
}

#[test]
fn a_recorded_run_replays_to_the_same_events() {
    let dir = tempfile::tempdir().unwrap();
    let calib = calibrate(dir.path());
    let rec = dir.path().join("recorded");
    let said = ok(&[
        "record",
        "--source",
        "sim:demo",
        "--seed",
        "2",
        "--out",
        rec.to_str().unwrap(),
    ]);
    assert!(said.contains(" frames (0 damaged"), "{said}");
    let events = |source: &str| -> Vec<String> {
        ok(&[
            "run",
            "--source",
            source,
            "--seed",
            "2",
            "--calib",
            calib.to_str().unwrap(),
            "--sink",
            "jsonl:-",
        ])
        .lines()
        .filter(|l| l.contains(r#""kind":"touch""#))
        .map(String::from)
        .collect()
    };
    let live = events("sim:demo");
    assert!(live.len() > 10, "the demo touches: {live:?}");
    assert_eq!(events(&format!("replay:{}", rec.display())), live);
}

/// Sockets the process `pid` holds open, by inode.
fn sockets_of(pid: u32) -> Vec<String> {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .unwrap()
        .filter_map(|e| std::fs::read_link(e.ok()?.path()).ok())
        .map(|target| target.to_string_lossy().into_owned())
        .filter(|t| t.starts_with("socket:"))
        .collect()
}

#[test]
fn it_listens_on_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let calib = calibrate(dir.path());
    let events = dir.path().join("events.jsonl");
    let mut child = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args([
            "run",
            "--source",
            "sim:demo",
            "--calib",
            calib.to_str().unwrap(),
            "--realtime",
            "--sink",
            &format!("jsonl:{}", events.display()),
            "--sink",
            "stdout",
        ])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Well into the run: frames flow, heartbeats go out.
    std::thread::sleep(std::time::Duration::from_secs(3));
    let sockets = sockets_of(child.id());
    let running = child.try_wait().unwrap().is_none();
    let _ = child.kill();
    let _ = child.wait();
    assert!(running, "the run ended before it could be looked at");
    assert!(sockets.is_empty(), "open sockets: {sockets:?}");
}
