//! Real-client and fault tests of the serial sink over socat pty pairs:
//! pyserial reads our frames and a Python decoder written from
//! docs/protocol.md checks them against the JSONL of the events; the peer
//! disappears and comes back; a reader too slow for the stream.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

#[path = "../../../tests/clients/harness.rs"]
mod harness;

use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use omnisurf_core::wire::{Message, Repr};
use omnisurf_serial::decode::decode_stream;
use omnisurf_serial::{open_port, spawn, SerialConfig};
use omnisurf_sinks::{scripted_run, Output};
use serde_json::json;

/// The JSONL (docs/formats.md) for the messages of a run (seq as the sink numbers them).
fn jsonl(outputs: &[Output]) -> String {
    let mut s = String::new();
    let mut seq = 0u32;
    for o in outputs {
        let v = match o {
            Output::Touch { event: e, fingers } => {
                json!({"seq": seq, "t_us": e.t_us, "frame": e.frame,
                "sensor": e.sensor, "kind": "touch", "id": e.id, "phase": e.phase.as_str(),
                "u": e.u, "v": e.v, "x_mm": e.x_mm, "y_mm": e.y_mm, "height_mm": e.height_mm,
                "fingers": fingers})
            }
            Output::Heartbeat { t_us, heartbeat: h } => json!({"seq": seq, "t_us": t_us,
                "frame": h.frame, "sensor": h.sensor, "kind": "status", "health": h.health.as_str(),
                "fps": f64::from(h.fps_centi) / 100.0, "frames_dropped": h.frames_dropped,
                "points_dropped": h.points_dropped, "events_dropped": h.events_dropped,
                "touches": h.touches, "calibration_id": h.calibration_id,
                "interval_ms": h.interval_ms}),
            _ => continue,
        };
        s.push_str(&v.to_string());
        s.push('\n');
        seq += 1;
    }
    s
}

#[test]
fn pyserial_reads_frames_that_match_the_events() {
    let dir = harness::scratch("serial-py");
    let pty = harness::PtyPair::new(&dir);
    let outputs = scripted_run(30);
    let expected = dir.join("expected.jsonl");
    std::fs::write(&expected, jsonl(&outputs)).unwrap();
    let client = harness::Client::start(
        "serial_read.py",
        &[pty.b.to_str().unwrap(), expected.to_str().unwrap()],
    );
    let sink = spawn(SerialConfig::new(pty.a.to_str().unwrap(), 115_200)).unwrap();
    for o in &outputs {
        sink.push(*o);
    }
    assert!(sink.flush(Duration::from_secs(10)));
    let (report, ok) = client.finish();
    let st = sink.close(Duration::from_secs(1));
    assert!(ok, "python decoder: {report}");
    assert_eq!(report["errors"], json!([]));
    assert!(report["received"].as_u64().unwrap() > 30);
    assert_eq!(st.dropped(), 0);
}

/// Reads pty `path` in a thread (reopening it whenever it fails) and
/// collects bytes.
struct Reader {
    bytes: Arc<Mutex<Vec<u8>>>,
    stop: Arc<AtomicBool>,
    pause: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Reader {
    fn new(path: std::path::PathBuf, chunk: usize, delay: Duration) -> Self {
        let bytes = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let pause = Arc::new(AtomicBool::new(false));
        let (b, s, p) = (bytes.clone(), stop.clone(), pause.clone());
        let thread = std::thread::spawn(move || {
            let mut port = None;
            let mut buf = vec![0u8; chunk];
            while !s.load(Ordering::SeqCst) {
                if p.load(Ordering::SeqCst) {
                    std::thread::sleep(Duration::from_millis(5));
                    continue;
                }
                if port.is_none() {
                    port =
                        open_port(path.to_str().unwrap(), 115_200, Duration::from_millis(20)).ok();
                    if port.is_none() {
                        std::thread::sleep(Duration::from_millis(10));
                        continue;
                    }
                }
                match port.as_mut().unwrap().read(&mut buf) {
                    Ok(n) => b.lock().unwrap().extend_from_slice(&buf[..n]),
                    Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                    Err(_) => port = None,
                }
                std::thread::sleep(delay);
            }
        });
        Self {
            bytes,
            stop,
            pause,
            thread: Some(thread),
        }
    }
    fn messages(&self) -> Vec<Repr> {
        decode_stream(&self.bytes.lock().unwrap())
            .into_iter()
            .filter_map(|d| d.result.ok())
            .collect()
    }
}

impl Drop for Reader {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn touch(i: u32) -> Output {
    let mut o = scripted_run(4)
        .into_iter()
        .find(|o| matches!(o, Output::Touch { .. }))
        .unwrap();
    if let Output::Touch { event, .. } = &mut o {
        event.frame = i;
        event.t_us = u64::from(i) * 1000;
    }
    o
}

fn push_timed(sink: &omnisurf_sinks::Sink, o: Output, worst: &mut Duration) {
    let t = Instant::now();
    sink.push(o);
    *worst = (*worst).max(t.elapsed());
}

fn wait_until(timeout: Duration, mut f: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}

#[test]
fn peer_closes_and_reopens_mid_run() {
    let dir = harness::scratch("serial-reopen");
    let mut pty = harness::PtyPair::new(&dir);
    let reader = Reader::new(pty.b.clone(), 4096, Duration::ZERO);
    let sink = spawn(SerialConfig::new(pty.a.to_str().unwrap(), 115_200)).unwrap();
    let mut worst = Duration::ZERO;
    // Before: delivered.
    for i in 0..20 {
        push_timed(&sink, touch(i), &mut worst);
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(wait_until(Duration::from_secs(5), || reader
        .messages()
        .len()
        == 20));
    // Outage: the ptys disappear; nothing blocks, every message is counted lost.
    reader.pause.store(true, Ordering::SeqCst);
    pty.kill();
    for i in 20..60 {
        push_timed(&sink, touch(i), &mut worst);
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(sink.flush(Duration::from_secs(2)));
    let st = sink.stats();
    assert!(!st.link_up, "{st:?}");
    assert!(st.dropped_link >= 39, "outage losses not counted: {st:?}");
    // Back: a new pty pair on the same paths; delivery resumes.
    let pty2 = harness::PtyPair::new(&dir);
    reader.bytes.lock().unwrap().clear();
    reader.pause.store(false, Ordering::SeqCst);
    let mut i = 60;
    let resumed = wait_until(Duration::from_secs(10), || {
        push_timed(&sink, touch(i), &mut worst);
        i += 1;
        !reader.messages().is_empty()
    });
    assert!(resumed, "delivery did not resume: {:?}", sink.stats());
    let st = sink.close(Duration::from_secs(2));
    assert!(st.link_up);
    // A push that waited for the port would take the write timeout (100 ms)
    // or the reopen retry (200 ms); a busy machine may delay one by a few ms.
    assert!(worst < Duration::from_millis(50), "a push took {worst:?}");
    // Sequence numbers show the outage as a gap.
    let got = reader.messages();
    assert!(got[0].seq >= 60, "{:?}", got[0].seq);
    drop(pty2);
}

#[test]
fn slow_reader_fills_the_queue_and_oldest_are_dropped() {
    let dir = harness::scratch("serial-slow");
    let pty = harness::PtyPair::new(&dir);
    // Reads 64 bytes every 2 ms: about 32 kB/s, far less than we push.
    let reader = Reader::new(pty.b.clone(), 64, Duration::from_millis(2));
    let mut cfg = SerialConfig::new(pty.a.to_str().unwrap(), 115_200);
    cfg.capacity = 64;
    let sink = spawn(cfg).unwrap();
    let mut worst = Duration::ZERO;
    let mut pushing = Duration::ZERO;
    let mut drops = Vec::new();
    let n = 20_000u32;
    for i in 0..n {
        let t = Instant::now();
        push_timed(&sink, touch(i), &mut worst);
        pushing += t.elapsed();
        if i % 2000 == 1999 {
            drops.push(sink.stats().dropped_overflow);
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    // Pushes that waited for this reader would take as long as it takes to
    // read them: 20,000 touch frames at 32 kB/s, about 30 s.
    assert!(pushing < Duration::from_secs(3), "pushing took {pushing:?}");
    assert!(worst < Duration::from_millis(50), "a push took {worst:?}");
    assert!(
        drops.windows(2).all(|w| w[1] >= w[0]) && drops.last() > drops.first(),
        "{drops:?}"
    );
    assert!(sink.flush(Duration::from_secs(30)), "{:?}", sink.stats());
    let st = sink.stats();
    assert!(st.dropped_overflow > 1000, "{st:?}");
    assert!(
        wait_until(Duration::from_secs(30), || {
            reader.messages().last().map(|r| r.seq) == Some(n - 1)
        }),
        "the newest message did not arrive"
    );
    let got = reader.messages();
    // Every delivered message is whole and in order; the newest survived.
    assert!(got.windows(2).all(|w| w[1].seq > w[0].seq));
    assert!(matches!(got.last().unwrap().message, Message::Touch(_)));
    assert_eq!(st.sent + st.dropped(), u64::from(n), "{st:?}");
    let _ = std::io::stdout().flush();
}
