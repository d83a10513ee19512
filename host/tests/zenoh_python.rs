//! The `zenoh:` sink against the real Python client (`eclipse-zenoh`,
//! installed by tests/clients/setup.sh): a Python peer listens on a free
//! loopback port, `omnisurf run` replays a simulated recording with
//! `--sink zenoh:...,connect=...` and `--sink jsonl:FILE`, and every touch
//! event must arrive in order, equal to the JSONL stream of the same run.
#![cfg(feature = "zenoh")]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;
use std::process::Command;

use serde_json::Value;

mod common;
#[path = "../../tests/clients/harness.rs"]
mod harness;
use common::{calibrate, free_port, multi2, read_jsonl, run_replay};
use harness::{root, Client};

/// An object without its `seq` (the Zenoh stream numbers its own records).
fn without_seq(v: &Value) -> Value {
    let mut v = v.clone();
    v.as_object_mut().unwrap().remove("seq");
    v
}

/// Replays `rec` with `calib` to `sink` and to `dir/events.jsonl` while
/// `client` listens: what the client received, once its liveliness token
/// has gone with the run, and the JSONL stream's records.
fn run_to(
    client: Client,
    rec: &Path,
    calib: &Path,
    sink: String,
    dir: &Path,
) -> (Value, Vec<Value>) {
    let jsonl = dir.join("events.jsonl");
    run_replay(rec, calib, &[sink, format!("jsonl:{}", jsonl.display())]);
    let (got, ok) = client.finish();
    assert!(ok, "the client failed");
    assert_eq!(got["timed_out"], false, "the liveliness token never went");
    (got, read_jsonl(&jsonl))
}

#[test]
fn python_zenoh_receives_every_touch_in_order_equal_to_the_jsonl_stream() {
    let dir = tempfile::tempdir().unwrap();
    let calib = calibrate(dir.path());
    let rec = multi2(dir.path(), "multi2");

    let key = format!("omnisurf/test{}", std::process::id());
    let port = free_port();
    let client = Client::start("zenoh_sub.py", &[&key, &port.to_string(), "120"]);
    let (got, lines) = run_to(
        client,
        &rec,
        &calib,
        format!("zenoh:{key},connect=tcp/127.0.0.1:{port},wait=10000"),
        dir.path(),
    );
    let expected: Vec<Value> = lines
        .iter()
        .filter(|l| l["kind"] == "touch")
        .map(without_seq)
        .collect();
    assert!(expected.len() > 50, "the recording has touches");

    let samples = got["samples"].as_array().unwrap();
    let touches: Vec<Value> = samples
        .iter()
        .filter(|s| s["key"] == format!("{key}/touches"))
        .map(|s| without_seq(&s["payload"]))
        .collect();
    assert_eq!(touches.len(), expected.len(), "touch events received");
    for (i, (g, e)) in touches.iter().zip(&expected).enumerate() {
        assert_eq!(g, e, "touch event {i}");
    }
    // One counter over the Zenoh stream: no gaps, in order.
    let seqs: Vec<u64> = samples
        .iter()
        .map(|s| s["payload"]["seq"].as_u64().unwrap())
        .collect();
    assert!(
        seqs.windows(2).all(|w| w[1] == w[0] + 1),
        "sequence numbers count records in order: {seqs:?}"
    );
    for s in samples {
        assert_eq!(s["encoding"], "application/json");
    }
    // Status at 10 Hz of frame time (a 30 fps recording: every third frame).
    let status: Vec<&Value> = samples
        .iter()
        .filter(|s| s["key"] == format!("{key}/status"))
        .map(|s| &s["payload"])
        .collect();
    let frames = lines.last().unwrap()["frame"].as_u64().unwrap();
    let expected_status = frames / 3;
    assert!(
        (status.len() as u64).abs_diff(expected_status) <= 2,
        "{} status records over {frames} frames",
        status.len()
    );
    // A status is made when it is queued: those queued while the session
    // was still opening say the link is not up yet; once up, it stays up.
    let up: Vec<bool> = status.iter().map(|s| s["link_up"] == true).collect();
    let first_up = up.iter().position(|&u| u).expect("the link came up");
    assert!(up[first_up..].iter().all(|&u| u), "link_up: {up:?}");
    for s in &status {
        assert_eq!(s["kind"], "status");
        assert_eq!(s["link_failures"], 0);
        assert_eq!(s["sink_dropped"], 0);
    }
    // The token came, then went with the node.
    let kinds: Vec<&str> = got["alive"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["kind"].as_str().unwrap())
        .collect();
    assert_eq!(kinds, ["SampleKind.PUT", "SampleKind.DELETE"]);
}

#[test]
fn a_router_that_is_not_there_is_not_fatal() {
    let dir = tempfile::tempdir().unwrap();
    let calib = calibrate(dir.path());
    let rec = multi2(dir.path(), "multi2");
    let jsonl = dir.path().join("events.jsonl");
    // A client whose router is not there cannot open its session; it tries
    // again with backoff while the run goes on.
    let key = format!("omnisurf/absent{}", std::process::id());
    let out = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args([
            "run",
            "--source",
            &format!("replay:{}", rec.display()),
            "--calib",
            calib.to_str().unwrap(),
            "--sink",
            &format!(
                "zenoh:{key},connect=tcp/127.0.0.1:{},mode=client",
                free_port()
            ),
            "--sink",
            &format!("jsonl:{}", jsonl.display()),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let touches = std::fs::read_to_string(&jsonl)
        .unwrap()
        .lines()
        .filter(|l| l.contains(r#""kind":"touch""#))
        .count();
    assert!(touches > 50, "the JSONL sink went on: {touches} touches");
    let stats = err
        .lines()
        .find(|l| l.starts_with(&format!("sink zenoh:{key}:")))
        .unwrap_or_else(|| panic!("no stats of the zenoh sink in {err}"));
    assert!(stats.contains("sent: 0,"), "{stats}");
    assert!(stats.contains("link_up: false"), "{stats}");
    assert!(
        !stats.contains("dropped_link: 0,"),
        "losses are counted: {stats}"
    );
}

/// `--sink ros2:` through the program: a ROS 2 client that is not ours
/// (zenoh-ros2-sdk subscribing by rmw_zenoh's keys, rosbags decoding the
/// CDR) receives one TouchArray per frame with touch events, and the touches
/// in them are the JSONL stream's touch events of the same run, in order.
#[test]
fn a_ros2_client_receives_the_runs_touches_equal_to_the_jsonl_stream() {
    let dir = tempfile::tempdir().unwrap();
    let calib = calibrate(dir.path());
    let rec = multi2(dir.path(), "multi2");
    let ns = format!("/omnisurf_run{}", std::process::id());
    let port = free_port();
    let mark = dir.path().join("graph-read");
    let client = Client::start(
        "ros2_sub.py",
        &[
            ns.as_str(),
            "7",
            &port.to_string(),
            root().join("adapters/zenoh/ros").to_str().unwrap(),
            mark.to_str().unwrap(),
            "120",
        ],
    );
    let (got, lines) = run_to(
        client,
        &rec,
        &calib,
        format!("ros2:{ns},domain=7,connect=tcp/127.0.0.1:{port},wait=15000"),
        dir.path(),
    );
    let expected: Vec<Value> = lines.into_iter().filter(|l| l["kind"] == "touch").collect();
    assert!(expected.len() > 50, "the recording has touches");
    let arrays = got["received"]["touches"].as_array().unwrap();
    let received: Vec<(&Value, &Value)> = arrays
        .iter()
        .flat_map(|a| a["touches"].as_array().unwrap().iter().map(move |t| (a, t)))
        .collect();
    assert_eq!(received.len(), expected.len(), "touches received");
    let phases = ["start", "move", "end", "cancel"];
    for (i, ((array, g), e)) in received.iter().zip(&expected).enumerate() {
        let what = format!("touch event {i} ({e})");
        assert_eq!(array["frame"], e["frame"], "{what}");
        assert_eq!(g["id"], e["id"], "{what}");
        assert_eq!(g["sensor"], e["sensor"], "{what}");
        let phase = g["phase"].as_u64().unwrap() as usize;
        assert_eq!(phases[phase], e["phase"], "{what}");
        for k in ["u", "v", "x_mm", "y_mm", "height_mm"] {
            // JSONL writes two decimals; the message carries the f32.
            let want = e[k].as_f64().unwrap();
            let have = g[k].as_f64().unwrap();
            assert!((have - want).abs() <= 0.005 + 1e-4, "{what}: {k} {have}");
        }
    }
    // After the last array of a frame, its count of touches down.
    let last_of_frame = arrays.last().unwrap();
    let last_event = expected.last().unwrap();
    assert_eq!(last_of_frame["fingers"], last_event["fingers"]);
}
