//! The surface fuzz case on deterministic pseudo-random inputs, so the test
//! command exercises it on stable without libFuzzer.

#[test]
fn surface_cases_from_a_fixed_stream_do_not_panic() {
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for case in 0..400 {
        let len = 64 + (next() % 4000) as usize;
        let mut data: Vec<u8> = (0..len).map(|_| next() as u8).collect();
        // Half the cases start from a valid bicubic 5x5 patch over a camera 1 m up.
        if case % 2 == 0 {
            data[..4].copy_from_slice(&[3, 3, 5, 5]);
        }
        omnisurf_fuzz::surface::surface_case(&data);
    }
    let reached = omnisurf_fuzz::surface::REACHED.load(std::sync::atomic::Ordering::Relaxed);
    assert!(
        reached >= 50,
        "only {reached} of 400 cases reached the pipeline"
    );
}
