//! SLCAN and candump lines: arbitrary input never panics, and
//! parse(format(frame)) == frame; the decoders flag bad CRCs, lost and
//! repeated frames and stale heartbeats.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use omnisurf_can::decode::{decode_candump, decode_slcan, summarize};
use omnisurf_can::{candump, frames_of, slcan};
use omnisurf_core::wire::can::{CanConfig, CanFrame, CanId, Encoder};
use omnisurf_sinks::{scripted_run, Context};
use proptest::prelude::*;

fn frame() -> impl Strategy<Value = CanFrame> {
    (any::<bool>(), any::<u32>(), any::<[u8; 8]>()).prop_map(|(ext, id, data)| CanFrame {
        id: if ext {
            CanId::Extended(id & 0x1FFF_FFFF)
        } else {
            CanId::Standard((id & 0x7FF) as u16)
        },
        data,
    })
}

proptest! {
    #[test]
    fn slcan_roundtrip(f in frame()) {
        let line = slcan::to_line(&f);
        prop_assert_eq!(slcan::parse_line(&line), Ok(f));
        let lower = format!("{}{}", &line[..1], line[1..].to_lowercase());
        prop_assert_eq!(slcan::parse_line(&lower), Ok(f));
    }

    #[test]
    fn candump_roundtrip(f in frame(), t in 0.0f64..2e9) {
        let line = candump::to_line(t, "can0", &f);
        let p = candump::parse_line(&line).unwrap();
        prop_assert_eq!(p.frame, f);
        prop_assert_eq!(p.iface, "can0");
        prop_assert!((p.t_s.unwrap() - t).abs() < 1e-5);
    }

    #[test]
    fn parsers_never_panic(s in "\\PC{0,40}") {
        let _ = slcan::parse_line(&s);
        let _ = candump::parse_line(&s);
        let _ = slcan::answer(&s);
        let _ = decode_slcan(&s, CanConfig::default());
        let _ = decode_candump(&s, CanConfig::default());
    }

    #[test]
    fn parsers_never_panic_on_near_misses(tag in "[tTrR(]", body in "[0-9A-Fa-f#. ()can]{0,30}") {
        let s = format!("{tag}{body}");
        let _ = slcan::parse_line(&s);
        let _ = candump::parse_line(&s);
        let _ = candump::parse_line(&format!("(1.5) can0 {body}"));
    }

    #[test]
    fn bytes_never_panic(b in proptest::collection::vec(any::<u8>(), 0..64)) {
        let s = String::from_utf8_lossy(&b);
        let _ = slcan::parse_line(&s);
        let _ = candump::parse_line(&s);
    }
}

#[test]
fn slcan_known_lines() {
    let f = slcan::parse_line("t30181122334455667788\r").unwrap();
    assert_eq!(f.id, CanId::Standard(0x301));
    assert_eq!(f.data, [0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88]);
    assert!(slcan::parse_line("T1800000181122334455667788").is_ok());
    assert!(slcan::parse_line("t30181122334455667788ABCD").is_ok()); // timestamp
    assert_eq!(
        slcan::parse_line("t8008112233445566778"),
        Err(slcan::SlcanError::BadId)
    );
    assert_eq!(
        slcan::parse_line("t30121122"),
        Err(slcan::SlcanError::NotEightBytes)
    );
    assert_eq!(slcan::parse_line("C"), Err(slcan::SlcanError::NotAFrame));
    assert_eq!(slcan::answer("S6\r"), "\r");
    assert_eq!(slcan::answer("V"), "V1013\r");
    let c = candump::parse_line("(1700000000.123456) can0 301#1122334455667788").unwrap();
    assert_eq!(c.frame.id, CanId::Standard(0x301));
    let c = candump::parse_line("vcan0 18000001#11.22.33.44.55.66.77.88").unwrap();
    assert_eq!((c.t_s, c.frame.id), (None, CanId::Extended(0x1800_0001)));
    assert_eq!(
        candump::parse_line("can0 301#R").unwrap_err(),
        candump::CandumpError::NotEightBytes
    );
}

fn capture() -> Vec<(f64, CanFrame)> {
    let mut enc = Encoder::new(CanConfig::default());
    let ctx = Context { seq: 0, dropped: 0 };
    scripted_run(30)
        .iter()
        .flat_map(|o| {
            let t = match o {
                omnisurf_sinks::Output::Touch { event, .. } => event.t_us,
                omnisurf_sinks::Output::Heartbeat { t_us, .. } => *t_us,
                omnisurf_sinks::Output::FrameEnd { t_us, .. } => *t_us,
                omnisurf_sinks::Output::Gesture { t_us, .. } => *t_us,
            };
            frames_of(&mut enc, false, o, &ctx)
                .into_iter()
                .map(move |f| (t as f64 / 1e6, f))
        })
        .collect()
}

#[test]
fn decoders_flag_bad_crc_losses_repeats_and_stale_heartbeats() {
    let frames = capture();
    let clean: String = frames.iter().map(|(_, f)| slcan::to_line(f)).collect();
    let s = summarize(&decode_slcan(&clean, CanConfig::default()));
    assert_eq!(
        (s.frames as usize, s.bad, s.lost, s.repeated),
        (frames.len(), 0, 0, 0)
    );

    let mut text = String::new();
    for (i, (t, f)) in frames.iter().enumerate() {
        if i == 5 {
            continue; // lost
        }
        let mut f = *f;
        if i == 9 {
            f.data[2] ^= 1; // corrupted
        }
        // A 1 s hole in the capture: heartbeats go stale.
        let t = if i > 40 { t + 1.0 } else { *t };
        text.push_str(&candump::to_line(t, "can0", &f));
        text.push('\n');
        if i == 12 {
            text.push_str(&candump::to_line(t, "can0", &f)); // repeated
            text.push('\n');
        }
    }
    text.push_str("garbage line\n\n# comment\n");
    let d = decode_candump(&text, CanConfig::default());
    let s = summarize(&d);
    assert_eq!(s.bad_crc, 1, "{s:?}");
    assert_eq!(s.bad, 2, "{s:?}"); // the CRC and the garbage line
    assert!(s.lost >= 1, "{s:?}");
    assert_eq!(s.repeated, 1, "{s:?}");
    assert!(s.stale >= 1, "{s:?}");
    let mut out = Vec::new();
    omnisurf_can::decode::write_report(&d, &mut out).unwrap();
    let out = String::from_utf8(out).unwrap();
    assert!(
        out.contains("BAD bad CRC-8") && out.contains("!! LOST") && out.contains("!! STALE"),
        "{out}"
    );
}
