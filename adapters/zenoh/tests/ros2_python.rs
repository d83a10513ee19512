//! The `ros2:` sink against a ROS 2 client that is not ours:
//! tests/clients/ros2_sub.py, zenoh-ros2-sdk (rmw_zenoh's conventions, its
//! own RIHS01 hashes from the .msg files) with rosbags' CDR decoder,
//! installed by tests/clients/setup.sh. A scripted run of touches, gestures
//! and heartbeats goes through the sink; every field the client decoded
//! must equal what was sent, every sample must carry rmw_zenoh's
//! attachment, and the node and its publishers must be in the ROS graph.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "../../../tests/clients/harness.rs"]
mod harness;

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::wire::{Gesture, Health, Heartbeat};
use omnisurf_sinks::{scripted_run, Output};
use omnisurf_zenoh::ros2::{topics, Ros2Topic, TopicInfo};
use omnisurf_zenoh::{spawn_ros2, Ros2Spec};
use serde_json::Value;

const DOMAIN: u32 = 17;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn unix_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

/// The scripted run of the other sinks' tests, with three gestures (one of
/// a kind this version does not know) after frames 10, 16 and 22, the
/// source lost at frame 15's heartbeat, and a last heartbeat: ended.
fn outputs() -> Vec<Output> {
    let mut out = Vec::new();
    let mut last = None;
    for mut o in scripted_run(30) {
        if let Output::Heartbeat { t_us, heartbeat } = &mut o {
            if heartbeat.frame == 15 {
                heartbeat.health = Health::Lost;
            }
            last = Some((*t_us, *heartbeat));
        }
        let end = matches!(o, Output::FrameEnd { frame, .. } if frame % 6 == 4 && (10..=22).contains(&frame));
        out.push(o);
        if let (true, Output::FrameEnd { frame, t_us }) = (end, o) {
            out.push(Output::Gesture {
                t_us,
                gesture: Gesture {
                    frame,
                    id: frame as u16,
                    gesture: [0, 5, 200][(frame as usize - 10) / 6],
                    fingers: 1 + (frame % 3) as u8,
                    command: 0x0100 + frame as u16,
                    sensor: 0,
                    u: 16 * 300 + frame as i32,
                    v: -8 * frame as i32,
                    x: 0,
                    y: 0,
                },
            });
        }
    }
    let (t_us, heartbeat) = last.unwrap();
    out.push(Output::Heartbeat {
        t_us: t_us + 100_000,
        heartbeat: Heartbeat {
            frame: heartbeat.frame + 3,
            health: Health::Ended,
            ..heartbeat
        },
    });
    out
}

/// What each topic should carry, built from the outputs.
struct Expected {
    /// (frame, t_us, fingers, touches) of frames with touch events.
    frames: Vec<(u32, u64, u16, Vec<TouchEvent>)>,
    gestures: Vec<(u64, Gesture)>,
    heartbeats: Vec<(u64, Heartbeat)>,
}

fn expected(outputs: &[Output]) -> Expected {
    let mut e = Expected {
        frames: Vec::new(),
        gestures: Vec::new(),
        heartbeats: Vec::new(),
    };
    let mut pending: Vec<TouchEvent> = Vec::new();
    let mut fingers = 0;
    for o in outputs {
        match *o {
            Output::Touch { event, fingers: f } => {
                pending.push(event);
                fingers = f;
            }
            Output::FrameEnd { frame, t_us } if !pending.is_empty() => {
                e.frames
                    .push((frame, t_us, fingers, std::mem::take(&mut pending)));
            }
            Output::FrameEnd { .. } => {}
            Output::Gesture { t_us, gesture } => e.gestures.push((t_us, gesture)),
            Output::Heartbeat { t_us, heartbeat } => e.heartbeats.push((t_us, heartbeat)),
        }
    }
    e
}

fn f32_of(v: &Value) -> f32 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}")) as f32
}

/// Checks a decoded `std_msgs/Header`: the stamp is the epoch plus the
/// output's source time, to the nanosecond.
fn check_header(h: &Value, epoch_ns: u64, t_us: u64, frame_id: &str, what: &str) {
    let ns = epoch_ns + t_us * 1000;
    assert_eq!(h["stamp"]["sec"], ns / 1_000_000_000, "{what}: stamp.sec");
    assert_eq!(
        h["stamp"]["nanosec"],
        ns % 1_000_000_000,
        "{what}: stamp.nanosec"
    );
    assert_eq!(h["frame_id"], frame_id, "{what}: frame_id");
}

fn mangle(s: &str) -> String {
    s.replace('/', "%")
}

#[test]
fn a_ros2_client_decodes_every_message_and_finds_the_node_in_the_graph() {
    let port = free_port();
    let ns = format!("/lab/omnisurf_test{}", std::process::id());
    let msgdir = harness::root().join("adapters/zenoh/ros");
    // The client creates it once it has read the ROS graph.
    let mark = harness::scratch("ros2").join("graph-read");
    let client = harness::Client::start(
        "ros2_sub.py",
        &[
            &ns,
            &DOMAIN.to_string(),
            &port.to_string(),
            msgdir.to_str().unwrap(),
            mark.to_str().unwrap(),
            "40",
        ],
    );
    let spec = Ros2Spec::parse(&format!(
        "{ns},domain={DOMAIN},connect=tcp/127.0.0.1:{port},wait=15000"
    ))
    .unwrap();
    let infos: Vec<TopicInfo> = topics(&spec).unwrap();
    let info = |t: Ros2Topic| infos.iter().find(|i| i.topic == t).unwrap();

    let outputs = outputs();
    let want = expected(&outputs);
    assert!(want.frames.len() > 20 && want.gestures.len() == 3 && want.heartbeats.len() == 11);

    let t_start = unix_ns();
    let (sink, state) = spawn_ros2(&spec, 4096).unwrap();
    for o in &outputs {
        sink.push(*o);
    }
    assert!(
        sink.flush(Duration::from_secs(20)),
        "the sink did not empty"
    );
    let waited = std::time::Instant::now();
    while !mark.exists() {
        assert!(
            waited.elapsed() < Duration::from_secs(30),
            "the client never read the graph"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let stats = sink.close(Duration::from_secs(2));
    let t_end = unix_ns();
    let (got, ok) = client.finish();
    assert!(ok, "ros2_sub.py failed");
    assert_eq!(got["timed_out"], false, "the node's token never went");
    assert_eq!(state.failures(), 0);
    let published = (want.frames.len() + want.gestures.len() + want.heartbeats.len()) as u64;
    assert_eq!((stats.sent, stats.dropped()), (published, 0), "{stats:?}");

    // The client computed the same type hashes from the .msg files (the
    // SDK's REP-2011 code and rosbags'), and subscribed to our keys.
    for i in &infos {
        let sub = &got["subscriptions"][i.topic.leaf()];
        assert_eq!(sub["type_hash"], i.type_hash.as_str(), "{}", i.ros_type);
        assert_eq!(sub["key"], i.key.as_str());
        assert_eq!(got["rosbags_hash"][i.ros_type], i.type_hash.as_str());
    }
    assert_eq!(
        got["rosbags_jazzy_hash"]["diagnostic_msgs/msg/DiagnosticArray"],
        info(Ros2Topic::Diagnostics).type_hash.as_str(),
        "DiagnosticArray's hash is not rosbags' of its own Jazzy definitions"
    );
    assert!(info(Ros2Topic::Touches).key.starts_with(&format!(
        "{DOMAIN}{ns}/touches/omnisurf_msgs::msg::dds_::TouchArray_/RIHS01_"
    )));

    // The epoch: the first output (a heartbeat at t = 0) is stamped with it.
    let diag = got["received"]["diagnostics"].as_array().unwrap();
    let stamp0 = &diag[0]["header"]["stamp"];
    let epoch_ns =
        stamp0["sec"].as_u64().unwrap() * 1_000_000_000 + stamp0["nanosec"].as_u64().unwrap();
    assert!((t_start..=t_end).contains(&epoch_ns), "epoch {epoch_ns}");
    let frame_id = format!("{}/surface", ns.trim_start_matches('/'));

    // Touches: one TouchArray per frame with touch events, all fields.
    let arrays = got["received"]["touches"].as_array().unwrap();
    assert_eq!(arrays.len(), want.frames.len(), "touch arrays received");
    for (a, (frame, t_us, fingers, touches)) in arrays.iter().zip(&want.frames) {
        let what = format!("frame {frame}");
        check_header(&a["header"], epoch_ns, *t_us, &frame_id, &what);
        assert_eq!(a["frame"], *frame, "{what}");
        assert_eq!(a["fingers"], *fingers, "{what}");
        let got_touches = a["touches"].as_array().unwrap();
        assert_eq!(got_touches.len(), touches.len(), "{what}");
        for (g, t) in got_touches.iter().zip(touches) {
            let phase = match t.phase {
                Phase::Start => 0,
                Phase::Move => 1,
                Phase::End => 2,
                Phase::Cancel => 3,
            };
            assert_eq!(g["id"], t.id, "{what}");
            assert_eq!(g["phase"], phase, "{what} touch {}", t.id);
            assert_eq!(g["sensor"], t.sensor, "{what}");
            for (k, v) in [
                ("u", t.u),
                ("v", t.v),
                ("x_mm", t.x_mm),
                ("y_mm", t.y_mm),
                ("height_mm", t.height_mm),
            ] {
                assert_eq!(f32_of(&g[k]), v, "{what} touch {} {k}", t.id);
            }
        }
    }

    // Gestures, all fields.
    let gestures = got["received"]["gestures"].as_array().unwrap();
    assert_eq!(gestures.len(), want.gestures.len());
    for (g, (t_us, w)) in gestures.iter().zip(&want.gestures) {
        let what = format!("gesture {}", w.id);
        check_header(&g["header"], epoch_ns, *t_us, &frame_id, &what);
        let name = match w.gesture {
            0 => "tap",
            5 => "swipe",
            _ => "",
        };
        assert_eq!(g["frame"], w.frame, "{what}");
        assert_eq!(g["id"], w.id, "{what}");
        assert_eq!(g["kind"], w.gesture, "{what}");
        assert_eq!(g["kind_name"], name, "{what}");
        assert_eq!(g["fingers"], w.fingers, "{what}");
        assert_eq!(g["command"], w.command, "{what}");
        assert_eq!(g["sensor"], w.sensor, "{what}");
        assert_eq!(f32_of(&g["u"]), w.u as f32 / 16.0, "{what}");
        assert_eq!(f32_of(&g["v"]), w.v as f32 / 16.0, "{what}");
    }

    // Diagnostics: one DiagnosticArray per heartbeat, one status in each.
    assert_eq!(diag.len(), want.heartbeats.len());
    for (d, (t_us, hb)) in diag.iter().zip(&want.heartbeats) {
        let what = format!("heartbeat of frame {}", hb.frame);
        check_header(&d["header"], epoch_ns, *t_us, "", &what);
        let status = d["status"].as_array().unwrap();
        assert_eq!(status.len(), 1, "{what}");
        let s = &status[0];
        let (level, message) = match hb.health {
            Health::Ok => (0, "ok"),
            Health::Lost => (2, "lost"),
            Health::Ended => (3, "ended"),
        };
        assert_eq!(s["level"], level, "{what}");
        assert_eq!(s["message"], message, "{what}");
        assert_eq!(s["name"], "omnisurf: sensor 0", "{what}");
        assert_eq!(s["hardware_id"], "omnisurf sensor 0", "{what}");
        let values: Vec<(String, String)> = s["values"]
            .as_array()
            .unwrap()
            .iter()
            .map(|kv| {
                (
                    kv["key"].as_str().unwrap().to_owned(),
                    kv["value"].as_str().unwrap().to_owned(),
                )
            })
            .collect();
        let expect: Vec<(String, String)> = [
            ("frame", hb.frame.to_string()),
            ("fps", "29.97".to_owned()),
            ("calibration_id", "00c0ffee".to_owned()),
            ("touches", hb.touches.to_string()),
            ("frames_dropped", hb.frames_dropped.to_string()),
            ("points_dropped", hb.points_dropped.to_string()),
            ("events_dropped", "0".to_owned()),
            ("sink_dropped", "0".to_owned()),
            ("interval_ms", "100".to_owned()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v))
        .collect();
        assert_eq!(values, expect, "{what}");
    }
    let levels: Vec<&Value> = diag.iter().map(|d| &d["status"][0]["level"]).collect();
    assert_eq!((levels[5], levels[10]), (&Value::from(2), &Value::from(3)));

    // Every sample: on one of our keys, CDR, with rmw_zenoh's attachment:
    // 33 bytes, sequence numbers 1, 2, 3... per publisher, the source time
    // now, one gid per publisher.
    let samples = got["samples"].as_array().unwrap();
    assert_eq!(samples.len() as u64, published);
    let mut gids = Vec::new();
    for i in &infos {
        let mine: Vec<&Value> = samples
            .iter()
            .filter(|s| s["key"] == i.key.as_str())
            .collect();
        assert!(!mine.is_empty(), "no sample on {}", i.key);
        for (n, s) in mine.iter().enumerate() {
            let a = &s["attachment"];
            assert_eq!(s["encoding"], "application/cdr");
            assert_eq!(a["len"], 33, "{}", i.key);
            assert_eq!(a["seq"], n as u64 + 1, "{} sample {n}", i.key);
            let src = a["source_ns"].as_u64().unwrap();
            assert!((t_start..=t_end).contains(&src), "source time {src}");
            assert_eq!(a["gid"], mine[0]["attachment"]["gid"]);
            assert_eq!(a["gid"].as_str().unwrap().len(), 32);
        }
        gids.push(mine[0]["attachment"]["gid"].clone());
    }
    gids.dedup();
    assert_eq!(gids.len(), 3, "one gid per publisher");

    // The ROS graph, as a liveliness().get("@ros2_lv/**") saw it while the
    // node was up: the node and its three publishers.
    let graph: Vec<&str> = got["graph"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let node_tail = format!("/0/0/NN/%/{}/omnisurf", mangle(&ns));
    let node = graph
        .iter()
        .find(|k| k.starts_with(&format!("@ros2_lv/{DOMAIN}/")) && k.ends_with(&node_tail))
        .unwrap_or_else(|| panic!("no node token in {graph:?}"));
    let zid = node.split('/').nth(2).unwrap();
    assert_ne!(zid, got["own_zid"].as_str().unwrap());
    for (entity, i) in (1..).zip(&infos) {
        let dds = i.key.split('/').rev().nth(1).unwrap();
        let token = format!(
            "@ros2_lv/{DOMAIN}/{zid}/0/{entity}/MP/%/{}/omnisurf/{}/{dds}/{}/1:2:1,10:,:,:,,",
            mangle(&ns),
            mangle(&i.name),
            i.type_hash
        );
        assert!(graph.contains(&token.as_str()), "{token} not in {graph:?}");
        // `ros2 topic info -v`, as the SDK's discovery parses the tokens.
        let ti = &got["topic_info"][i.topic.leaf()];
        let pubs = ti["publishers"].as_array().unwrap();
        assert_eq!(pubs.len(), 1, "{}: {ti}", i.name);
        assert_eq!(pubs[0]["node"], "omnisurf");
        assert_eq!(pubs[0]["namespace"], ns.as_str());
        assert_eq!(pubs[0]["type"], i.ros_type);
        assert_eq!(pubs[0]["type_hash"], i.type_hash.as_str());
    }
    // The node's token came and went (the sink closed its session).
    let kinds: Vec<&str> = got["tokens"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t["key"] == *node)
        .map(|t| t["kind"].as_str().unwrap())
        .collect();
    assert_eq!(kinds, ["SampleKind.PUT", "SampleKind.DELETE"]);
}
