//! Soak (issue 8): 50,000 frames of simulated multi-touch, hovering and
//! sensor noise through the calibrated pipeline and the JSONL writer, with
//!
//! - every event counted on both sides: from the pipeline, and as lines
//!   written by `omnisurf_runtime::jsonl::JsonlWriter` into a counting writer;
//! - the event invariants (see `invariants.rs`) checked on every event, and
//!   each line's `seq` checked as it is written;
//! - the resident set (`/proc/self/statm`) after warm-up and at the end
//!   within 1 MiB.
//!
//! Rendering costs about 3 ms a frame, so 1,200 distinct frames from four
//! scenarios are rendered once (their zone rows: the pipeline reads nothing
//! else) and replayed with time advancing; each pass perturbs them (frames
//! dropped at random, random pixel dropout in the zone, a wrong-size frame
//! and the source lost now and then), so passes do not repeat exactly.
//!
//! The million-frame run:
//! `cargo test --release -p omnisurf-tests --test soak -- --ignored --nocapture`
//! (`OMNISURF_SOAK_FRAMES=N` sets the count of either test).
#![allow(clippy::expect_used, clippy::panic)] // its helpers are test code too

use std::cell::RefCell;
use std::io::Write;
use std::rc::Rc;
use std::time::Instant;

use omnisurf_core::config::MAX_EVENTS;
use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::io::FrameInfo;
use omnisurf_runtime::jsonl::JsonlWriter;
use omnisurf_tests::invariants::Invariants;

const SCENARIOS: [(&str, f64); 4] = [
    ("multi2", 0.0),
    ("multi3", 0.0),
    ("hover", 12.0),
    ("episodes", 12.0),
];
const PER_SCENARIO: usize = 300;
const WARM_UP_FRAMES: u64 = 5_000;

/// Lines and bytes written; checks each line's `seq` as it goes by.
#[derive(Default)]
struct Counts {
    lines: u64,
    bytes: u64,
    bad_seq: Option<String>,
}

/// A writer that counts, shared with the test while the `JsonlWriter` owns it.
#[derive(Default, Clone)]
struct Counting(Rc<RefCell<Counts>>);

impl Write for Counting {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let mut c = self.0.borrow_mut();
        let c = &mut *c;
        // JsonlWriter writes each line with one write_all: a whole line here.
        let prefix = format!("{{\"seq\":{},", c.lines);
        if !buf.starts_with(prefix.as_bytes()) && c.bad_seq.is_none() {
            c.bad_seq = Some(String::from_utf8_lossy(buf).into_owned());
        }
        c.lines += buf.iter().filter(|&&b| b == b'\n').count() as u64;
        c.bytes += buf.len() as u64;
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn resident_bytes() -> u64 {
    let statm = std::fs::read_to_string("/proc/self/statm").expect("/proc/self/statm");
    let pages: u64 = statm
        .split_whitespace()
        .nth(1)
        .and_then(|p| p.parse().ok())
        .expect("resident pages");
    pages * 4096
}

/// A small xorshift generator: the perturbations are reproducible.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

#[derive(Debug, Default, Clone, Copy)]
struct Figures {
    frames: u64,
    dropped: u64,
    wrong_size: u64,
    lost: u64,
    events_in: u64,
    lines_out: u64,
    bytes_out: u64,
    starts: u64,
    resident_start: u64,
    resident_end: u64,
}

fn soak(total: u64) -> Figures {
    let t0 = Instant::now();
    let (pipeline, _) = omnisurf_eval::eval::calibrated("wall", 3).expect("calibrates");
    let mut pipeline = Box::new(pipeline);
    let calib = pipeline.detector().calibration().clone();
    let (w, h) = (calib.intrinsics.width, calib.intrinsics.height);
    let zone = pipeline.detector().zone();
    let rows: Vec<u16> = (0..calib.zone.rows)
        .flat_map(|l| zone.runs(l, h).map(|(r, _, _)| r).collect::<Vec<_>>())
        .collect();
    let first = usize::from(*rows.iter().min().expect("zone rows"));
    let last = usize::from(*rows.iter().max().expect("zone rows"));
    let (a, b) = (first * usize::from(w), (last + 1) * usize::from(w));

    // Zone rows of the distinct frames.
    let mut distinct: Vec<Vec<u16>> = Vec::new();
    let mut buf = Vec::new();
    let mut unit = 1.0;
    for (k, (name, duration)) in SCENARIOS.iter().enumerate() {
        let mut s =
            omnisurf_runtime::scenarios::lateral(name, 100 + k as u64, *duration).expect(name);
        unit = s.frames.camera().depth_unit_mm;
        for i in 0..s.frames.len().min(PER_SCENARIO) {
            s.frames.read(i, &mut buf).expect("render");
            distinct.push(buf[a..b].to_vec());
        }
    }
    eprintln!(
        "soak: calibrated and rendered {} frames in {:.1} s",
        distinct.len(),
        t0.elapsed().as_secs_f64()
    );

    let mut frame_px = vec![0u16; usize::from(w) * usize::from(h)];
    let small = vec![0u16; 16];
    let counting = Counting::default();
    let mut sink = JsonlWriter::new(counting.clone());
    let mut events: heapless::Vec<TouchEvent, MAX_EVENTS> = heapless::Vec::new();
    let mut events_check = Invariants::new(calib.workspace.vertices());
    let mut f = Figures::default();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut t_us = 0u64;
    let mut last_info = FrameInfo { index: 0, t_us: 0 };
    let t1 = Instant::now();

    let check = |events: &[TouchEvent], invariants: &mut Invariants, f: &mut Figures| {
        for e in events {
            f.starts += u64::from(e.phase == Phase::Start);
            if let Err(err) = invariants.event(e) {
                panic!("frame {}: {err}", f.frames);
            }
        }
    };

    for n in 0..total {
        if n == WARM_UP_FRAMES {
            f.resident_start = resident_bytes();
        }
        t_us += 33_333;
        let index = (n % u64::from(u32::MAX)) as u32;
        let info = FrameInfo { index, t_us };
        let roll = rng.below(10_000);
        if roll < 200 {
            f.dropped += 1; // 2 %: the frame never arrives
            continue;
        }
        events.clear();
        if roll < 202 {
            // 0.02 %: the source is lost, then comes back.
            f.lost += 1;
            let stats = pipeline.source_lost(last_info, &mut events);
            assert_eq!(stats.touches_down, 0);
            check(&events, &mut events_check, &mut f);
            assert!(
                events_check.down() == 0,
                "touches left down after source_lost"
            );
        } else if roll < 210 {
            // 0.08 %: a frame of the wrong size is refused.
            f.wrong_size += 1;
            let frame = DepthFrame::new_checked(&small, 4, 4, 4, unit).expect("frame");
            assert!(pipeline.process(&frame, info, &mut events).is_err());
            assert!(events.is_empty());
            continue;
        } else {
            let zone_px = &distinct[(n as usize) % distinct.len()];
            frame_px[a..b].copy_from_slice(zone_px);
            // Pixel dropout: a few random zone pixels lose their reading.
            for _ in 0..rng.below(64) {
                let i = a + rng.below((b - a) as u64) as usize;
                frame_px[i] = 0;
            }
            let frame =
                DepthFrame::new_checked(&frame_px, w, h, usize::from(w), unit).expect("frame");
            let stats = pipeline
                .process(&frame, info, &mut events)
                .expect("right size");
            assert_eq!(stats.events_dropped, 0);
            check(&events, &mut events_check, &mut f);
            assert_eq!(usize::from(stats.touches_down), events_check.down());
            f.frames += 1;
        }
        f.events_in += events.len() as u64;
        for e in &events {
            sink.event(e, events_check.down() as u16)
                .expect("counting writer");
        }
        last_info = info;
    }
    events.clear();
    pipeline.source_lost(last_info, &mut events);
    check(&events, &mut events_check, &mut f);
    f.events_in += events.len() as u64;
    for e in &events {
        sink.event(e, 0).expect("counting writer");
    }
    sink.flush().expect("flush");
    f.resident_end = resident_bytes();
    assert!(events_check.down() == 0);
    let c = counting.0.borrow();
    assert_eq!(c.bad_seq, None, "a line out of sequence");
    assert_eq!(
        c.lines,
        sink.written(),
        "writer's seq and the lines written differ"
    );
    f.lines_out = c.lines;
    f.bytes_out = c.bytes;
    eprintln!(
        "soak: {total} frames in {:.1} s: {f:?}",
        t1.elapsed().as_secs_f64()
    );
    f
}

fn frames_or(default: u64) -> u64 {
    std::env::var("OMNISURF_SOAK_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn assert_figures(f: &Figures) {
    assert!(f.starts > 100, "too few touches to mean anything: {f:?}");
    assert_eq!(
        f.events_in, f.lines_out,
        "events lost between pipeline and sink"
    );
    let growth = f.resident_end as i64 - f.resident_start as i64;
    assert!(
        growth.abs() <= 1 << 20,
        "resident set moved by {growth} bytes: {f:?}"
    );
}

fn soak_and_check(total: u64) {
    assert_figures(&soak(total));
}

#[test]
fn soak_50k_frames() {
    soak_and_check(frames_or(50_000));
}

#[test]
#[ignore = "a million frames: about a minute in release; run with --ignored"]
fn soak_million_frames() {
    soak_and_check(frames_or(1_000_000));
}
