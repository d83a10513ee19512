//! One randomised lateral rig: calibrated as a user would, then scored
//! (TR-459's sensitivity protocol and a randomised session).

use super::*;
use crate::error::EvalError;

/// The sensitivity protocol of TR-459 on a randomised rig: at each of 16
/// points (a 4x4 grid at 20–80 % of the workspace) the finger comes down
/// to 19 mm and is held 10 frames at each height of
/// `SENSITIVITY_HEIGHTS_MM`, from the highest down, 3 frames between
/// heights, then leaves.
fn sensitivity_session(r: &RandomRig, seed: u64) -> SimScenario {
    omnisurf_sim::random::random_sensitivity(r, &SENSITIVITY_HEIGHTS_MM, seed)
}

/// Runs one lateral rig.
pub(super) fn lateral_rig_outcome(
    index: usize,
    seed: u64,
    out: &Path,
    keep: bool,
    without: &[&str],
) -> RigOutcome {
    let t0 = Instant::now();
    let r = random_lateral_rig(seed).without(without);
    let mut o = RigOutcome {
        kind: "lateral".into(),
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
        let scen = random_lateral_calibration(&r, EMPTY_FRAMES, seed ^ 0xCA1);
        let targets = replay_targets(&scen.targets);
        let workspace = workspace_uv(&r);
        calibration_picture(&scen, &out.join("pictures"), &format!("lateral-{index}"))?;
        // The user measures the workspace's nearest and farthest distances.
        let depth_range = r.rig.depth_range_mm;
        let calibrate = |frames: &mut dyn Frames| -> Result<_, EvalError> {
            let p = propose_horizon(frames, depth_range)?;
            let options = LateralOptions {
                horizon: p.line,
                zone_rows: p.rows,
                depth_range_mm: depth_range,
                workspace_uv: Some(workspace.clone()),
                ..LateralOptions::default()
            };
            calibrate_lateral(frames, &targets, &options).map_err(EvalError::from)
        };
        let cal = if keep {
            let dir = out.join(format!("lateral-{index}"));
            keep_recording(&scen, &targets, &workspace, &dir)?;
            std::fs::write(
                dir.join("depth_range.txt"),
                format!("{:.0},{:.0}\n", depth_range.0, depth_range.1),
            )?;
            let mut frames = omnisurf_replay::Recording::open(&dir.join("rec"))?;
            calibrate(&mut frames)
        } else {
            calibrate(&mut Rendered::new(&scen))
        };
        o.calibration_seconds = t0.elapsed().as_secs_f64();
        let (calib, _, report) = cal.map_err(|e| e.context("calibration"))?;
        o.calibrated = true;
        o.calibration = Some(format!(
            "plane {} of {} samples; H from {} of {} targets, RMS {:.2} px; Q {} vertices",
            report.plane_inliers,
            report.plane_samples,
            report.targets_used,
            report.targets_given,
            report.homography_rms_px,
            report.workspace_vertices
        ));
        o.figures.insert(
            "calibration H RMS px".into(),
            f64::from(report.homography_rms_px),
        );
        let release_mm = calib.blobs.release_height_mm;
        let pipeline =
            Pipeline::new(calib, 0).map_err(|e| EvalError::from(e).context("session"))?;
        let pictures = out.join("pictures").join(format!("lateral-{index}"));
        std::fs::create_dir_all(&pictures)?;
        // Localisation: 9 targets held (3x3 at 10-90 % of the workspace).
        let loc = omnisurf_sim::random::random_targets(&r, 3, 3, seed ^ 0x10C);
        let mut loc = from_sim("targets", loc);
        let ev = events_of(&mut loc, &pipeline)?;
        let l = localisation(&mut loc, &ev, &pictures)?;
        if l.error_px.n > 0 {
            o.figures
                .insert("localisation error px".into(), l.error_px.mean);
        }
        // Sensitivity.
        let sens = sensitivity_session(&r, seed ^ 0x5E7);
        let mut sens = from_sim("sensitivity", sens);
        let ev = events_of(&mut sens, &pipeline)?;
        let s = sensitivity(&sens, &ev);
        o.figures.insert("sensitivity mm".into(), s.s_mm.mean);
        // The randomised session.
        let (session, parts) = random_session(&r, SESSION_S, seed ^ 0x5E5);
        let mut host = from_sim("session", session.clone());
        let ev = events_of(&mut host, &pipeline)?;
        let match_px = 40.0 / r.rig.display.mm_per_px;
        let e = episodes(&host, &ev, match_px);
        o.figures.insert("episode F1".into(), e.f1);
        if e.start_latency_frames.n > 0 {
            o.figures
                .insert("start latency frames".into(), e.start_latency_frames.mean);
        }
        // Hovering: touches started during the hover parts.
        let (mut hover_frames, mut hover_starts) = (0u32, 0usize);
        for p in parts.iter().filter(|p| p.kind == PartKind::Hover) {
            hover_frames += p.frames.1 - p.frames.0 + 1;
            hover_starts += tracks(&ev)
                .iter()
                .filter(|t| t.first >= p.frames.0 && t.first <= p.frames.1)
                .count();
        }
        if hover_frames > 0 {
            o.figures.insert(
                "false touches per min hovering".into(),
                hover_starts as f64 / (f64::from(hover_frames) / 30.0 / 60.0),
            );
        }
        if let Some(rel) = release_frames(&session, &ev, release_mm, r.rig.display.mm_per_px) {
            o.figures.insert("release frames".into(), rel);
        }
        if let Some(t) = separate_taps(&session, &parts, &ev, r.rig.display.mm_per_px) {
            o.figures.insert("taps 120/min 1-2 cm separate".into(), t);
        }
        crate::eval::tracks_picture(&host, &ev).save(&pictures.join("tracks.png"))?;
        Ok(())
    })();
    if let Err(e) = result {
        o.failure = Some(e.to_string());
    }
    o.seconds = t0.elapsed().as_secs_f64();
    o
}

/// Mean frames from a finger rising above the release height to the end
/// of its touch: for every touch that ends, the finger nearest its last
/// position, and the last frame before the end at which it rose above the
/// release height (0 for a touch that ends while its finger is on its way
/// up, at most two frames before it passes the release height).
fn release_frames(
    scen: &SimScenario,
    events: &[TouchEvent],
    release_mm: f32,
    mm_per_px: f32,
) -> Option<f64> {
    let mut last_pos: BTreeMap<u16, (f32, f32)> = BTreeMap::new();
    let mut lat = Vec::new();
    for e in events {
        match e.phase {
            Phase::Start | Phase::Move => {
                last_pos.insert(e.id, (e.u, e.v));
            }
            Phase::End | Phase::Cancel => {
                let Some((u, v)) = last_pos.remove(&e.id) else {
                    continue;
                };
                let end = e.frame;
                // The finger nearest the touch's last position at the end.
                let truth = scen.truth(end);
                let Some(f) = truth
                    .contacts
                    .iter()
                    .map(|c| ((c.u - u).hypot(c.v - v) * mm_per_px, c.finger))
                    .filter(|(d, _)| *d <= 60.0)
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .map(|(_, f)| f)
                else {
                    continue;
                };
                let height = |k: u32| {
                    scen.truth(k)
                        .contacts
                        .iter()
                        .find(|c| c.finger == f)
                        .map(|c| c.height_mm)
                };
                // Whether it rose above the release height at frame `k`.
                let rose_at = |k: u32| {
                    k > 0
                        && height(k).is_some_and(|h| h > release_mm)
                        && height(k - 1).is_some_and(|h| h <= release_mm)
                };
                // Ended on its way up, a frame or two before it passed the
                // release height: on time, not frames after the lift before.
                if (end + 1..=end + 2).any(rose_at) {
                    lat.push(0.0);
                    continue;
                }
                // Walk back to the frame where it rose above the release height.
                let rise = (end.saturating_sub(89)..=end)
                    .rev()
                    .take_while(|&k| height(k).is_some())
                    .find(|&k| rose_at(k));
                if let Some(rise) = rise {
                    lat.push(f64::from(end) - f64::from(rise));
                }
            }
        }
    }
    (!lat.is_empty()).then(|| lat.iter().sum::<f64>() / lat.len() as f64)
}
