//! `omnisurf console` from outside: its refusals (Host, Origin, token,
//! messages, paths) over real HTTP, and its live view in a real browser:
//! headless Chromium driven over WebDriver (Debian's `chromium` and
//! `chromium-driver`, installed by tests/run-all.sh), which must show
//! frames and touches and pause and step a recording. The screenshots go
//! to `$OMNISURF_SCREENSHOTS` (docs/images/console to refresh the docs'),
//! else to cargo's temporary directory.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine;
use serde_json::{json, Value};

/// A child process killed when the test ends, however it ends.
struct Running(Child);

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A console started on `listen`, with the URL it printed.
struct Console {
    _child: Running,
    _stdout: BufReader<ChildStdout>,
    url: String,
    addr: SocketAddr,
}

fn console(args: &[&str]) -> Console {
    let mut child = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .arg("console")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("the omnisurf binary runs");
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let child = Running(child);
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    let url = line
        .strip_prefix("console: ")
        .unwrap_or_else(|| panic!("no URL printed: {line:?}"))
        .trim()
        .to_owned();
    let addr = url
        .strip_prefix("http://")
        .and_then(|r| r.split('/').next())
        .unwrap()
        .parse()
        .unwrap();
    Console {
        _child: child,
        _stdout: stdout,
        url,
        addr,
    }
}

/// One HTTP/1.1 request (closed after the answer): status and body.
fn http(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> (u16, Vec<u8>) {
    let mut stream = TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(60)))
        .unwrap();
    let mut request = format!("{method} {path} HTTP/1.1\r\nConnection: close\r\n");
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("host")) {
        request.push_str(&format!("Host: {addr}\r\n"));
    }
    for (k, v) in headers {
        request.push_str(&format!("{k}: {v}\r\n"));
    }
    request.push_str(&format!("Content-Length: {}\r\n\r\n", body.len()));
    stream.write_all(request.as_bytes()).unwrap();
    stream.write_all(body).unwrap();
    // Read the head, then as many bytes as it says (chromedriver keeps the
    // connection open whatever the request asks).
    let mut reader = BufReader::new(stream);
    let mut head = String::new();
    loop {
        let mut line = String::new();
        reader.read_line(&mut line).unwrap();
        if line == "\r\n" || line.is_empty() {
            break;
        }
        head.push_str(&line.to_ascii_lowercase());
    }
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap();
    let length = head.lines().find_map(|l| {
        l.strip_prefix("content-length:")
            .and_then(|n| n.trim().parse::<usize>().ok())
    });
    let mut body = Vec::new();
    match length {
        Some(n) => {
            body.resize(n, 0);
            reader.read_exact(&mut body).unwrap();
        }
        None => {
            reader.read_to_end(&mut body).unwrap();
            if head.contains("transfer-encoding: chunked") {
                body = unchunk(&body);
            }
        }
    }
    (status, body)
}

fn unchunk(mut data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    while let Some(end) = data.windows(2).position(|w| w == b"\r\n") {
        let size = usize::from_str_radix(String::from_utf8_lossy(&data[..end]).trim(), 16).unwrap();
        if size == 0 {
            break;
        }
        out.extend_from_slice(&data[end + 2..end + 2 + size]);
        data = &data[end + 4 + size..];
    }
    out
}

fn status_of(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &str,
) -> u16 {
    http(addr, method, path, headers, body.as_bytes()).0
}

const JSON: (&str, &str) = ("Content-Type", "application/json");

#[test]
fn the_console_refuses_other_hosts_origins_messages_and_paths() {
    let c = console(&["--source", "sim:demo", "--listen", "127.0.0.1:0"]);
    assert!(
        !c.url.contains("token"),
        "127.0.0.1 needs no token: {}",
        c.url
    );
    let a = c.addr;
    let origin = format!("http://{a}");
    assert_eq!(status_of(a, "GET", "/", &[], ""), 200);
    assert_eq!(
        status_of(a, "GET", "/api/state", &[("Origin", &origin)], ""),
        200
    );
    // DNS rebinding: a name that resolves to 127.0.0.1 but is not ours.
    let rebound = format!("attacker.example:{}", a.port());
    assert_eq!(
        status_of(a, "GET", "/api/state", &[("Host", &rebound)], ""),
        403
    );
    assert_eq!(status_of(a, "GET", "/", &[("Host", &rebound)], ""), 403);
    // Cross-site: another page's script posting to the console.
    let pause = r#"{"cmd":"pause"}"#;
    for evil in ["http://attacker.example", "null"] {
        assert_eq!(
            status_of(a, "POST", "/api/control", &[JSON, ("Origin", evil)], pause),
            403
        );
    }
    assert_eq!(
        status_of(
            a,
            "GET",
            "/api/state",
            &[("Sec-Fetch-Site", "cross-site")],
            ""
        ),
        403
    );
    // A form post (no preflight) is not a control message.
    assert_eq!(
        status_of(
            a,
            "POST",
            "/api/control",
            &[("Content-Type", "text/plain")],
            pause
        ),
        415
    );
    assert_eq!(
        status_of(
            a,
            "POST",
            "/api/control",
            &[JSON, ("Origin", &origin)],
            pause
        ),
        200
    );
    // Nothing the page sends names a file: no such message, no such route.
    for refused in [
        r#"{"cmd":"open","path":"/etc/passwd"}"#,
        r#"{"cmd":"pause","file":"/etc/passwd"}"#,
        r#"{"cmd":"calibrate","out":"/tmp/x.toml"}"#,
    ] {
        assert_eq!(
            status_of(a, "POST", "/api/control", &[JSON], refused),
            400,
            "{refused}"
        );
    }
    for path in [
        "/../../etc/passwd",
        "/etc/passwd",
        "/api/../Cargo.toml",
        "/console.js/../../x",
    ] {
        assert_eq!(status_of(a, "GET", path, &[], ""), 404, "{path}");
    }
    let (status, state) = http(a, "GET", "/api/state?path=/etc/passwd", &[], b"");
    assert_eq!(status, 200);
    let state: Value = serde_json::from_slice(&state).unwrap();
    assert_eq!(state["paused"], true);
    assert_eq!(state["source"], "simulation", "the kind, never a path");
}

#[test]
fn other_addresses_need_the_printed_token() {
    // 127.0.0.2 is on the loopback device but is not 127.0.0.1: the console
    // treats it as any other address.
    let c = console(&["--source", "sim:demo", "--listen", "127.0.0.2:0"]);
    let token = c
        .url
        .split_once("?token=")
        .map(|(_, t)| t.to_owned())
        .unwrap_or_else(|| panic!("no token in {}", c.url));
    assert_eq!(token.len(), 32);
    let a = c.addr;
    assert_eq!(status_of(a, "GET", "/api/state", &[], ""), 401);
    let mut wrong = token.clone().into_bytes();
    wrong[31] = if wrong[31] == b'0' { b'1' } else { b'0' };
    let wrong = String::from_utf8(wrong).unwrap();
    assert_eq!(
        status_of(a, "GET", &format!("/api/state?token={wrong}"), &[], ""),
        401
    );
    assert_eq!(
        status_of(a, "GET", "/api/state", &[("X-Omnisurf-Token", &wrong)], ""),
        401
    );
    assert_eq!(
        status_of(a, "POST", "/api/control", &[JSON], r#"{"cmd":"pause"}"#),
        401
    );
    assert_eq!(
        status_of(a, "GET", &format!("/api/state?token={token}"), &[], ""),
        200
    );
    // A picture exists only once a page asked for one: 200 or 204, but let through.
    let picture = status_of(
        a,
        "GET",
        "/api/frame.png",
        &[("X-Omnisurf-Token", &token)],
        "",
    );
    assert!(picture == 200 || picture == 204, "{picture}");
    // The page itself holds no data and is served without the token.
    assert_eq!(status_of(a, "GET", "/", &[], ""), 200);
}

/// chromedriver, started on a free port, and one browser session.
struct Browser {
    driver: SocketAddr,
    session: String,
    _child: Running,
}

fn webdriver(addr: SocketAddr, method: &str, path: &str, body: Option<Value>) -> Value {
    let body = body.map(|b| b.to_string()).unwrap_or_default();
    let headers = [("Content-Type", "application/json; charset=utf-8")];
    let (status, answer) = http(addr, method, path, &headers, body.as_bytes());
    let answer: Value = serde_json::from_slice(&answer)
        .unwrap_or_else(|e| panic!("{method} {path}: {status}: not JSON: {e}"));
    assert_eq!(status, 200, "{method} {path}: {answer}");
    answer["value"].clone()
}

impl Browser {
    fn start() -> Self {
        let port = TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let child = Command::new("chromedriver")
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| {
                panic!(
                    "chromedriver does not run ({e}): install Debian's chromium and \
                     chromium-driver (apt-get install chromium chromium-driver; \
                     tests/run-all.sh does it as root)"
                )
            });
        let child = Running(child);
        let driver: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
        let deadline = Instant::now() + Duration::from_secs(20);
        while TcpStream::connect(driver).is_err() {
            assert!(
                Instant::now() < deadline,
                "chromedriver did not start listening"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {"args": [
                "--headless=new", "--no-sandbox", "--disable-gpu",
                "--disable-dev-shm-usage", "--window-size=1400,1000",
                "--hide-scrollbars", "--force-device-scale-factor=1"
            ]}
        }}});
        let session = webdriver(driver, "POST", "/session", Some(caps));
        let session = session["sessionId"].as_str().unwrap().to_owned();
        Self {
            driver,
            session,
            _child: child,
        }
    }

    fn call(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let path = format!("/session/{}{path}", self.session);
        webdriver(self.driver, method, &path, body)
    }

    fn script(&self, script: &str) -> Value {
        self.call(
            "POST",
            "/execute/sync",
            Some(json!({"script": script, "args": []})),
        )
    }

    fn click(&self, css: &str) {
        let found = self.call(
            "POST",
            "/element",
            Some(json!({"using": "css selector", "value": css})),
        );
        let id = found
            .as_object()
            .and_then(|o| o.values().next())
            .and_then(Value::as_str)
            .unwrap()
            .to_owned();
        self.call("POST", &format!("/element/{id}/click"), Some(json!({})));
    }

    /// WebDriver input actions (pointer and key sources), then released.
    fn actions(&self, sources: Value) {
        self.call("POST", "/actions", Some(json!({ "actions": sources })));
        self.call("DELETE", "/actions", None);
    }

    /// A mouse press at viewport point `from` (CSS pixels), moved in steps
    /// to `to` and released: a drag, as the page's pointer events see it.
    fn drag(&self, from: (f64, f64), to: (f64, f64)) {
        let at = |(x, y): (f64, f64), ms: u64| {
            json!({"type": "pointerMove", "duration": ms, "origin": "viewport",
                   "x": x.round() as i64, "y": y.round() as i64})
        };
        let middle = ((from.0 + to.0) / 2.0, (from.1 + to.1) / 2.0);
        self.actions(json!([{
            "type": "pointer", "id": "mouse", "parameters": {"pointerType": "mouse"},
            "actions": [
                at(from, 0),
                {"type": "pointerDown", "button": 0},
                at(middle, 150),
                at(to, 150),
                {"type": "pointerUp", "button": 0},
            ],
        }]));
    }

    /// Keys pressed and released in turn on the focused element
    /// (WebDriver key codes: "\u{E013}" is ArrowUp, "\u{E008}" Shift).
    fn keys(&self, keys: &[&[&str]]) {
        let mut actions = Vec::new();
        for chord in keys {
            actions.extend(chord.iter().map(|k| json!({"type": "keyDown", "value": k})));
            actions.extend(
                chord
                    .iter()
                    .rev()
                    .map(|k| json!({"type": "keyUp", "value": k})),
            );
        }
        self.actions(json!([{"type": "key", "id": "keyboard", "actions": actions}]));
    }

    /// Waits until `script` returns true.
    fn until(&self, script: &str, what: &str) {
        self.until_within(script, what, 30);
    }

    /// Waits up to `seconds` until `script` returns true.
    fn until_within(&self, script: &str, what: &str, seconds: u64) {
        let deadline = Instant::now() + Duration::from_secs(seconds);
        while self.script(script) != Value::Bool(true) {
            assert!(
                Instant::now() < deadline,
                "{what}: the page shows {}",
                self.script("return window.omnisurf")
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// A screenshot, checked to be a picture with something on it, saved.
    fn screenshot(&self, path: &Path) {
        let b64 = self.call("GET", "/screenshot", None);
        let png = base64::engine::general_purpose::STANDARD
            .decode(b64.as_str().unwrap())
            .unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(&png));
        let mut reader = decoder.read_info().unwrap();
        let mut pixels = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut pixels).unwrap();
        assert!(info.width >= 640 && info.height >= 480, "{info:?}");
        let mut colours: Vec<&[u8]> = pixels
            .chunks(info.line_size / info.width as usize)
            .collect();
        colours.sort_unstable();
        colours.dedup();
        assert!(
            colours.len() > 50,
            "a nearly blank screenshot: {} colours",
            colours.len()
        );
        std::fs::write(path, &png).unwrap();
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let path = format!("/session/{}", self.session);
        let _ = http(self.driver, "DELETE", &path, &[], b"");
    }
}

fn screenshot_dir() -> PathBuf {
    let dir = match std::env::var_os("OMNISURF_SCREENSHOTS") {
        Some(d) => PathBuf::from(d),
        None => Path::new(env!("CARGO_TARGET_TMPDIR")).join("console"),
    };
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The demo's recording (640x480, 150 frames with touches) and its
/// calibration, made in `work`: its `--source` and calibration file.
fn demo_recording(work: &Path) -> (String, PathBuf) {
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
fn paused_in_a_browser(source: &str, calib: &Path) -> (Console, Browser) {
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
fn two_sensor_wall(dir: &Path, n: usize) -> (PathBuf, Vec<String>) {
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
fn cpu_seconds(pid: u32) -> Option<f64> {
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
fn guided_by_a_simulated_user(work: &Path, name: &str) -> (Console, Browser, PathBuf, usize, u32) {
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
fn guided_console(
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
fn trace_the_surface(browser: &Browser, trace: u32) {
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
fn grid_rms(calib: &Path, work: &Path) -> f64 {
    let grid = omnisurf_runtime::scenarios::lateral("grid", 1, 20.0).unwrap();
    touches_rms(calib, "sim:grid", &grid.targets, work)
}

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
fn assert_surface_grid(calib: &Path, work: &Path, how: &str) {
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
fn h_from_truth(calib: &Path, rig: &omnisurf_sim::Rig, targets: &[omnisurf_replay::Target]) -> f64 {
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
fn homography_gap(a: &Path, b: &Path, targets: &[omnisurf_replay::Target]) -> f64 {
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
fn touches_rms(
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

/// The offline refit (`omnisurf calibrate --mode MODE`) of the saved
/// recording and targets gives the same file.
fn assert_refits_the_same(out: &Path, work: &Path, name: &str, mode: &str) {
    assert_refits_the_same_with(out, work, name, mode, &[]);
}

/// [`assert_refits_the_same`], the offline command given `extra` too.
fn assert_refits_the_same_with(out: &Path, work: &Path, name: &str, mode: &str, extra: &[&str]) {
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
fn simulated_user() -> (omnisurf_runtime::scenarios::Scenario, String, u32) {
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
    let mut child = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args(["calibrate", "--live", "--mode", "lateral"])
        .args(["--source", "sim:calibration-wall", "--sim-user"])
        .args(["--targets-at", &targets_at, "--out"])
        .arg(&out)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let stdout = BufReader::new(child.stdout.take().unwrap());
    let child = Running(child);
    let mut said = Vec::new();
    let mut entered_done = false;
    for line in stdout.lines() {
        let line = line.unwrap();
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
        if line.starts_with("(press Enter to save") {
            stdin.write_all(b"\n").unwrap();
        }
        said.push(line);
    }
    let said = said.join("\n");
    let mut child = child;
    assert!(child.0.wait().unwrap().success(), "{said}");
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

/// The curved surface the simulated user calibrates by the surface method:
/// 30 frames of it empty, then 9 targets held (a 3x3 grid at 15, 50 and
/// 85 % of its 600x440 display).
const SURFACE_SCENARIO: &str = "calibration-curved-above";

/// [`SURFACE_SCENARIO`]'s targets as `--targets-at`, and its display.
fn surface_user() -> (String, omnisurf_runtime::scenarios::DisplayInfo) {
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
    let mut child = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args(["calibrate", "--live", "--mode", "surface"])
        .args(["--source", &format!("sim:{SURFACE_SCENARIO}"), "--sim-user"])
        .args(["--targets-at", &targets_at, "--out"])
        .arg(&out)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let stdout = BufReader::new(child.stdout.take().unwrap());
    let child = Running(child);
    let mut said = Vec::new();
    for line in stdout.lines() {
        let line = line.unwrap();
        if line.starts_with("(press Enter to save") {
            stdin.write_all(b"\n").unwrap();
        }
        said.push(line);
    }
    let said = said.join("\n");
    let mut child = child;
    assert!(child.0.wait().unwrap().success(), "{said}");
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
