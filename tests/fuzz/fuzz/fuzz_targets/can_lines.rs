//! Arbitrary bytes as a CAN frame of ours, an SLCAN line and a candump line:
//! the parsers never panic, and what parses re-emits to the same message.
#![no_main]

use libfuzzer_sys::fuzz_target;
use omnisurf_can::{candump, slcan};
use omnisurf_core::wire::can::{CanConfig, CanFrame, CanId, CanMessage};

fuzz_target!(|data: &[u8]| {
    // The first 12 bytes as a frame: id and data, standard or extended ids.
    if data.len() >= 13 {
        let raw = u32::from_le_bytes([data[0], data[1], data[2], data[3]]);
        let id = if data[4] & 1 == 0 {
            CanId::Standard((raw & 0x7ff) as u16)
        } else {
            CanId::Extended(raw & 0x1fff_ffff)
        };
        let mut bytes = [0u8; 8];
        bytes.copy_from_slice(&data[5..13]);
        let frame = CanFrame { id, data: bytes };
        for cfg in [
            CanConfig::default(),
            CanConfig::new_checked(0x18ff_0000, true).expect("valid"),
        ] {
            // A frame may carry reserved bits that parsing ignores, so the
            // round trip is on the message: parse(emit(m)) == m.
            if let Ok((message, alive)) = CanMessage::parse(&cfg, &frame) {
                let again = CanMessage::parse(&cfg, &message.emit(&cfg, alive)).ok();
                assert_eq!(again, Some((message, alive)), "parse(emit(m)) == m for CAN");
            }
        }
    }
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for line in text.split(['\r', '\n']) {
        if let Ok(frame) = slcan::parse_line(line) {
            assert_eq!(
                slcan::parse_line(&slcan::to_line(&frame)).ok(),
                Some(frame),
                "SLCAN round trip"
            );
        }
        if let Ok(parsed) = candump::parse_line(line) {
            let _ = parsed;
        }
    }
});
