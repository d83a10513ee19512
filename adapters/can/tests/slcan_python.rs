//! python-can's `slcan` interface reads our SLCAN output through a socat pty
//! pair (our sink on the adapter side), and cantools decodes every frame
//! with docs/omnisurf.dbc into the signal values of the events sent.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

#[path = "../../../tests/clients/harness.rs"]
mod harness;

use std::time::Duration;

use omnisurf_can::{frames_of, spawn_spec};
use omnisurf_core::event::Phase;
use omnisurf_core::wire::can::{CanConfig, CanId, Encoder, SIGNALS};
use omnisurf_core::wire::phase_to_u8;
use omnisurf_sinks::{scripted_run, Context, Output};

#[test]
fn python_can_and_cantools_read_our_slcan_frames() {
    let dir = harness::scratch("slcan");
    let pty = harness::PtyPair::new(&dir);
    let spec = format!("slcan:{}@500000,surface", pty.a.display());
    let sink = spawn_spec(&spec).unwrap();

    // What we will send, frame by frame, computed with our own encoder.
    let outputs = scripted_run(30);
    let mut enc = Encoder::new(CanConfig::default());
    let mut expected = Vec::new(); // (frame, output)
    let mut dropped = 0;
    for o in &outputs {
        let ctx = Context { seq: 0, dropped };
        for f in frames_of(&mut enc, true, o, &ctx) {
            expected.push((f, *o));
        }
        dropped = 0;
    }

    let dbc = harness::root().join("docs/omnisurf.dbc");
    let client = harness::Client::start(
        "slcan_read.py",
        &[
            pty.b.to_str().unwrap(),
            dbc.to_str().unwrap(),
            &expected.len().to_string(),
        ],
    );
    // python-can's handshake (C, S6, O) has been answered by now or will be;
    // frames sent before it listens stay in the pty.
    for o in &outputs {
        sink.push(*o);
    }
    assert!(sink.flush(Duration::from_secs(10)));
    let (got, _) = client.finish();
    let got = got.as_array().unwrap();
    let st = sink.close(Duration::from_secs(1));
    assert_eq!(st.dropped(), 0, "{st:?}");
    assert_eq!(
        got.len(),
        expected.len(),
        "python-can received {} frames",
        got.len()
    );

    for (g, (frame, out)) in got.iter().zip(&expected) {
        let id = g["id"].as_u64().unwrap() as u32;
        assert_eq!(id, frame.id.raw());
        assert_eq!(
            g["extended"].as_bool().unwrap(),
            matches!(frame.id, CanId::Extended(_))
        );
        assert_eq!(g["dlc"].as_u64().unwrap(), 8);
        let data: Vec<u8> = (0..8)
            .map(|i| {
                u8::from_str_radix(&g["data"].as_str().unwrap()[2 * i..2 * i + 2], 16).unwrap()
            })
            .collect();
        assert_eq!(&data[..], &frame.data[..]);
        let sig = |name: &str| {
            g["signals"][name]
                .as_f64()
                .unwrap_or_else(|| panic!("cantools gave no {name} in {g}"))
        };
        // Every signal of the message: cantools (the DBC) agrees with our table.
        let kind = CanConfig::default().kind_of(frame.id).unwrap();
        assert_eq!(g["name"].as_str().unwrap(), kind.dbc_name());
        for s in SIGNALS.iter().filter(|s| s.message == kind) {
            let want = f64::from(s.physical(&frame.data));
            assert!(
                (sig(s.name) - want).abs() < 1e-3,
                "{}: {} vs {want}",
                s.name,
                sig(s.name)
            );
        }
        // And the values are those of the events.
        match (g["name"].as_str().unwrap(), out) {
            ("OmniTouch", Output::Touch { event, fingers }) => {
                assert_eq!(sig("TouchId") as u16, event.id & 0xFF);
                assert_eq!(sig("Phase") as u8, phase_to_u8(event.phase));
                assert_eq!(sig("Fingers") as u16, (*fingers).min(7));
                assert!((sig("U") - f64::from(event.u)).abs() <= 0.0625 + 1e-6);
                assert!((sig("V") - f64::from(event.v)).abs() <= 0.0625 + 1e-6);
            }
            ("OmniTouchSurface", Output::Touch { event, .. }) => {
                assert!((sig("X") - f64::from(event.x_mm)).abs() <= 0.05 + 1e-4);
                assert!((sig("Y") - f64::from(event.y_mm)).abs() <= 0.05 + 1e-4);
                assert!((sig("Height") - f64::from(event.height_mm)).abs() <= 0.25 + 1e-4);
            }
            ("OmniHeartbeat", Output::Heartbeat { heartbeat, .. }) => {
                assert_eq!(sig("Health") as u8, heartbeat.health as u8);
                assert!((sig("Fps") - 29.97).abs() < 1e-3);
                assert_eq!(
                    sig("CalibrationId") as u32,
                    heartbeat.calibration_id & 0xFFFF
                );
                assert_eq!(sig("TouchesDown") as u16, heartbeat.touches);
                assert_eq!(sig("HbInterval") as u16, heartbeat.interval_ms);
            }
            ("OmniDrops", Output::Heartbeat { heartbeat, .. }) => {
                assert_eq!(sig("FramesDropped") as u32, heartbeat.frames_dropped);
                assert_eq!(sig("PointsDropped") as u32, heartbeat.points_dropped);
            }
            (name, out) => panic!("unexpected {name} for {out:?}"),
        }
    }
    // The run had every phase.
    for p in [Phase::Start, Phase::Move, Phase::End, Phase::Cancel] {
        assert!(got.iter().any(|g| g["name"] == "OmniTouch"
            && g["signals"]["Phase"].as_f64() == Some(f64::from(phase_to_u8(p)))));
    }
}
