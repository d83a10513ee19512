//! The targets for the lateral method, asserted on `omnisurf eval
//! lateral` run with a seed that changes from run to run (printed, so a
//! failure can be reproduced with `omnisurf eval lateral --seed N`).

#[test]
fn lateral_eval_meets_its_targets() {
    let seed = std::env::var("OMNISURF_EVAL_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(1, |d| d.as_secs() % 1000)
        });
    println!("seed {seed}");
    let pictures = tempfile::tempdir().unwrap();
    let report = omnisurf_eval::eval::lateral(seed, 0.5, pictures.path()).unwrap();
    println!("{}", report.table());
    let l = &report.localisation;
    assert_eq!(l.targets, 160);
    assert!(
        l.missed <= 2,
        "seed {seed}: {} of 160 targets missed",
        l.missed
    );
    assert!(
        l.error_px.mean <= 2.0,
        "seed {seed}: localisation {:.2} px",
        l.error_px.mean
    );
    assert!(
        l.error_mm.mean <= 4.0,
        "seed {seed}: localisation {:.2} mm",
        l.error_mm.mean
    );
    assert!(
        report.sensitivity.s_mm.mean <= 3.0,
        "seed {seed}: sensitivity {:.2} mm",
        report.sensitivity.s_mm.mean
    );
    assert_eq!(
        report.sensitivity.missed_touches, 0,
        "seed {seed}: touches at 0 mm missed"
    );
    assert!(
        report.episodes.f1 >= 0.98,
        "seed {seed}: F1 {:.3}",
        report.episodes.f1
    );
    assert!(
        report.hover.per_minute <= 1.0,
        "seed {seed}: {:.2} false touches per minute",
        report.hover.per_minute
    );
    assert!(
        report.episodes.start_latency_frames.mean <= 4.0,
        "seed {seed}: start latency {:.2}",
        report.episodes.start_latency_frames.mean
    );
    assert!(
        report.episodes.truth >= 5,
        "seed {seed}: the session has episodes"
    );
    for picture in [
        "eval-localisation.png",
        "eval-episodes.png",
        "eval-multi2.png",
        "eval-multi3.png",
    ] {
        assert!(pictures.path().join(picture).exists(), "{picture} written");
    }
}
