//! Arbitrary bytes as a remote sensor's detection message: the decoder never
//! panics, what decodes re-encodes to the same bytes, and the gate a fusing
//! node keeps per sensor drops (and counts) whatever it does not take.
#![no_main]

use libfuzzer_sys::fuzz_target;
use omnisurf_zenoh::detections::{Gate, SensorFrame};

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = SensorFrame::decode(data) {
        assert_eq!(m.encode(), data, "encode(decode(b)) == b");
        assert_eq!(SensorFrame::decode(&m.encode()).ok(), Some(m.clone()));
    }
    let mut gate = Gate::default();
    let sensor = data.get(3).copied().unwrap_or(0);
    let taken = gate.admit(data, sensor).is_some();
    let again = gate.admit(data, sensor).is_some();
    assert!(!again, "the same message twice is stale the second time");
    assert_eq!(
        gate.dropped.total(),
        if taken { 1 } else { 2 },
        "every message not taken is counted"
    );
});
