//! Guided lateral calibrations played by a simulated user, in the browser and the terminal.

use super::*;

/// The whole guided calibration through the real server and a real
/// browser, the user played by the simulator: the console shows each
/// target, the simulated finger touches the surface point the simulator's
/// true display mapping puts there, and the saved calibration must map the
/// camera's view of every display point back to it within 1 px RMS. The
/// saved recording and targets CSV refitted by `omnisurf calibrate` must
/// give the same file, byte for byte.
#[test]
fn a_browser_guides_a_lateral_calibration_played_by_a_simulated_user() {
    let work = tempfile::tempdir().unwrap();
    let (c, browser, out, targets, trace) = guided_by_a_simulated_user(work.path(), "wall");
    // No touches before the calibration is saved, and the display says so.
    let says = |message: &str| {
        format!(
            "return window.omnisurf.state.method === null \
             && window.omnisurf.displayMessage === {}",
            json!(message)
        )
    };
    browser.until(
        &says("being calibrated: touches show here once the calibration is saved"),
        "the display: being calibrated",
    );
    // Out of turn: the button is off, and the server refuses it anyway.
    assert_eq!(
        browser.script("return document.getElementById('cal-save').disabled"),
        Value::Bool(true)
    );
    assert_eq!(
        status_of(
            c.addr,
            "POST",
            "/api/calibrate",
            &[JSON],
            r#"{"cmd":"save"}"#
        ),
        409
    );
    assert_eq!(
        status_of(
            c.addr,
            "POST",
            "/api/calibrate",
            &[JSON],
            r#"{"cmd":"save","out":"/tmp/x.toml"}"#
        ),
        400,
        "no message names a file"
    );
    trace_the_surface(&browser, trace);
    browser.click("#cal-targets");
    browser.until_within(
        "const g = window.omnisurf.state.guide; return g.held === 2 && g.dwell > 0.4 \
         && document.fullscreenElement === document.getElementById('targets')",
        "target 3 being held, full screen",
        120,
    );
    let dir = screenshot_dir();
    browser.screenshot(&dir.join("calibration-target.png"));
    browser.until_within(
        "return window.omnisurf.state.guide.step === 'fitted'",
        "all targets held and fitted",
        600,
    );
    browser.script("document.exitFullscreen(); return true");
    browser.until(
        "return document.fullscreenElement === null",
        "back from full screen",
    );
    let guide = browser.script("return window.omnisurf.state.guide");
    let fit = &guide["fit"];
    assert_eq!(fit["checks"].as_array().unwrap().len(), targets, "{guide}");
    assert!(fit["homography_rms_px"].as_f64().unwrap() < 2.0, "{guide}");
    browser.until(
        "return document.querySelectorAll('#guide-checks tbody tr').length === 13",
        "the residual of each target shown",
    );
    browser.until(
        &says("fitted, not saved yet: Save to see touches here"),
        "the display: fitted, not saved",
    );
    browser.screenshot(&dir.join("calibration-fit.png"));
    browser.click("#cal-save");
    browser.until(
        "return window.omnisurf.state.guide.step === 'saved'",
        "saved",
    );
    let saved = browser.script("return window.omnisurf.state.guide.saved");
    assert_eq!(
        saved,
        json!(["wall.toml", "wall-session", "wall-targets.csv"]),
        "only names reach the page"
    );
    // The console detects with the calibration just saved: the simulated
    // user touches the targets again, and the display shows each touch,
    // with its id, where the finger is.
    browser.until(
        "const s = window.omnisurf.state; return s.method === 'lateral' \
         && window.omnisurf.displayMessage === null \
         && s.guide.message.endsWith('touches show on the display with it now')",
        "the saved calibration taken",
    );
    let (scenario, _, _) = simulated_user();
    let truth: Vec<[f32; 2]> = scenario.targets.iter().map(|t| [t.u, t.v]).collect();
    let near = format!(
        "const truth = {}; const s = window.omnisurf.state; \
         const on = (t) => {{ const [u, v] = t.trail[t.trail.length - 1]; \
           return truth.some(([x, y]) => Math.hypot(u - x, v - y) < 4); }}; \
         const t = s.touches.find(on); \
         return t === undefined ? null : [t.id, t.trail[t.trail.length - 1], s.detected, \
           window.omnisurf.touchIds.includes(t.id), document.getElementById('touch-list').innerText];",
        json!(truth)
    );
    let deadline = Instant::now() + Duration::from_secs(60);
    let touch = loop {
        let found = browser.script(&near);
        if !found.is_null() {
            break found;
        }
        assert!(
            Instant::now() < deadline,
            "no touch on a target after the save: {}",
            browser.script("return window.omnisurf.state")
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    eprintln!("after the save, a touch on a target: {touch}");
    let id = touch[0].as_u64().unwrap();
    assert!(touch[2].as_u64().unwrap() > 0, "frames detected: {touch}");
    assert_eq!(touch[3], Value::Bool(true), "the page drew touch {id}");
    assert!(
        touch[4].as_str().unwrap().contains(&format!("touch {id}:")),
        "the touch list names it: {touch}"
    );
    browser.screenshot(&dir.join("calibration-feedback.png"));

    let rms = grid_rms(&out, work.path());
    eprintln!(
        "guided lateral calibration (browser): touches on the grid {rms:.3} px RMS from the truth"
    );
    assert!(rms <= 1.0, "touches {rms:.3} px RMS from the truth");

    assert_refits_the_same(&out, work.path(), "wall", "lateral");
}

/// The horizon L and the zone's top edge, proposed after step 1 of the
/// lateral guided calibration, dragged on the live picture with the mouse
/// (WebDriver pointer actions: the page's own pointer handlers) and moved
/// with the arrow keys: the console's state follows, the live picture's
/// zone is drawn again, a row outside the image is refused saying why, and
/// the fit uses the moved L and τh: the offline refit given them as
/// `--horizon` and `--zone-rows` gives the same file.
#[test]
fn a_browser_drags_the_horizon_and_the_fit_uses_it() {
    let work = tempfile::tempdir().unwrap();
    let (c, browser, out, _, trace) = guided_by_a_simulated_user(work.path(), "dragged");
    // Before step 1 proposes it there is no L to move.
    let early = r#"{"cmd":"horizon","v":[100,100],"rows":20}"#;
    let (status, said) = http(c.addr, "POST", "/api/calibrate", &[JSON], early.as_bytes());
    assert_eq!(status, 409, "{}", String::from_utf8_lossy(&said));
    trace_the_surface(&browser, trace);
    // The simulated user holds the targets at once: L is moved after the
    // fit, which is then made again each time.
    let fitted = "const g = window.omnisurf.state.guide; return g.step === 'fitted' \
                  && window.omnisurf.horizon !== null && !window.omnisurf.horizon.dragging";
    browser.until_within(fitted, "all targets held and fitted", 600);
    let proposed = browser.script("return window.omnisurf.state.guide.proposed");
    let row = |p: &Value, end: usize| p[0][end][1].as_f64().unwrap();
    let (v0, v1, rows) = (
        row(&proposed, 0),
        row(&proposed, 1),
        proposed[1].as_u64().unwrap(),
    );
    // Where L and the zone's top edge cross the picture's middle column,
    // viewport CSS pixels, and the CSS pixels of one image row.
    let place = browser.script(
        "const c = document.getElementById('horizon'); c.scrollIntoView({block: 'center'});\
         const r = c.getBoundingClientRect();\
         return [r.left + r.width / 2, r.top, r.height / c.height, c.height];",
    );
    let num = |i: usize| place[i].as_f64().unwrap();
    let (x, top, per_row, height) = (num(0), num(1), num(2), num(3));
    let on_l = v0 + (v1 - v0) * 0.5;
    let screen = |r: f64| top + (r + 0.5) * per_row;
    let now_is = |v0: f64, rows: u64| {
        format!(
            "const g = window.omnisurf.state.guide; return g.step === 'fitted' && g.horizon_moved \
             && Math.abs(g.proposed[0][0][1] - {v0}) < 1e-3 && g.proposed[1] === {rows}"
        )
    };
    // L down 4 rows (towards the surface side, so no touch leaves the zone).
    browser.drag((x, screen(on_l)), (x, screen(on_l + 4.0)));
    browser.until_within(&now_is(v0 + 4.0, rows), "L 4 rows down, fitted again", 120);
    // The zone's dashed top edge up 6 rows: τh 6 rows more.
    let edge = on_l + 4.0 - rows as f64;
    browser.drag((x, screen(edge)), (x, screen(edge - 6.0)));
    browser.until_within(&now_is(v0 + 4.0, rows + 6), "τh 6 rows more", 120);
    // The keyboard: the picture focused, up moves L a row, Shift and down
    // takes a row off the zone.
    browser.script("document.getElementById('horizon').focus(); return true");
    browser.keys(&[&["\u{E013}"]]);
    browser.until_within(&now_is(v0 + 3.0, rows + 6), "L a row up", 120);
    browser.keys(&[&["\u{E008}", "\u{E015}"]]);
    let (v0, v1, rows) = (v0 + 3.0, v1 + 3.0, rows + 5);
    browser.until_within(&now_is(v0, rows), "τh a row less", 120);
    assert!(
        (row(
            &browser.script("return window.omnisurf.state.guide.proposed"),
            1
        ) - v1)
            .abs()
            < 1e-3
    );
    // The live picture was drawn again with the zone where L now is.
    browser.until(
        "const s = window.omnisurf.state; return s.zone_changes >= 5 \
         && window.omnisurf.lastZone === s.zone_changes",
        "the live picture's zone follows L",
    );
    let figures = browser.script("return document.getElementById('guide-figures').innerText");
    assert!(
        figures.as_str().unwrap().contains("moved on the page"),
        "the fit says it used the moved L: {figures}"
    );
    browser.screenshot(&screenshot_dir().join("calibration-horizon.png"));
    // Outside the image: refused, saying why, and L stays.
    let last = height - 1.0;
    for (body, reason) in [
        (
            format!(r#"{{"cmd":"horizon","v":[{v0},{height}],"rows":{rows}}}"#),
            format!("row {height} of L is outside the image: rows 0 to {last}"),
        ),
        (
            format!(r#"{{"cmd":"horizon","v":[-3,{v1}],"rows":{rows}}}"#),
            format!("row -3 of L is outside the image: rows 0 to {last}"),
        ),
        (
            format!(r#"{{"cmd":"horizon","v":[{v0},{v1}],"rows":0}}"#),
            format!("`rows` (τh) must be a whole number of rows from 1 to {height}"),
        ),
    ] {
        let (status, said) = http(c.addr, "POST", "/api/calibrate", &[JSON], body.as_bytes());
        assert_eq!(
            (status, String::from_utf8_lossy(&said).into_owned()),
            (400, reason),
            "{body}"
        );
    }
    let (_, state) = http(c.addr, "GET", "/api/state", &[], b"");
    let state: Value = serde_json::from_slice(&state).unwrap();
    assert_eq!(state["guide"]["proposed"][1], rows, "{state}");
    assert_eq!(state["guide"]["step"], "fitted", "{state}");
    browser.click("#cal-save");
    browser.until(
        "return window.omnisurf.state.guide.step === 'saved'",
        "saved",
    );
    // As the console has them (f32, written as they parse back).
    let (_, state) = http(c.addr, "GET", "/api/state", &[], b"");
    let state: Value = serde_json::from_slice(&state).unwrap();
    let p = &state["guide"]["proposed"];
    let end = |k: usize, i: usize| p[0][k][i].as_f64().unwrap() as f32;
    let horizon = format!("{},{},{},{}", end(0, 0), end(0, 1), end(1, 0), end(1, 1));
    assert_refits_the_same_with(
        &out,
        work.path(),
        "dragged",
        "lateral",
        &[
            &format!("--horizon={horizon}"),
            &format!("--zone-rows={rows}"),
        ],
    );
}

/// A console guiding the lateral calibration that the simulated user
/// plays ([`simulated_user`]) to `work/NAME.toml`, and a browser showing
/// its guide, not started: the console, the browser, the file, the
/// number of targets and the frames of the fingertip trace.
pub(crate) fn guided_by_a_simulated_user(
    work: &Path,
    name: &str,
) -> (Console, Browser, PathBuf, usize, u32) {
    let (scenario, targets_at, trace) = simulated_user();
    let out = work.join(format!("{name}.toml"));
    let (c, browser) = guided_console(
        "calibration-wall",
        "lateral",
        &targets_at,
        &scenario.display,
        &out,
    );
    (c, browser, out, scenario.targets.len(), trace)
}

/// A console guiding the calibration (`--mode MODE`) of the `sim:`
/// `scenario` played by the simulated user, its targets `targets_at` on
/// its `display`, to `out`, and a browser showing its guide, not started.
pub(crate) fn guided_console(
    scenario: &str,
    mode: &str,
    targets_at: &str,
    display: &omnisurf_runtime::scenarios::DisplayInfo,
    out: &Path,
) -> (Console, Browser) {
    let c = console(&[
        "--source",
        &format!("sim:{scenario}"),
        "--sim-user",
        "--mode",
        mode,
        "--out",
        out.to_str().unwrap(),
        "--targets-at",
        targets_at,
        "--display",
        &format!("{}x{}", display.width_px, display.height_px),
        "--listen",
        "127.0.0.1:0",
    ]);
    let browser = Browser::start();
    browser.call("POST", "/url", Some(json!({"url": c.url})));
    browser.until(
        &format!(
            "const s = window.omnisurf.state; \
             return s !== null && s.guide.step === 'idle' && s.guide.method === '{mode}'"
        ),
        "the page shows the guide",
    );
    (c, browser)
}

/// Step 1 of the lateral guide: Start, the `trace` frames of the
/// fingertip trace recorded, Done; then step 2 with L drawn.
pub(crate) fn trace_the_surface(browser: &Browser, trace: u32) {
    browser.click("#cal-start");
    browser.until_within(
        &format!("return window.omnisurf.state.guide.frames > {}", trace + 5),
        "step 1: the fingertip trace recorded",
        300,
    );
    browser.click("#cal-done");
    // Done proposes L and τh from the whole recording so far: slow on a
    // loaded machine.
    browser.until_within(
        "return window.omnisurf.state.guide.step === 'targets' && window.omnisurf.horizon !== null",
        "step 2, L drawn over the picture",
        120,
    );
}

/// How far (RMS, display pixels) the touches `omnisurf run` reports with
/// the calibration `calib` are from where the simulated finger touched,
/// while it holds each of the 160 points of the grid scenario (16 x 10 over
/// the display, TR-459 experiment 1).
pub(crate) fn grid_rms(calib: &Path, work: &Path) -> f64 {
    let grid = omnisurf_runtime::scenarios::lateral("grid", 1, 20.0).unwrap();
    touches_rms(calib, "sim:grid", &grid.targets, work)
}

/// The offline refit (`omnisurf calibrate --mode MODE`) of the saved
/// recording and targets gives the same file.
pub(crate) fn assert_refits_the_same(out: &Path, work: &Path, name: &str, mode: &str) {
    assert_refits_the_same_with(out, work, name, mode, &[]);
}

/// [`assert_refits_the_same`], the offline command given `extra` too.
pub(crate) fn assert_refits_the_same_with(
    out: &Path,
    work: &Path,
    name: &str,
    mode: &str,
    extra: &[&str],
) {
    let refit = work.join("refit.toml");
    let offline = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args(["calibrate", "--mode", mode, "--source"])
        .arg(format!(
            "replay:{}",
            work.join(format!("{name}-session")).display()
        ))
        .arg("--targets")
        .arg(work.join(format!("{name}-targets.csv")))
        .args(extra)
        .arg("--out")
        .arg(&refit)
        .output()
        .unwrap();
    assert!(
        offline.status.success(),
        "{}",
        String::from_utf8_lossy(&offline.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(&refit).unwrap(),
        std::fs::read_to_string(out).unwrap(),
        "the offline refit differs"
    );
}

/// The scenario the simulated user plays, its targets as `--targets-at`
/// and the frames of its fingertip trace (step 1).
pub(crate) fn simulated_user() -> (omnisurf_runtime::scenarios::Scenario, String, u32) {
    let scenario = omnisurf_runtime::scenarios::lateral("calibration-wall", 1, 20.0).unwrap();
    let at: Vec<String> = scenario
        .targets
        .iter()
        .map(|t| format!("{},{}", t.u, t.v))
        .collect();
    let trace = scenario.targets[0].frame_start - 12;
    (scenario, at.join(";"), trace)
}

/// The same calibration in terminal mode: prompts on stdout, Enter on stdin.
#[test]
fn the_terminal_guides_a_lateral_calibration_played_by_a_simulated_user() {
    let (_, targets_at, trace) = simulated_user();
    let work = tempfile::tempdir().unwrap();
    let out = work.path().join("desk.toml");
    let mut entered_done = false;
    let said = terminal_calibration(
        "lateral",
        "sim:calibration-wall",
        &targets_at,
        &out,
        |line, stdin| {
            if let Some(n) = line
                .strip_prefix("step 1: ")
                .and_then(|r| r.strip_suffix(" frames"))
                .and_then(|n| n.parse::<u32>().ok())
            {
                if n > trace + 5 && !entered_done {
                    stdin.write_all(b"\n").unwrap();
                    entered_done = true;
                }
            }
        },
    );
    assert!(said.contains("all targets held"), "{said}");
    assert!(said.contains("H residual"), "{said}");
    assert!(
        said.contains("refit offline with: omnisurf calibrate"),
        "{said}"
    );
    let rms = grid_rms(&out, work.path());
    eprintln!(
        "guided lateral calibration (terminal): touches on the grid {rms:.3} px RMS from the truth"
    );
    assert!(rms <= 1.0, "touches {rms:.3} px RMS from the truth");
    assert_refits_the_same(&out, work.path(), "desk", "lateral");
}
