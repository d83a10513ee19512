//! The live view: a recording paused and stepped, a fused surface, the cost.

use super::*;

/// The demo's recording (640x480, 150 frames with touches) and its
/// calibration, made in `work`: its `--source` and calibration file.
pub(crate) fn demo_recording(work: &Path) -> (String, PathBuf) {
    let demo = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args(["demo", "--out"])
        .arg(work)
        .output()
        .unwrap();
    assert!(
        demo.status.success(),
        "{}",
        String::from_utf8_lossy(&demo.stderr)
    );
    (
        format!("replay:{}", work.join("demo").display()),
        work.join("calib.toml"),
    )
}

/// A console on `source`, held at once so that the browser, started
/// next, sees the recording from its start.
pub(crate) fn paused_in_a_browser(source: &str, calib: &Path) -> (Console, Browser) {
    let c = console(&[
        "--source",
        source,
        "--calib",
        calib.to_str().unwrap(),
        "--listen",
        "127.0.0.1:0",
    ]);
    assert_eq!(
        status_of(
            c.addr,
            "POST",
            "/api/control",
            &[JSON],
            r#"{"cmd":"pause"}"#
        ),
        200
    );
    let browser = Browser::start();
    browser.call("POST", "/url", Some(json!({"url": c.url})));
    browser.until(
        "return window.omnisurf.state !== null && window.omnisurf.state.paused",
        "the page shows the recording paused",
    );
    (c, browser)
}

#[test]
fn a_browser_shows_the_live_view_and_steps_a_recording() {
    let work = tempfile::tempdir().unwrap();
    let (source, calib) = demo_recording(work.path());
    let (_console, browser) = paused_in_a_browser(&source, &calib);
    // Step by step to a touch with a trail: each step is exactly one frame
    // on, drawn, and still paused.
    // (Counted by frames read: the first step may read frame 0.)
    let mut read = browser
        .script("return window.omnisurf.state.frames")
        .as_u64()
        .unwrap();
    let with_trail = "return window.omnisurf.state.touches.some(t => t.trail.length >= 25)";
    let mut steps = 0;
    while browser.script(with_trail) != Value::Bool(true) {
        steps += 1;
        assert!(steps < 140, "no touch with a trail within {steps} steps");
        browser.click("#step");
        browser.until(
            &format!(
                "const s = window.omnisurf.state; \
                 return s.frames === {} && s.frame === s.frames - 1 && s.paused \
                 && window.omnisurf.lastPicture === s.frame",
                read + 1
            ),
            "one frame on, drawn, paused",
        );
        read += 1;
    }
    // The depth canvas holds a picture, not a blank.
    let distinct = browser.script(
        "const c = document.getElementById('depth');\
         const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;\
         const seen = new Set();\
         for (let i = 0; i < d.length; i += 4 * 97) seen.add(d[i] * 65536 + d[i+1] * 256 + d[i+2]);\
         return seen.size;",
    );
    assert!(
        distinct.as_u64().unwrap() > 20,
        "depth canvas: {distinct} colours"
    );
    let text = browser.script("return document.body.innerText");
    let text = text.as_str().unwrap();
    assert!(text.contains("recording, lateral calibration"), "{text}");
    assert!(
        text.contains("touch "),
        "the touch list names the touch: {text}"
    );
    let dir = screenshot_dir();
    browser.screenshot(&dir.join("live-view.png"));

    // The touch feedback view, as a projector's browser shows it.
    browser.click("#feedback");
    browser.until(
        "return document.fullscreenElement === document.getElementById('display')",
        "the touch view full screen",
    );
    browser.screenshot(&dir.join("feedback.png"));
    browser.script("document.exitFullscreen(); return true");
    browser.until(
        "return document.fullscreenElement === null",
        "back from full screen",
    );

    // Played to its end, the page says so.
    let shown = browser
        .script("return window.omnisurf.picturesShown")
        .as_u64()
        .unwrap();
    browser.click("#play");
    browser.until("return window.omnisurf.state.ended", "the recording ends");
    let played = browser
        .script("return window.omnisurf.picturesShown")
        .as_u64()
        .unwrap()
        - shown;
    assert!(played > 10, "only {played} pictures shown while playing");
    let state = browser.script("return window.omnisurf.state");
    assert_eq!(
        state["detected"], state["frames"],
        "every frame read went through the detector: {state}"
    );
    assert_eq!(state["unreadable"], 0, "{state}");
    let ids = browser
        .script("return window.omnisurf.touchIds.length")
        .as_u64()
        .unwrap();
    assert!(ids >= 2, "the demo's touches were shown: {ids}");
}

/// The simulator's two-sensor wall (the array `omnisurf eval fusion`
/// runs): both sensors calibrated, each from its own session, into one
/// file, and `n` fingers handed over from one sensor's area to the other's
/// recorded as each sensor saw them: the file and each sensor's `--source`.
pub(crate) fn two_sensor_wall(dir: &Path, n: usize) -> (PathBuf, Vec<String>) {
    use omnisurf_calib::calib_file::{CalibrationFile, SensorCalibration, VERSION};
    use omnisurf_runtime::scenarios;
    use omnisurf_sim::scenario as sim;
    let array = omnisurf_sim::SensorArray::two();
    let script = sim::crossings(&array, n, 17);
    let mut sensor = Vec::new();
    let mut sources = Vec::new();
    for (k, rig) in array.sensors.iter().enumerate() {
        let id = k as u8;
        let name = format!("calibration-{}", rig.name);
        let mut session = scenarios::from_sim(&name, sim::calibration(rig, 5 + k as u64));
        let unit = session.frames.camera().depth_unit_mm;
        let options = session.calibration_options();
        let (calib, plane, report) = omnisurf_calib::calibrate::calibrate_lateral(
            session.frames.as_mut(),
            &session.targets,
            &options,
        )
        .unwrap();
        let rms = report.homography_rms_px;
        let used = report.targets_used as u32;
        sensor.push(SensorCalibration::from_core(
            id, unit, &calib, plane, rms, used,
        ));
        let seen = script.seen_by(rig, id);
        let recording = dir.join(format!("seen-by-{}", rig.name));
        scenarios::write(&scenarios::from_sim(&seen.name.clone(), seen), &recording).unwrap();
        sources.push(format!("replay:{}", recording.display()));
    }
    let file = dir.join("wall.toml");
    CalibrationFile {
        version: VERSION,
        sensor,
    }
    .save(&file)
    .unwrap();
    (file, sources)
}

/// A fused surface of two sensors: the console takes one `--source` per
/// sensor of the calibration file, as `run` does, and shows each sensor's
/// live view side by side and the fused touches on the one display view;
/// a file of two sensors with one source, or `--out` with two sources
/// (the guide calibrates one sensor), are refused saying why.
#[test]
fn a_browser_shows_each_sensor_of_a_fused_surface_and_the_fused_touches() {
    let work = tempfile::tempdir().unwrap();
    let (calib, sources) = two_sensor_wall(work.path(), 3);
    let calib = calib.to_str().unwrap();
    let refused = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
            .arg("console")
            .args(args)
            .args(["--listen", "127.0.0.1:0"])
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let said = refused(&["--source", &sources[0], "--calib", calib]);
    assert!(
        said.contains("2 sensors calibrated for 1 --source: give one --source per sensor"),
        "{said}"
    );
    let said = refused(&[
        "--source",
        &sources[0],
        "--source",
        &sources[1],
        "--out",
        "x.toml",
    ]);
    assert!(
        said.contains("the guided calibration calibrates one sensor, and 2 --source"),
        "{said}"
    );

    let c = console(&[
        "--source",
        &sources[0],
        "--source",
        &sources[1],
        "--calib",
        calib,
        "--display",
        "2048x640",
        "--listen",
        "127.0.0.1:0",
    ]);
    let pause = r#"{"cmd":"pause"}"#;
    assert_eq!(
        status_of(c.addr, "POST", "/api/control", &[JSON], pause),
        200
    );
    let (status, _) = http(c.addr, "GET", "/api/frame.png?sensor=2", &[], b"");
    assert_eq!(status, 400, "there is no third sensor");
    let browser = Browser::start();
    browser.call("POST", "/url", Some(json!({"url": c.url})));
    browser.until(
        "const s = window.omnisurf.state; return s !== null && s.paused && s.sensors.length === 2 \
         && document.getElementById('depth-1') !== null",
        "the page shows two sensors",
    );
    // Played until a finger is down and has crossed into the second
    // sensor's area (the touch's best sensor is then 1), then held there.
    browser.click("#play");
    browser.until_within(
        "const s = window.omnisurf.state; \
         return s.touches.some(t => t.sensor === 1 && t.trail.length >= 20)",
        "a fused touch seen best by the second sensor",
        120,
    );
    browser.click("#pause");
    browser.until(
        "const s = window.omnisurf.state, o = window.omnisurf; \
         return s.paused && s.sensors.every((k, i) => k.picture !== null \
           && o.lastPictures[i] === k.picture)",
        "both sensors' pictures shown, paused",
    );
    browser.screenshot(&screenshot_dir().join("fused-view.png"));
    // Each depth canvas holds a picture, not a blank (the array's views
    // are mostly the far wall: fewer greys than the demo's).
    for canvas in ["depth", "depth-1"] {
        let distinct = browser.script(&format!(
            "const c = document.getElementById('{canvas}');\
             const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;\
             const seen = new Set();\
             for (let i = 0; i < d.length; i += 4 * 97) seen.add(d[i] * 65536 + d[i+1] * 256 + d[i+2]);\
             return seen.size;"
        ));
        assert!(
            distinct.as_u64().unwrap() > 8,
            "{canvas}: {distinct} colours"
        );
    }
    let text = browser.script("return document.body.innerText");
    let text = text.as_str().unwrap();
    for said in [
        "2 sensors (recording, recording), lateral calibration",
        "What sensor 0 sees",
        "What sensor 1 sees",
        "The touches fused from the 2 sensors",
        "sensor 1: frame",
        ", sensor 1",
    ] {
        assert!(text.contains(said), "{said:?} not in {text}");
    }

    // Played to the end: every step through the detectors and the fusion,
    // both sensors read to their end, the three fingers shown.
    browser.click("#play");
    browser.until_within(
        "return window.omnisurf.state.ended",
        "the recordings end",
        120,
    );
    let state = browser.script("return window.omnisurf.state");
    let sensors = state["sensors"].as_array().unwrap();
    assert_eq!(sensors[0]["frames"], sensors[1]["frames"], "{state}");
    assert!(sensors.iter().all(|k| k["ended"] == true), "{state}");
    assert_eq!(
        state["detected"], sensors[0]["frames"],
        "one step a frame pair: {state}"
    );
    let ids = browser.script("return window.omnisurf.touchIds.length");
    assert_eq!(ids, 3, "one fused touch a finger: {state}");
}

/// CPU time of a process so far, user and system, s (Linux's
/// /proc/PID/stat, in USER_HZ ticks of 1/100 s).
pub(crate) fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let tick = |i: usize| fields.get(i)?.parse::<f64>().ok();
    Some((tick(11)? + tick(12)?) / 100.0)
}

/// A measurement, not a check (run it by name with `--ignored`; its figure
/// is in the README): the console's CPU beyond `run`'s on the same
/// recording (the demo's, 640x480, 150 frames at 30 fps), both paced as a
/// camera would deliver it, the console with a browser watching its live
/// view; and that the console's detector took every frame. Each process
/// from its start to the recording's end, as a share of one core over the
/// recording's 5 s.
#[test]
#[ignore = "a measurement: cargo test --release -p omnisurf --test console -- --ignored --nocapture console_cpu"]
fn console_cpu_beyond_run() {
    let work = tempfile::tempdir().unwrap();
    let (source, calib) = demo_recording(work.path());
    let seconds = 150.0 / 30.0;

    let mut run = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args([
            "run",
            "--realtime",
            "--sink",
            "jsonl:/dev/null",
            "--source",
            &source,
        ])
        .arg("--calib")
        .arg(&calib)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut run_cpu = 0.0;
    while run.try_wait().unwrap().is_none() {
        run_cpu = cpu_seconds(run.id()).unwrap_or(run_cpu);
        std::thread::sleep(Duration::from_millis(10));
    }

    let (c, browser) = paused_in_a_browser(&source, &calib);
    browser.click("#play");
    browser.until("return window.omnisurf.state.ended", "the recording ends");
    let console_cpu = cpu_seconds(c._child.0.id()).unwrap();
    let state = browser.script("return window.omnisurf.state");
    assert_eq!(state["detected"], state["frames"], "{state}");
    let shown = browser.script("return window.omnisurf.picturesShown");
    println!(
        "console_cpu: run {:.1} %, console with a browser watching {:.1} % of one core; \
         beyond run {:.1} %; {} frames, all detected; {shown} pictures shown",
        100.0 * run_cpu / seconds,
        100.0 * console_cpu / seconds,
        100.0 * (console_cpu - run_cpu) / seconds,
        state["frames"]
    );
}
