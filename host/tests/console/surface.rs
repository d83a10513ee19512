//! Guided surface calibrations of a curved surface, and how near H is to the truth.

use super::*;

/// Judges a surface calibration of [`SURFACE_SCENARIO`] against the offline
/// calibration of the simulator's own recording of the scenario (its exact
/// hold frames): camera to display, they agree within 1 px RMS over the
/// display's grid of 160 points. Both calibrations' touches
/// on that grid (rendered to a recording first: `sim:` names only the
/// lateral grid) are measured against where the finger touched and printed:
/// the surface method does not reach the lateral one's 1 px there (3.5-3.8
/// px: the fingertip seen from above is found a few mm off the contact as
/// the hand's pose changes, and a touch that starts a frame earlier on its
/// way down carries the approach into the tracker), so that figure is
/// reported, not judged.
pub(crate) fn assert_surface_grid(calib: &Path, work: &Path, how: &str) {
    let rig =
        omnisurf_sim::surface_rig(omnisurf_sim::SurfaceKind::Curved, omnisurf_sim::View::Above);
    let grid = omnisurf_sim::grid_on(&rig, 1);
    let dir = work.join("grid-curved");
    omnisurf_sim::write_scenario(&grid, &dir).unwrap();
    let targets = omnisurf_runtime::scenarios::from_sim("grid-curved", grid).targets;
    let source = format!("replay:{}", dir.display());
    let rms = touches_rms(calib, &source, &targets, work);

    let own = work.join("own");
    omnisurf_runtime::scenarios::write_surface(SURFACE_SCENARIO, 1, 20.0, &own).unwrap();
    let offline = work.join("offline.toml");
    let calibrate = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args(["calibrate", "--mode", "surface", "--source"])
        .arg(format!("replay:{}", own.display()))
        .arg("--targets")
        .arg(own.join("targets.csv"))
        .arg("--out")
        .arg(&offline)
        .output()
        .unwrap();
    assert!(
        calibrate.status.success(),
        "{}",
        String::from_utf8_lossy(&calibrate.stderr)
    );
    let offline_rms = touches_rms(&offline, &source, &targets, work);
    let gap = homography_gap(calib, &offline, &targets);
    let truth = h_from_truth(calib, &rig, &targets);
    let offline_truth = h_from_truth(&offline, &rig, &targets);
    eprintln!("H from the truth over the grid: {truth:.3} px RMS (offline {offline_truth:.3} px)");
    eprintln!(
        "guided surface calibration, curved ({how}): {gap:.3} px RMS from the offline \
         calibration over the grid; touches on the grid {rms:.3} px RMS from the truth (the \
         offline calibration's {offline_rms:.3} px)"
    );
    assert!(
        gap <= 1.0,
        "{gap:.3} px RMS from the offline calibration over the grid"
    );
}

/// How far from the simulator's truth a surface calibration maps the
/// surface under each target, RMS display px: the true surface point of
/// each display point (the rig's display mapping and relief), seen by the
/// camera, through the calibration's surface frame and H. The surface
/// frame's xy stands for the fitted surface's nearest point (the point
/// lies on the surface, within the fit's error of the fitted one).
pub(crate) fn h_from_truth(
    calib: &Path,
    rig: &omnisurf_sim::Rig,
    targets: &[omnisurf_replay::Target],
) -> f64 {
    use nalgebra::{Matrix3, Vector3};
    let file = omnisurf_calib::calib_file::CalibrationFile::load(calib).unwrap();
    let s = file.sensor.into_iter().next().unwrap();
    let h = Matrix3::from_fn(|r, c| f64::from(s.homography.matrix[r][c]));
    let r = Matrix3::from_fn(|i, j| f64::from(s.to_surface.rotation[i][j]));
    let t = Vector3::from_fn(|i, _| f64::from(s.to_surface.translation[i]));
    let mut sum = 0.0;
    for target in targets {
        let (x, y) = rig.display.from_uv(target.u, target.v);
        let world = nalgebra::Vector3::new(x, y, rig.relief.height(x, y));
        let camera = rig.pose.world_to_camera(&world).cast::<f64>();
        let on = r * camera + t;
        let q = h * Vector3::new(on.x, on.y, 1.0);
        sum +=
            (q.x / q.z - f64::from(target.u)).powi(2) + (q.y / q.z - f64::from(target.v)).powi(2);
    }
    (sum / targets.len() as f64).sqrt()
}

/// How far apart two surface calibrations put the `targets`' display
/// points, RMS px: each target taken back through `b`'s H to its surface
/// and on to the camera, then forward through `a`'s surface frame and H
/// (the two fit their surface frames to different empty frames).
pub(crate) fn homography_gap(a: &Path, b: &Path, targets: &[omnisurf_replay::Target]) -> f64 {
    use nalgebra::{Matrix3, Vector3};
    let load = |p: &Path| {
        let file = omnisurf_calib::calib_file::CalibrationFile::load(p).unwrap();
        file.sensor.into_iter().next().unwrap()
    };
    let (a, b) = (load(a), load(b));
    let h = |s: &omnisurf_calib::calib_file::SensorCalibration| {
        Matrix3::from_fn(|r, c| f64::from(s.homography.matrix[r][c]))
    };
    let frame = |s: &omnisurf_calib::calib_file::SensorCalibration| {
        let r = Matrix3::from_fn(|i, j| f64::from(s.to_surface.rotation[i][j]));
        let t = Vector3::from_fn(|i, _| f64::from(s.to_surface.translation[i]));
        (r, t)
    };
    let ((ra, ta), (rb, tb)) = (frame(&a), frame(&b));
    let back = h(&b).try_inverse().unwrap();
    let mut sum = 0.0;
    for t in targets {
        let p = back * Vector3::new(f64::from(t.u), f64::from(t.v), 1.0);
        let camera = rb.transpose() * (Vector3::new(p.x / p.z, p.y / p.z, 0.0) - tb);
        let on_a = ra * camera + ta;
        let q = h(&a) * Vector3::new(on_a.x, on_a.y, 1.0);
        sum += (q.x / q.z - f64::from(t.u)).powi(2) + (q.y / q.z - f64::from(t.v)).powi(2);
    }
    (sum / targets.len() as f64).sqrt()
}

/// How far (RMS, display pixels) the touches `omnisurf run` reports on
/// `source` with the calibration `calib` are from the targets held.
pub(crate) fn touches_rms(
    calib: &Path,
    source: &str,
    targets: &[omnisurf_replay::Target],
    work: &Path,
) -> f64 {
    let events = work.join("grid.jsonl");
    let run = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args(["run", "--source", source, "--calib"])
        .arg(calib)
        .arg(format!("--sink=jsonl:{}", events.display()))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let touches: Vec<Value> = std::fs::read_to_string(&events)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .filter(|e: &Value| e["kind"] == "touch")
        .collect();
    let mut sum = 0.0;
    for t in targets {
        let held: Vec<(f64, f64)> = touches
            .iter()
            .filter(|e| {
                (t.frame_start..=t.frame_end).contains(&(e["frame"].as_u64().unwrap() as u32))
            })
            .map(|e| (e["u"].as_f64().unwrap(), e["v"].as_f64().unwrap()))
            .collect();
        assert!(
            !held.is_empty(),
            "no touch reported on grid point ({}, {})",
            t.u,
            t.v
        );
        let n = held.len() as f64;
        let (u, v) = held
            .iter()
            .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
        sum += (u - f64::from(t.u)).powi(2) + (v - f64::from(t.v)).powi(2);
    }
    (sum / targets.len() as f64).sqrt()
}

/// The curved surface the simulated user calibrates by the surface method:
/// 30 frames of it empty, then 9 targets held (a 3x3 grid at 15, 50 and
/// 85 % of its 600x440 display).
pub(crate) const SURFACE_SCENARIO: &str = "calibration-curved-above";

/// [`SURFACE_SCENARIO`]'s targets as `--targets-at`, and its display.
pub(crate) fn surface_user() -> (String, omnisurf_runtime::scenarios::DisplayInfo) {
    let sim = omnisurf_runtime::scenarios::surface(SURFACE_SCENARIO, 1, 20.0).unwrap();
    let scenario = omnisurf_runtime::scenarios::from_sim(SURFACE_SCENARIO, sim);
    let at: Vec<String> = scenario
        .targets
        .iter()
        .map(|t| format!("{},{}", t.u, t.v))
        .collect();
    (at.join(";"), scenario.display)
}

/// The guided calibration of a curved surface (surface method) through the
/// real server and a real browser, the user played by the simulator: step
/// 1 records the empty surface and its fit's error map is shown at once,
/// then the targets as for the lateral method. Judged on a 160-point grid
/// held on the same rig ([`assert_surface_grid`]), and the offline refit
/// gives the same file.
#[test]
fn a_browser_guides_a_surface_calibration_of_a_curved_surface() {
    let (targets_at, display) = surface_user();
    let work = tempfile::tempdir().unwrap();
    let out = work.path().join("curved.toml");
    let (_c, browser) = guided_console(SURFACE_SCENARIO, "surface", &targets_at, &display, &out);
    let text = browser.script("return document.getElementById('guide-steps').innerText");
    assert!(
        text.as_str().unwrap().contains("30 frames of it empty"),
        "{text}"
    );
    browser.click("#cal-start");
    // Step 1 ends by itself after the empty frames, and the empty surface's
    // fit is shown at once: its figures and its error map.
    browser.until_within(
        "const g = window.omnisurf.state.guide; return g.step === 'targets' && g.held === 0 \
         && g.picture !== null && window.omnisurf.fitPicture === g.picture \
         && document.getElementById('guide-fit-picture').width === 640",
        "step 2 after the empty surface, its fit shown",
        120,
    );
    let empty_fit = browser.script("return document.getElementById('guide-empty-fit').innerText");
    assert!(
        empty_fit
            .as_str()
            .unwrap()
            .contains("empty surface fit: RMS"),
        "{empty_fit}"
    );
    browser.screenshot(&screenshot_dir().join("calibration-surface-empty.png"));
    browser.click("#cal-targets");
    browser.until_within(
        "return window.omnisurf.state.guide.step === 'fitted'",
        "all targets held and fitted",
        600,
    );
    browser.script("document.exitFullscreen(); return true");
    let guide = browser.script("return window.omnisurf.state.guide");
    let fit = &guide["fit"];
    assert_eq!(fit["checks"].as_array().unwrap().len(), 9, "{guide}");
    assert!(fit["homography_rms_px"].as_f64().unwrap() < 2.0, "{guide}");
    browser.until(
        "return document.fullscreenElement === null \
         && document.querySelectorAll('#guide-checks tbody tr').length === 9",
        "the residual of each target shown",
    );
    let figures = browser.script("return document.getElementById('guide-figures').innerText");
    assert!(
        figures.as_str().unwrap().contains("surface fit: RMS"),
        "{figures}"
    );
    browser.screenshot(&screenshot_dir().join("calibration-surface-fit.png"));
    browser.click("#cal-save");
    browser.until(
        "return window.omnisurf.state.guide.step === 'saved'",
        "saved",
    );
    let saved = browser.script("return window.omnisurf.state.guide.saved");
    assert_eq!(
        saved,
        json!(["curved.toml", "curved-session", "curved-targets.csv"]),
        "only names reach the page"
    );

    assert_surface_grid(&out, work.path(), "browser");
    assert_refits_the_same(&out, work.path(), "curved", "surface");
}

/// The same surface calibration in terminal mode: step 1 ends by itself,
/// Enter saves.
#[test]
fn the_terminal_guides_a_surface_calibration_of_a_curved_surface() {
    let (targets_at, _) = surface_user();
    let work = tempfile::tempdir().unwrap();
    let out = work.path().join("bowl.toml");
    let said = terminal_calibration(
        "surface",
        &format!("sim:{SURFACE_SCENARIO}"),
        &targets_at,
        &out,
        |_, _| {},
    );
    assert!(said.contains("step 1: keep the surface clear"), "{said}");
    assert!(said.contains("  empty surface fit: RMS"), "{said}");
    assert!(said.contains("all targets held"), "{said}");
    assert!(said.contains("H residual"), "{said}");
    assert!(said.contains("surface fit: RMS"), "{said}");
    assert!(
        said.contains("refit offline with: omnisurf calibrate --mode surface"),
        "{said}"
    );
    assert_surface_grid(&out, work.path(), "terminal");
    assert_refits_the_same(&out, work.path(), "bowl", "surface");
}
