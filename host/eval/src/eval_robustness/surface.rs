//! One randomised surface rig: calibrated as a user would, then scored.

use super::*;
use crate::error::EvalError;

/// Runs one surface rig.
pub(super) fn surface_rig_outcome(
    kind: SurfaceKind,
    index: usize,
    seed: u64,
    out: &Path,
    keep: bool,
    without: &[&str],
) -> RigOutcome {
    let t0 = Instant::now();
    let r = random_surface_rig(kind, seed).without(without);
    let mut o = RigOutcome {
        kind: kind.name().into(),
        index,
        seed,
        description: r.description.clone(),
        calibrated: false,
        failure: None,
        calibration: None,
        figures: BTreeMap::new(),
        seconds: 0.0,
        calibration_seconds: 0.0,
    };
    let result = (|| -> Result<(), EvalError> {
        let scen = random_surface_calibration(&r, EMPTY_FRAMES, seed ^ 0xCA1);
        let targets = replay_targets(&scen.targets);
        let workspace = workspace_uv(&r);
        calibration_picture(
            &scen,
            &out.join("pictures"),
            &format!("{}-{index}", kind.name()),
        )?;
        let options = SurfaceOptions {
            workspace_uv: Some(workspace.clone()),
            ..SurfaceOptions::default()
        };
        let cal: Result<SurfaceCalibrated, EvalError> = if keep {
            let dir = out.join(format!("{}-{index}", kind.name()));
            keep_recording(&scen, &targets, &workspace, &dir)?;
            let mut frames = omnisurf_replay::Recording::open(&dir.join("rec"))?;
            calibrate_surface(&mut frames, &targets, &options).map_err(EvalError::from)
        } else {
            calibrate_surface(&mut Rendered::new(&scen), &targets, &options)
                .map_err(EvalError::from)
        };
        o.calibration_seconds = t0.elapsed().as_secs_f64();
        let cal = cal.map_err(|e| e.context("calibration"))?;
        o.calibrated = true;
        o.calibration = Some(cal.report.to_string().replace('\n', "; "));
        o.figures
            .insert("calibration fit RMS mm".into(), cal.report.fit_rms_mm);
        o.figures.insert(
            "calibration H RMS px".into(),
            f64::from(cal.report.homography_rms_px),
        );
        let (session, parts) = random_session(&r, SESSION_S, seed ^ 0x5E5);
        let mut events = Vec::new();
        let pictures = out.join("pictures");
        let counts = score_session(&r.rig, &cal, &session, Some(&pictures), &mut |_, ev| {
            events.extend_from_slice(ev)
        })
        .map_err(|e| e.context("session"))?;
        let row = counts.row(kind.name());
        o.figures.insert("F1 seen fingertips".into(), row.f1);
        o.figures
            .insert("hovers >= 10 mm called touch".into(), row.hover_false_rate);
        o.figures.insert("error mean mm".into(), row.error_mean_mm);
        o.figures.insert("episode F1".into(), row.episode_f1);
        if let Some(t) = separate_taps(&session, &parts, &events, r.rig.display.mm_per_px) {
            o.figures.insert("taps 120/min 1-2 cm separate".into(), t);
        }
        Ok(())
    })();
    if let Err(e) = result {
        o.failure = Some(e.to_string());
    }
    o.seconds = t0.elapsed().as_secs_f64();
    o
}
