//! The guide's steps, driven frame by frame.

use super::*;
use omnisurf_core::camera::Intrinsics;

fn camera() -> CameraInfo {
    CameraInfo {
        intrinsics: Intrinsics::pinhole(40, 40, 50.0, 50.0, 20.0, 20.0),
        depth_unit_mm: 1.0,
        name: None,
    }
}

/// A 40x40 surface at 1000 mm with, if given, a 20x20 hand at (c, r).
fn frame(hand: Option<(usize, usize)>) -> Vec<u16> {
    let mut f = vec![1000u16; 1600];
    if let Some((c, r)) = hand {
        for y in r..r + 20 {
            for x in c..c + 20 {
                f[y * 40 + x] = 900;
            }
        }
    }
    f
}

fn guide(dir: &Path) -> Guide {
    guide_of(dir, GuideMethod::Lateral)
}

fn guide_of(dir: &Path, method: GuideMethod) -> Guide {
    let options = GuideOptions {
        method,
        empty_frames: 30,
        targets: (0..5).map(|k| (k as f32 * 10.0, 5.0)).collect(),
        out: dir.join("calib.toml"),
        dwell_frames: 5,
        depth_range_mm: (500.0, 2000.0),
        max_rms_mm: 1.5,
        model: ModelChoice::BSpline,
    };
    Guide::new(options, &camera()).unwrap()
}

fn started(dir: &Path) -> Guide {
    let mut g = guide(dir);
    g.command(GuideCommand::Start).unwrap();
    for _ in 0..8 {
        g.frame(&frame(None), 0).unwrap();
    }
    // Done needs a proposal from fingertips; set step 2 up as Done would.
    g.reference = median(&g.samples).unwrap();
    g.step = Step::Targets;
    g.dwell.lift = true;
    g
}

#[test]
fn a_still_hand_is_a_hold_and_the_next_target_waits_for_a_lift() {
    let dir = tempfile::tempdir().unwrap();
    let mut g = started(dir.path());
    assert_eq!(g.shown(), Some((0, (0.0, 5.0))));
    g.frame(&frame(None), 0).unwrap();
    // Coming down (moving), then still for the dwell.
    g.frame(&frame(Some((0, 0))), 0).unwrap();
    g.frame(&frame(Some((5, 5))), 0).unwrap();
    for _ in 0..6 {
        g.frame(&frame(Some((10, 10))), 0).unwrap();
    }
    assert_eq!(g.holds.len(), 1, "{}", g.message);
    let h = g.holds[0];
    assert_eq!((h.frame_start, h.frame_end), (12, 16));
    assert_eq!(g.shown(), Some((1, (10.0, 5.0))));
    // Still on the old target: not a hold of the new one.
    for _ in 0..10 {
        g.frame(&frame(Some((10, 10))), 0).unwrap();
    }
    assert_eq!(g.holds.len(), 1);
    g.frame(&frame(None), 0).unwrap();
    for _ in 0..6 {
        g.frame(&frame(Some((3, 3))), 0).unwrap();
    }
    assert_eq!(g.holds.len(), 2);
    // Undo takes the last hold back.
    g.command(GuideCommand::Undo).unwrap();
    assert_eq!(g.holds.len(), 1);
    assert_eq!(g.shown(), Some((1, (10.0, 5.0))));
}

#[test]
fn a_moved_horizon_is_what_the_fit_and_the_refit_use() {
    let dir = tempfile::tempdir().unwrap();
    let mut g = started(dir.path());
    let moved = GuideCommand::Horizon {
        line: [12.5, 13.5],
        rows: 7,
    };
    assert!(g.command(moved).is_err(), "nothing proposed yet");
    g.proposed = Some(([[0.0, 10.0], [39.0, 11.0]], 5));
    assert!(!g.refit_command().contains("--horizon"));
    g.command(moved).unwrap();
    let view = g.view();
    assert!(view.horizon_moved);
    assert_eq!(view.proposed, Some(([[0.0, 12.5], [39.0, 13.5]], 7)));
    assert!(
        g.refit_command()
            .ends_with(" --horizon 0,12.5,39,13.5 --zone-rows 7 --out FILE"),
        "{}",
        g.refit_command()
    );
    g.step = Step::Fitting;
    let job = g.fit_job().unwrap();
    assert_eq!(job.horizon, Some(([(0.0, 12.5), (39.0, 13.5)], 7)));
    assert!(g.command(moved).is_err(), "not while fitting");
    // Moved after the fit: fitted again.
    g.step = Step::Fitted;
    g.command(GuideCommand::Horizon {
        line: [14.0, 15.0],
        rows: 8,
    })
    .unwrap();
    assert_eq!(g.step(), Step::Fitting);
    let job = g.fit_job().unwrap();
    assert_eq!(job.horizon, Some(([(0.0, 14.0), (39.0, 15.0)], 8)));
    let mut surface = guide_of(dir.path(), GuideMethod::Surface);
    surface.step = Step::Targets;
    surface.proposed = Some(([[0.0, 10.0], [39.0, 11.0]], 5));
    assert!(
        surface.command(moved).is_err(),
        "the surface method has no L"
    );
}

#[test]
fn a_touch_that_lifts_early_is_refused_as_too_short() {
    let dir = tempfile::tempdir().unwrap();
    let mut g = started(dir.path());
    g.frame(&frame(None), 0).unwrap();
    for _ in 0..4 {
        g.frame(&frame(Some((10, 10))), 0).unwrap();
    }
    g.frame(&frame(None), 0).unwrap();
    assert!(g.holds.is_empty());
    assert!(g.message.starts_with("too short"), "{}", g.message);
}

#[test]
fn nothing_is_saved_before_a_fit_and_commands_out_of_turn_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut g = guide(dir.path());
    assert!(g.command(GuideCommand::Save).is_err());
    assert_eq!(g.take_saved(), None, "nothing saved: no touch feedback");
    assert!(g.command(GuideCommand::Done).is_err());
    g.command(GuideCommand::Start).unwrap();
    assert!(g.command(GuideCommand::Start).is_err());
    // Undo in step 1: the session is discarded.
    g.command(GuideCommand::Undo).unwrap();
    assert_eq!(g.step(), Step::Idle);
    assert!(!g.files().recording.exists());
}

#[test]
fn surface_step_1_records_the_empty_surface_then_step_2_follows() {
    let dir = tempfile::tempdir().unwrap();
    let mut g = guide_of(dir.path(), GuideMethod::Surface);
    g.command(GuideCommand::Start).unwrap();
    for _ in 0..29 {
        g.frame(&frame(None), 0).unwrap();
    }
    assert_eq!(g.step(), Step::Surface);
    // It ends by itself, not by Done.
    assert!(g.command(GuideCommand::Done).is_err());
    g.frame(&frame(None), 0).unwrap();
    assert_eq!(g.step(), Step::Targets, "{}", g.message);
    assert_eq!(g.reference, frame(None));
    // Then the targets as for the lateral method.
    g.frame(&frame(None), 0).unwrap();
    for _ in 0..6 {
        g.frame(&frame(Some((10, 10))), 0).unwrap();
    }
    assert_eq!(g.holds.len(), 1, "{}", g.message);
    assert_eq!(
        g.refit_command(),
        format!(
            "omnisurf calibrate --mode surface --source replay:{} --targets {} \
             --empty-frames 30 --out FILE",
            g.files().recording.display(),
            g.files().targets.display()
        )
    );
}

#[test]
fn session_files_sit_beside_the_calibration_file() {
    let f = SessionFiles::of(Path::new("/x/wall.toml"));
    assert_eq!(f.recording, Path::new("/x/wall-session"));
    assert_eq!(f.targets, Path::new("/x/wall-targets.csv"));
}

/// The fit the guide makes is the one it tells to refit with.
#[test]
fn a_surface_guide_fits_and_says_the_model_and_e_it_was_given() {
    let dir = tempfile::tempdir().unwrap();
    let mut g = guide_of(dir.path(), GuideMethod::Surface);
    g.options.max_rms_mm = 2.5;
    g.options.model = ModelChoice::Background;
    assert!(
        g.refit_command()
            .ends_with("--empty-frames 30 --max-rms 2.5 --model background --out FILE"),
        "{}",
        g.refit_command()
    );
    g.empty_fit = EmptyFitState::Wanted;
    let job = g.fit_job().unwrap();
    let options = job.surface_options();
    assert_eq!(
        (options.fit.max_rms_mm, options.model),
        (2.5, ModelChoice::Background)
    );
}

#[test]
fn fewer_than_five_targets_are_refused() {
    let options = GuideOptions {
        method: GuideMethod::Lateral,
        empty_frames: 30,
        targets: vec![(0.0, 0.0); 4],
        out: "c.toml".into(),
        dwell_frames: 5,
        depth_range_mm: (500.0, 2000.0),
        max_rms_mm: 1.5,
        model: ModelChoice::BSpline,
    };
    assert!(Guide::new(options, &camera()).is_err());
}
