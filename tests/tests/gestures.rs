//! The gesture targets, asserted on `omnisurf eval gestures`
//! (`omnisurf_eval::eval_gestures::gestures`) with a seed that changes from run to
//! run (printed, so a failure can be reproduced with
//! `omnisurf eval gestures --seed N`): precision and recall at least 0.97 for
//! every gesture class at default noise, and no gesture from hovering fingers.
//!
//! 34 instances per class (the fewest at which one miss still passes 0.97)
//! and 2 hovering instances per class, to stay near a minute and a half in
//! release; `omnisurf eval gestures` runs 40 and 8.

#[test]
fn gesture_eval_meets_its_targets() {
    let seed = std::env::var("OMNISURF_EVAL_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(1, |d| d.as_secs() % 1000)
        });
    let per_class = std::env::var("OMNISURF_GESTURES_PER_CLASS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(34);
    println!("seed {seed}");
    let pictures = tempfile::tempdir().unwrap();
    let started = std::time::Instant::now();
    let report =
        omnisurf_eval::eval_gestures::gestures_with(seed, per_class, 2, pictures.path()).unwrap();
    println!("{}", report.table());
    println!("{:.1} s", started.elapsed().as_secs_f64());
    for c in &report.classes {
        assert_eq!(c.instances, per_class, "{}", c.class);
        assert!(
            c.precision >= 0.97 && c.recall >= 0.97,
            "seed {seed}: {} precision {:.3} recall {:.3}",
            c.class,
            c.precision,
            c.recall
        );
    }
    assert_eq!(
        report.hover_gestures, 0,
        "seed {seed}: gestures fired while hovering"
    );
    assert!(pictures.path().join("eval-gestures.png").exists());
}
