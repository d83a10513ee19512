//! Decoding a capture of the serial stream: COBS frames split at `0x00`,
//! each parsed and checked, with sequence gaps and stale heartbeats flagged.

use std::fmt::Write as _;

use omnisurf_core::wire::{self, Message, Repr, SeqCheck, StreamChecker, WireError};

/// One decoded frame of a capture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decoded {
    /// Byte offset of the frame in the capture.
    pub offset: usize,
    /// The message, or why it is not one.
    pub result: Result<Repr, WireError>,
    /// Sequence check (for messages).
    pub seq: Option<SeqCheck>,
    /// The last heartbeat was stale at this message's timestamp.
    pub stale: bool,
}

/// Counts over a whole capture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Summary {
    /// Messages parsed.
    pub messages: u64,
    /// Frames that failed (CRC, length, COBS…).
    pub bad: u64,
    /// Of those, bad CRCs.
    pub bad_crc: u64,
    /// Messages missing, by sequence gaps.
    pub missing: u64,
    /// Repeated or backwards sequence numbers.
    pub out_of_order: u64,
    /// Times a heartbeat was found stale.
    pub stale: u64,
}

/// Splits a byte stream into frames and decodes each. Never panics; empty
/// frames (double delimiters used for resync) are skipped.
pub fn decode_stream(bytes: &[u8]) -> Vec<Decoded> {
    let mut out = Vec::new();
    let mut checker = StreamChecker::new();
    let mut offset = 0usize;
    for chunk in bytes.split(|&b| b == 0) {
        let at = offset;
        offset += chunk.len() + 1;
        if chunk.is_empty() {
            continue;
        }
        let result = wire::decode_frame(chunk);
        let (seq, stale) = match &result {
            Ok(r) => {
                let stale =
                    !matches!(r.message, Message::Heartbeat(_)) && checker.heartbeat_stale(r.t_us);
                (Some(checker.check(r)), stale)
            }
            Err(_) => (None, false),
        };
        out.push(Decoded {
            offset: at,
            result,
            seq,
            stale,
        });
    }
    out
}

/// Tallies decoded frames.
pub fn summarize(frames: &[Decoded]) -> Summary {
    let mut s = Summary::default();
    for f in frames {
        match f.result {
            Ok(_) => s.messages += 1,
            Err(e) => {
                s.bad += 1;
                if e == WireError::BadCrc {
                    s.bad_crc += 1;
                }
            }
        }
        match f.seq {
            Some(SeqCheck::Gap(n)) => s.missing += u64::from(n),
            Some(SeqCheck::Repeated | SeqCheck::Backwards) => s.out_of_order += 1,
            _ => {}
        }
        if f.stale {
            s.stale += 1;
        }
    }
    s
}

/// One human-readable line for a decoded frame.
pub fn format_line(d: &Decoded) -> String {
    let mut line = String::new();
    match &d.result {
        Err(e) => {
            let _ = write!(line, "@{:<8} BAD   {e}", d.offset);
        }
        Ok(r) => {
            let _ = write!(line, "seq={:<6} t_us={:<10} ", r.seq, r.t_us);
            match &r.message {
                Message::Touch(t) => {
                    let _ = write!(
                        line,
                        "touch id={} {} frame={} sensor={} u={:.2} v={:.2} x_mm={:.2} y_mm={:.2} h_mm={:.2} fingers={}",
                        t.id,
                        t.phase.as_str(),
                        t.frame,
                        t.sensor,
                        t.u_px(),
                        t.v_px(),
                        t.x_mm(),
                        t.y_mm(),
                        t.height_mm(),
                        t.fingers
                    );
                }
                Message::Gesture(g) => {
                    let _ = write!(
                        line,
                        "gesture id={} kind={} fingers={} command={} frame={} u={:.2} v={:.2}",
                        g.id,
                        g.gesture,
                        g.fingers,
                        g.command,
                        g.frame,
                        g.u as f32 / wire::PX_SCALE,
                        g.v as f32 / wire::PX_SCALE
                    );
                }
                Message::Heartbeat(h) => {
                    let _ = write!(
                        line,
                        "heartbeat {} frame={} fps={:.2} calib={:#010x} touches={} dropped frames={} points={} events={} sink={} every={}ms",
                        h.health.as_str(),
                        h.frame,
                        f32::from(h.fps_centi) / 100.0,
                        h.calibration_id,
                        h.touches,
                        h.frames_dropped,
                        h.points_dropped,
                        h.events_dropped,
                        h.sink_dropped,
                        h.interval_ms
                    );
                }
            }
            match d.seq {
                Some(SeqCheck::Gap(n)) => {
                    let _ = write!(line, "  !! GAP {n} missing");
                }
                Some(SeqCheck::Repeated) => line.push_str("  !! REPEATED"),
                Some(SeqCheck::Backwards) => line.push_str("  !! BACKWARDS"),
                _ => {}
            }
            if d.stale {
                line.push_str("  !! STALE heartbeat");
            }
        }
    }
    line
}

/// Decodes a capture and writes one line per frame and a summary line.
pub fn decode_to<W: std::io::Write>(bytes: &[u8], mut out: W) -> std::io::Result<Summary> {
    let frames = decode_stream(bytes);
    for f in &frames {
        writeln!(out, "{}", format_line(f))?;
    }
    let s = summarize(&frames);
    writeln!(
        out,
        "summary: {} messages, {} bad ({} bad CRC), {} missing by sequence, {} out of order, {} stale",
        s.messages, s.bad, s.bad_crc, s.missing, s.out_of_order, s.stale
    )?;
    Ok(s)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;
    use omnisurf_core::wire::{encode_frame, MAX_FRAME_LEN};
    use omnisurf_sinks::{scripted_run, Context};
    use proptest::prelude::*;

    fn capture() -> Vec<u8> {
        let mut bytes = Vec::new();
        let mut seq = 0;
        for o in scripted_run(30) {
            if let Some(r) = crate::repr_of(&o, &Context { seq, dropped: 0 }) {
                let mut f = [0u8; MAX_FRAME_LEN];
                let n = encode_frame(&r, &mut f).unwrap();
                bytes.extend_from_slice(&f[..n]);
                seq += 1;
            }
        }
        bytes
    }

    #[test]
    fn flags_crc_gaps_and_stale() {
        let clean = capture();
        let s = summarize(&decode_stream(&clean));
        assert_eq!((s.bad, s.missing, s.stale), (0, 0, 0));
        assert!(s.messages > 30);
        // Drop the third frame, corrupt the sixth, cut a 1 s hole: shift
        // timestamps cannot be done without re-encoding, so stale is shown
        // by a capture whose heartbeats stop.
        let frames: Vec<&[u8]> = clean.split_inclusive(|&b| b == 0).collect();
        let mut bad = Vec::new();
        for (i, f) in frames.iter().enumerate() {
            if i == 2 {
                continue;
            }
            let mut f = f.to_vec();
            if i == 5 {
                f[4] ^= 0x10;
            }
            bad.extend_from_slice(&f);
        }
        let s = summarize(&decode_stream(&bad));
        assert_eq!(s.bad, 1);
        assert!(s.missing >= 2, "{s:?}");
        let mut out = Vec::new();
        decode_to(&bad, &mut out).unwrap();
        let out = String::from_utf8(out).unwrap();
        assert!(out.contains("!! GAP") && out.contains("BAD"), "{out}");

        // Heartbeats only up to 0.1 s, touches until 1 s: stale.
        let mut stale = Vec::new();
        for o in scripted_run(30) {
            let keep = match &o {
                omnisurf_sinks::Output::Heartbeat { t_us, .. } => *t_us < 100_000,
                _ => true,
            };
            if let (true, Some(r)) = (keep, crate::repr_of(&o, &Context { seq: 0, dropped: 0 })) {
                let mut f = [0u8; MAX_FRAME_LEN];
                let n = encode_frame(&r, &mut f).unwrap();
                stale.extend_from_slice(&f[..n]);
            }
        }
        assert!(summarize(&decode_stream(&stale)).stale > 0);
    }

    proptest! {
        #[test]
        fn decode_stream_never_panics(b in proptest::collection::vec(any::<u8>(), 0..300)) {
            let _ = decode_stream(&b);
        }
    }
}
