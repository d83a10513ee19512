//! python-osc receives our TUIO 1.1 bundles on 127.0.0.1; the cursors of
//! each frame must be the touches down after that frame's events.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

#[path = "../../../tests/clients/harness.rs"]
mod harness;

use std::collections::BTreeMap;
use std::time::Duration;

use omnisurf_core::event::Phase;
use omnisurf_sinks::{scripted_run, Output};
use omnisurf_tuio::{spawn, TuioConfig};

#[test]
fn python_osc_receives_the_cursor_set() {
    let frames = 30u32;
    let client = harness::Client::start("tuio_recv.py", &[&(frames - 1).to_string()]);
    let port = &client.ready_args;
    let cfg = TuioConfig::from_spec(&format!("127.0.0.1:{port}"), 640.0, 480.0).unwrap();
    let sink = spawn(cfg).unwrap();
    let outputs = scripted_run(frames);
    // Expected per frame: touch id -> (x, y) of those down, and which changed.
    let mut down: BTreeMap<u16, (f32, f32)> = BTreeMap::new();
    let mut changed = Vec::new();
    let mut expected = Vec::new();
    for o in &outputs {
        sink.push(*o);
        std::thread::sleep(Duration::from_micros(300));
        match o {
            Output::Touch { event: e, .. } => match e.phase {
                Phase::Start | Phase::Move => {
                    // Positions are clamped to the display (touch 7 starts off its right edge).
                    down.insert(
                        e.id,
                        ((e.u / 640.0).clamp(0.0, 1.0), (e.v / 480.0).clamp(0.0, 1.0)),
                    );
                    changed.push(e.id);
                }
                Phase::End | Phase::Cancel => {
                    down.remove(&e.id);
                }
            },
            Output::FrameEnd { frame, .. } => {
                expected.push((*frame, down.clone(), std::mem::take(&mut changed)));
            }
            _ => {}
        }
    }
    assert!(sink.flush(Duration::from_secs(5)));
    let (got, _) = client.finish();
    let got = got.as_array().unwrap();
    let st = sink.close(Duration::from_secs(1));
    assert_eq!(st.dropped(), 0, "{st:?}");
    assert_eq!(got.len(), expected.len(), "bundles received");
    // Session ids: the first set of each touch id names its session.
    let mut session_of: BTreeMap<i64, u16> = BTreeMap::new();
    for (g, (frame, down, changed)) in got.iter().zip(&expected) {
        assert_eq!(g["fseq"].as_u64().unwrap(), u64::from(*frame));
        assert_eq!(g["source"].as_str().unwrap(), "omnisurf@localhost");
        let alive: Vec<i64> = g["alive"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_i64().unwrap())
            .collect();
        assert_eq!(alive.len(), down.len(), "frame {frame}: alive {alive:?}");
        let sets = g["set"].as_array().unwrap();
        assert_eq!(sets.len(), changed.len(), "frame {frame}");
        for s in sets {
            let sid = s[0].as_i64().unwrap();
            let (x, y) = (s[1].as_f64().unwrap() as f32, s[2].as_f64().unwrap() as f32);
            assert!(alive.contains(&sid));
            // Match by position to the touch it belongs to; then it must keep its session.
            let (&id, _) = down
                .iter()
                .find(|(_, p)| (p.0 - x).abs() < 1e-5 && (p.1 - y).abs() < 1e-5)
                .unwrap_or_else(|| panic!("frame {frame}: no touch at {x},{y}"));
            assert_eq!(
                *session_of.entry(sid).or_insert(id),
                id,
                "session {sid} changed touch"
            );
            assert_eq!(s.as_array().unwrap().len(), 6, "set s x y X Y m");
        }
    }
    assert_eq!(session_of.len(), 3);
}
