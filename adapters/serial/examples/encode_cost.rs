//! Encoding cost per event (not a timed test): wire message + COBS frame,
//! and the CAN frame, for the touch events of a scripted run.
//! `cargo run --release -p omnisurf-serial --example encode_cost`
#![allow(clippy::unwrap_used)]

use std::hint::black_box;
use std::time::Instant;

use omnisurf_core::wire::can::{CanConfig, CanMessage, CanTouch, Encoder};
use omnisurf_core::wire::{encode_frame, Message, Repr, Touch, MAX_FRAME_LEN};
use omnisurf_sinks::{scripted_run, Output};

fn main() {
    let events: Vec<_> = scripted_run(30)
        .into_iter()
        .filter_map(|o| match o {
            Output::Touch { event, fingers } => Some((event, fingers)),
            _ => None,
        })
        .collect();
    let rounds = 20_000;
    let mut buf = [0u8; MAX_FRAME_LEN];
    let t = Instant::now();
    let mut bytes = 0usize;
    for r in 0..rounds {
        for (i, (e, f)) in events.iter().enumerate() {
            let repr = Repr {
                seq: (r * events.len() + i) as u32,
                t_us: e.t_us,
                message: Message::Touch(Touch::from_event(e, *f)),
            };
            bytes += encode_frame(black_box(&repr), &mut buf).unwrap();
        }
    }
    let n = (rounds * events.len()) as f64;
    println!(
        "serial wire+COBS: {:.1} ns/event ({} bytes/event)",
        t.elapsed().as_nanos() as f64 / n,
        bytes / (rounds * events.len())
    );
    let mut enc = Encoder::new(CanConfig::default());
    let t = Instant::now();
    for _ in 0..rounds {
        for (e, f) in &events {
            black_box(enc.encode(&CanMessage::Touch(CanTouch::from_event(black_box(e), *f))));
        }
    }
    println!(
        "CAN frame:        {:.1} ns/event",
        t.elapsed().as_nanos() as f64 / n
    );
}
