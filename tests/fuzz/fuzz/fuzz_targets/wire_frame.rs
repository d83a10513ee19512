//! Arbitrary bytes as a COBS-framed wire message and as a bare message:
//! the parsers never panic, and whatever parses re-emits to the same message.
#![no_main]

use libfuzzer_sys::fuzz_target;
use omnisurf_core::wire::{
    cobs, decode_frame, encode_frame, Packet, Repr, MAX_FRAME_LEN, MAX_MESSAGE_LEN,
};

fuzz_target!(|data: &[u8]| {
    // As a frame off a serial line (COBS, with or without its delimiter).
    if let Ok(repr) = decode_frame(data) {
        let mut out = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&repr, &mut out).expect("a parsed message re-encodes");
        assert_eq!(
            decode_frame(&out[..n]).ok(),
            Some(repr),
            "parse(emit(m)) == m"
        );
    }
    // As a bare message.
    if let Ok(packet) = Packet::new_checked(data) {
        if let Ok(repr) = Repr::parse(&packet) {
            let mut buf = [0u8; MAX_MESSAGE_LEN];
            let bytes = repr.emit_into(&mut buf).expect("a parsed message re-emits");
            assert_eq!(Repr::parse_bytes(bytes).ok(), Some(repr));
        }
    }
    // COBS on its own: decode never writes past its buffer, round trips.
    let mut decoded = [0u8; 512];
    if let Ok(n) = cobs::decode(data, &mut decoded) {
        let mut encoded = [0u8; 1024];
        let m = cobs::encode(&decoded[..n], &mut encoded).expect("room for the encoding");
        let mut again = [0u8; 512];
        let k = cobs::decode(&encoded[..m], &mut again).expect("own encoding decodes");
        assert_eq!(&again[..k], &decoded[..n]);
    }
});
