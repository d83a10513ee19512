//! Remote sensors on loopback, real processes and real Zenoh sessions: two
//! sensor nodes (`--publish zenoh:...`) replaying the two-sensor array's
//! recordings and one fusing node (`--source zenoh:...` twice) give the
//! touches one process gives from the same recordings, one of the sensor
//! nodes being the aarch64 build (a Raspberry Pi's) run under qemu-user
//! (`OMNISURF_AARCH64_BIN`, which tests/run-all.sh builds); a sensor node
//! killed mid-touch is `lost`, its touches cancelled, within 200 ms, and
//! `ok` again once restarted; a sensor node and a fusing node that reach
//! each other through a router (eclipse-zenoh's, in Python) go on by
//! themselves when the router is killed and started again; and `omnisurf
//! bench`'s Zenoh latency runs.
#![cfg(feature = "zenoh")]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use omnisurf_calib::calib_file::{CalibrationFile, SensorCalibration, VERSION};
use omnisurf_calib::calibrate::calibrate_lateral;
use omnisurf_runtime::scenarios;
use omnisurf_sim::scenario::{self as sim, crossings};
use omnisurf_sim::SensorArray;
use serde_json::Value;

mod common;
#[path = "../../tests/clients/harness.rs"]
mod harness;
use common::{free_port, ok};
use harness::{python, root};

/// Calibrates each sensor of the two-sensor array from its own session (as
/// `omnisurf eval fusion` does) and records `n` hand-overs as each sees
/// them: (one file per sensor, the wall's file, the recordings).
fn wall(dir: &Path, n: usize) -> (Vec<PathBuf>, PathBuf, Vec<PathBuf>) {
    let array = SensorArray::two();
    let mut sensors = Vec::new();
    let mut files = Vec::new();
    for (k, rig) in array.sensors.iter().enumerate() {
        let name = format!("calibration-{}", rig.name);
        let mut session = scenarios::from_sim(&name, sim::calibration(rig, 5 + k as u64));
        let options = session.calibration_options();
        let unit = session.frames.camera().depth_unit_mm;
        let (calib, plane, report) =
            calibrate_lateral(session.frames.as_mut(), &session.targets, &options).unwrap();
        let sensor = SensorCalibration::from_core(
            k as u8,
            unit,
            &calib,
            plane,
            report.homography_rms_px,
            report.targets_used as u32,
        );
        let path = dir.join(format!("sensor-{k}.toml"));
        CalibrationFile {
            version: VERSION,
            sensor: vec![sensor.clone()],
        }
        .save(&path)
        .unwrap();
        files.push(path);
        sensors.push(sensor);
    }
    let both = dir.join("wall.toml");
    CalibrationFile {
        version: VERSION,
        sensor: sensors,
    }
    .save(&both)
    .unwrap();
    let script = crossings(&array, n, 17);
    let mut recordings = Vec::new();
    for (k, rig) in array.sensors.iter().enumerate() {
        let seen = script.seen_by(rig, k as u8);
        let rec = dir.join(format!("rec-{k}"));
        scenarios::write(&scenarios::from_sim(&seen.name.clone(), seen), &rec).unwrap();
        recordings.push(rec);
    }
    (files, both, recordings)
}

fn omnisurf() -> Command {
    Command::new(env!("CARGO_BIN_EXE_omnisurf"))
}

/// The fusing node, listening on `port`, its JSONL on stdout.
fn fusing_node(wall: &Path, port: u16) -> Child {
    let mut cmd = omnisurf();
    cmd.arg("run");
    for name in ["left", "right"] {
        cmd.arg("--source").arg(format!(
            "zenoh:test/wall/sensor/{name},listen=tcp/127.0.0.1:{port}"
        ));
    }
    cmd.arg("--calib")
        .arg(wall)
        .args(["--sink", "jsonl:-"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// How to get the aarch64 build, said when it is missing.
const AARCH64_HOW: &str = "build it as tests/run-all.sh does (apt-get install qemu-user-static \
gcc-aarch64-linux-gnu libc6-dev-arm64-cross; rustup target add aarch64-unknown-linux-gnu; \
cargo build --profile cross-node --target aarch64-unknown-linux-gnu -p omnisurf --features zenoh) \
and set OMNISURF_AARCH64_BIN to CARGO_TARGET_DIR (target/ by default)/aarch64-unknown-linux-gnu/cross-node/omnisurf";

/// The aarch64 build of the program (`OMNISURF_AARCH64_BIN`), run under
/// qemu-user as on a Raspberry Pi, so the small computer's build is run,
/// not only compiled. Missing, it fails the test saying how to build it: a
/// skipped test would hide that the aarch64 node was never run.
fn aarch64_omnisurf() -> Command {
    let Some(bin) = std::env::var_os("OMNISURF_AARCH64_BIN") else {
        panic!(
            "OMNISURF_AARCH64_BIN is not set: one sensor node is the aarch64 build; {AARCH64_HOW}"
        );
    };
    // Relative to the workspace, as the test runs in host/.
    let bin = root().join(bin);
    let mut head = [0; 20];
    std::fs::File::open(&bin)
        .and_then(|mut f| f.read_exact(&mut head))
        .unwrap_or_else(|e| panic!("OMNISURF_AARCH64_BIN {}: {e}; {AARCH64_HOW}", bin.display()));
    // ELF, e_machine 183 (EM_AARCH64): not the host's build by mistake.
    assert!(
        head.starts_with(b"\x7fELF") && head[18..20] == [183, 0],
        "OMNISURF_AARCH64_BIN {} is not an aarch64 program; {AARCH64_HOW}",
        bin.display()
    );
    if let Err(e) = Command::new("qemu-aarch64-static")
        .arg("--version")
        .output()
    {
        panic!("qemu-aarch64-static: {e}; {AARCH64_HOW}");
    }
    let mut cmd = Command::new("qemu-aarch64-static");
    cmd.arg("-L").arg("/usr/aarch64-linux-gnu").arg(bin);
    cmd
}

/// A sensor node (`program`) replaying `rec` at its own pace, publishing
/// to `port`.
fn sensor_node(mut program: Command, rec: &Path, calib: &Path, name: &str, port: u16) -> Child {
    program
        .arg("run")
        .arg("--source")
        .arg(format!("replay:{}", rec.display()))
        .arg("--calib")
        .arg(calib)
        .arg("--realtime")
        .arg("--publish")
        .arg(format!(
            "zenoh:test/wall/sensor/{name},connect=tcp/127.0.0.1:{port},wait=10000"
        ))
        .args(["--sink", "jsonl:/dev/null"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn touches(jsonl: &str) -> Vec<Value> {
    jsonl
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter(|v| v["kind"] == "touch")
        .collect()
}

fn count(events: &[Value], phase: &str) -> usize {
    events.iter().filter(|e| e["phase"] == phase).count()
}

#[test]
fn two_sensor_nodes_and_a_fusing_node_give_the_touches_of_one_process() {
    // First, so a missing aarch64 build fails at once.
    let aarch64 = aarch64_omnisurf();
    let dir = tempfile::tempdir().unwrap();
    let (files, both, recs) = wall(dir.path(), 3);
    let one = dir.path().join("one.jsonl");
    ok(&[
        "run",
        "--source",
        &format!("replay:{}", recs[0].display()),
        "--source",
        &format!("replay:{}", recs[1].display()),
        "--calib",
        both.to_str().unwrap(),
        "--sink",
        &format!("jsonl:{}", one.display()),
    ]);
    let one = touches(&std::fs::read_to_string(&one).unwrap());
    assert!(count(&one, "start") >= 3, "{one:?}");

    let port = free_port();
    let fusing = fusing_node(&both, port);
    let started = Instant::now();
    let left = sensor_node(aarch64, &recs[0], &files[0], "left", port);
    let right = sensor_node(omnisurf(), &recs[1], &files[1], "right", port);
    // Each node waited for on its own thread, so each one's end is its own.
    let waits = [("aarch64 (qemu-user)", left), ("x86-64", right)].map(|(what, node)| {
        std::thread::spawn(move || {
            let out = node.wait_with_output().unwrap();
            (what, started.elapsed(), out)
        })
    });
    let ends: Vec<_> = waits
        .into_iter()
        .map(|wait| {
            let (what, took, out) = wait.join().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(out.status.success(), "{what} sensor node: {err}");
            assert!(err.contains(" (0 dropped)"), "{what} sensor node: {err}");
            eprintln!("{what} sensor node ended after {took:?}");
            took
        })
        .collect();
    // The emulated node kept the recording's pace: it ended about when the
    // native one did (a replay behind its pace waits, it does not drop).
    assert!(
        ends[0] <= ends[1] + Duration::from_secs(2),
        "the aarch64 node fell behind: {ends:?}"
    );
    let out = fusing.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "fusing node: {stderr}");
    let remote = touches(&String::from_utf8_lossy(&out.stdout));
    assert!(
        stderr.contains("0 malformed, 0 of another version, 0 from an unknown sensor, 0 stale"),
        "{stderr}"
    );

    for phase in ["start", "end", "cancel"] {
        assert_eq!(count(&remote, phase), count(&one, phase), "{phase} events");
    }
    // Every touch once (no duplicates), on the same frames, within 0.5 mm.
    assert_eq!(remote.len(), one.len(), "touch events");
    for (r, o) in remote.iter().zip(&one) {
        for field in ["id", "phase", "frame", "sensor"] {
            assert_eq!(r[field], o[field], "{field}: {r} vs {o}");
        }
        for field in ["x_mm", "y_mm"] {
            let d = (r[field].as_f64().unwrap() - o[field].as_f64().unwrap()).abs();
            assert!(d <= 0.5, "{field} {d} mm apart: {r} vs {o}");
        }
    }
}

#[test]
fn a_sensor_node_killed_mid_touch_is_lost_within_200_ms_and_back_when_restarted() {
    let dir = tempfile::tempdir().unwrap();
    let (files, both, recs) = wall(dir.path(), 3);
    let port = free_port();
    let mut fusing = fusing_node(&both, port);
    let (tx, lines) = mpsc::channel();
    let stdout = fusing.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            let v: Value = serde_json::from_str(&line).unwrap();
            if tx.send((Instant::now(), v)).is_err() {
                break;
            }
        }
    });
    let mut nodes = vec![
        sensor_node(omnisurf(), &recs[0], &files[0], "left", port),
        sensor_node(omnisurf(), &recs[1], &files[1], "right", port),
    ];
    // The first touch's sensor node is killed while the touch is down.
    let deadline = Instant::now() + Duration::from_secs(60);
    let (id, sensor) = loop {
        let (_, v) = lines.recv_timeout(deadline - Instant::now()).unwrap();
        if v["kind"] == "touch" && v["phase"] == "start" {
            break (v["id"].clone(), v["sensor"].as_u64().unwrap() as usize);
        }
    };
    let killed = Instant::now();
    nodes[sensor].kill().unwrap();
    let (mut cancelled, mut lost) = (None, None);
    while cancelled.is_none() || lost.is_none() {
        let (at, v) = lines.recv_timeout(Duration::from_secs(5)).unwrap();
        if v["kind"] == "touch" && v["id"] == id && v["phase"] != "move" {
            assert_eq!(v["phase"], "cancel", "the touch ended otherwise: {v}");
            cancelled.get_or_insert(at);
        }
        if v["kind"] == "status" && v["sensor"] == sensor as u64 && v["health"] == "lost" {
            lost.get_or_insert(at);
        }
    }
    for (what, at) in [("cancel", cancelled), ("lost", lost)] {
        let after = at.unwrap().duration_since(killed);
        assert!(
            after <= Duration::from_millis(200),
            "{what} {after:?} after the kill"
        );
    }
    // Restarted, the node's first message brings its sensor back.
    let name = ["left", "right"][sensor];
    nodes.push(sensor_node(
        omnisurf(),
        &recs[sensor],
        &files[sensor],
        name,
        port,
    ));
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let (_, v) = lines.recv_timeout(deadline - Instant::now()).unwrap();
        if v["kind"] == "status" && v["sensor"] == sensor as u64 && v["health"] == "ok" {
            break;
        }
    }
    for mut node in nodes {
        let _ = node.kill();
        let _ = node.wait();
    }
    let _ = fusing.kill();
    let _ = fusing.wait();
}

/// eclipse-zenoh's router (tests/clients/zenoh_router.py, the venv of
/// tests/clients/setup.sh) on `port`, killed when dropped; what it prints of
/// the samples below `key` comes on `samples`.
struct Router {
    child: Child,
    samples: mpsc::Receiver<Value>,
}

impl Router {
    fn start(port: u16, key: &str) -> Self {
        let clients = root().join("tests/clients");
        let mut child = Command::new(python())
            .arg(clients.join("zenoh_router.py"))
            .arg(port.to_string())
            .arg(key)
            .current_dir(&clients)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        out.read_line(&mut line).unwrap();
        assert!(line.starts_with("READY"), "the router said {line:?}");
        let (tx, samples) = mpsc::channel();
        std::thread::spawn(move || {
            for line in out.lines() {
                let Ok(line) = line else { break };
                if tx.send(serde_json::from_str(&line).unwrap()).is_err() {
                    break;
                }
            }
        });
        Self { child, samples }
    }
}

impl Drop for Router {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A node's process, killed if the test ends (or fails) before it does.
struct Node(Option<Child>);

impl Node {
    fn spawn(cmd: &mut Command) -> Self {
        Self(Some(cmd.spawn().unwrap()))
    }

    /// Waits for it to end by itself.
    fn output(mut self) -> std::process::Output {
        self.0.take().unwrap().wait_with_output().unwrap()
    }
}

impl Drop for Node {
    fn drop(&mut self) {
        if let Some(child) = self.0.as_mut() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

#[test]
fn nodes_go_on_by_themselves_when_their_router_is_killed_and_started_again() {
    let dir = tempfile::tempdir().unwrap();
    let (files, _, recs) = wall(dir.path(), 3);
    let port = free_port();
    let router = Router::start(port, "test/router/fused");
    // Both nodes are clients of the router: everything between them goes
    // through it.
    let via = format!("connect=tcp/127.0.0.1:{port},mode=client");
    let mut fusing = Node::spawn(
        omnisurf()
            .arg("run")
            .arg("--source")
            .arg(format!("zenoh:test/router/sensor/left,{via}"))
            .arg("--calib")
            .arg(&files[0])
            .args(["--sink", "jsonl:-", "--sink"])
            .arg(format!("zenoh:test/router/fused,{via}"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
    );
    let (tx, lines) = mpsc::channel();
    let stdout = fusing.0.as_mut().unwrap().stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            let v: Value = serde_json::from_str(&line).unwrap();
            if tx.send((Instant::now(), v)).is_err() {
                break;
            }
        }
    });
    let sensor = Node::spawn(
        omnisurf()
            .arg("run")
            .arg("--source")
            .arg(format!("replay:{}", recs[0].display()))
            .arg("--calib")
            .arg(&files[0])
            .arg("--realtime")
            .arg("--publish")
            .arg(format!("zenoh:test/router/sensor/left,{via},wait=10000"))
            .args(["--sink", "jsonl:/dev/null"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    );
    // The next line `want`s, said after `after`, before `until`.
    let t0 = Instant::now();
    let next = |what: &str, after: Instant, until: Instant, want: &dyn Fn(&Value) -> bool| loop {
        let left = until.saturating_duration_since(Instant::now());
        match lines.recv_timeout(left) {
            Ok((at, v)) => {
                if at >= after && want(&v) {
                    return at;
                }
            }
            Err(e) => panic!("no {what}: {e}"),
        }
    };
    let start = |v: &Value| v["kind"] == "touch" && v["phase"] == "start";
    let health = |h: &'static str| move |v: &Value| v["kind"] == "status" && v["health"] == h;
    next("first touch", t0, t0 + Duration::from_secs(60), &start);

    // The router dies: the fusing node loses the sensor.
    let killed = Instant::now();
    drop(router);
    let lost = next(
        "lost",
        killed,
        killed + Duration::from_secs(5),
        &health("lost"),
    );
    std::thread::sleep(Duration::from_millis(500));
    let router = Router::start(port, "test/router/fused");
    let restarted = Instant::now();
    // Neither node restarted: the sensor is back and new touches flow.
    let until = restarted + Duration::from_secs(30);
    let back = next("ok again", restarted, until, &health("ok"));
    next("a touch after", back, until, &start);
    eprintln!(
        "lost {:?} after the kill; the router restarted {:?} after it, ok again {:?} after that",
        lost - killed,
        restarted - killed,
        back - restarted
    );
    // The fusing node's Zenoh status, as the new router sees it: its link
    // is up again and counted the router's going.
    loop {
        let v = router
            .samples
            .recv_timeout(Duration::from_secs(30))
            .expect("the fusing node's status through the new router");
        let p = &v["payload"];
        if p["kind"] == "status" && p["link_up"] == true {
            assert!(p["link_failures"].as_u64().unwrap() >= 1, "{p}");
            break;
        }
    }

    let out = sensor.output();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "sensor node: {err}");
    // Its link counted the router's going and is up again.
    let publish = err
        .lines()
        .find(|l| l.starts_with("publish:"))
        .unwrap_or_else(|| panic!("no publish summary in {err}"));
    let failures: u64 = publish
        .split(", ")
        .find_map(|p| p.strip_suffix(" failures"))
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no failures in {publish}"));
    assert!(publish.contains("link up true"), "{publish}");
    assert!(failures >= 1, "the loss is counted: {publish}");
    let out = fusing.output();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "fusing node: {err}");
    let lost: u64 = err
        .split(", ")
        .find_map(|p| p.split_once(" sensors lost"))
        .and_then(|(n, _)| n.parse().ok())
        .unwrap_or_else(|| panic!("no sensors lost in {err}"));
    assert!(lost >= 1, "{err}");
}

/// The numbers after `label` in `line`, in order (`median 391 µs, p99 ...`).
fn numbers_after(line: &str, label: &str) -> Vec<f64> {
    let (_, rest) = line
        .split_once(label)
        .unwrap_or_else(|| panic!("no `{label}` in {line}"));
    rest.split_whitespace()
        .filter_map(|w| w.trim_matches(['(', ')', ',', ';']).parse().ok())
        .collect()
}

/// `omnisurf bench` runs its Zenoh latency (a subscriber process of its
/// own) and prints figures that hang together; no time is asserted.
#[test]
fn the_bench_measures_zenoh_to_a_subscriber_process() {
    let out = ok(&["bench", "--method", "lateral", "--batches", "1"]);
    let touches = out
        .lines()
        .find(|l| l.contains("received by a subscriber process over Zenoh"))
        .unwrap_or_else(|| panic!("no Zenoh latency in {out}"));
    let t = numbers_after(touches, "at 30 fps: ");
    let [median, p99, max, events] = t[..] else {
        panic!("{touches}")
    };
    assert!(0.0 < median && median <= p99 && p99 <= max, "{touches}");
    assert!(events >= 300.0, "three fingers over 120 frames: {touches}");
    let detections = out
        .lines()
        .find(|l| l.starts_with("to its detection message received"))
        .unwrap_or_else(|| panic!("no detection message figures in {out}"));
    let bytes = numbers_after(detections, "; ")[0];
    let per_frame = numbers_after(detections, "bytes per frame")[1];
    // 27 bytes, the name `bench` and 21 bytes per detection: three fingers
    // down, and a lifted one now and then as they leave.
    assert!((3.0..3.5).contains(&per_frame), "{detections}");
    assert!(
        (bytes - (27.0 + 5.0 + 21.0 * per_frame)).abs() < 0.6,
        "bytes per frame follow the detections: {detections}"
    );
}

/// `--zenoh-config FILE` goes to every Zenoh session of the run: a file
/// Zenoh's loader refuses is an error at start (exit code 2) naming the
/// file and the field; the TLS example of docs/zenoh.md loads, and its
/// `tls/` endpoint is refused at start as well, saying why (this build
/// carries Zenoh's TCP transport only).
#[test]
fn a_zenoh_config_file_is_taken_at_start_and_what_zenoh_refuses_is_said() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.json5");
    std::fs::write(
        &bad,
        r#"{ mode: "peer", listen: { endpoint: ["tcp/127.0.0.1:0"] } }"#,
    )
    .unwrap();
    let doc = std::fs::read_to_string(root().join("docs/zenoh.md")).unwrap();
    let fusing = dir.path().join("fusing.json5");
    let example = doc.split("```json5\n").nth(1).unwrap();
    std::fs::write(&fusing, example.split("```").next().unwrap()).unwrap();
    for (file, said) in [
        (&bad, "unknown field `endpoint`"),
        (&fusing, "not supported for tls"),
    ] {
        let out = omnisurf()
            .args([
                "run",
                "--source",
                "zenoh:test/config/sensor/left",
                "--calib",
            ])
            .arg(root().join("host/tests/data/wall.toml"))
            .arg("--zenoh-config")
            .arg(file)
            .args(["--sink", "jsonl:/dev/null"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(said), "{err}");
        if file == &bad {
            assert!(err.contains("bad.json5"), "{err}");
        }
    }
}
