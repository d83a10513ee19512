//! Headless Chromium over WebDriver, and where its screenshots go.

use super::*;

/// chromedriver, started on a free port, and one browser session.
pub(crate) struct Browser {
    pub(crate) driver: SocketAddr,
    pub(crate) session: String,
    pub(crate) _child: Running,
}

pub(crate) fn webdriver(addr: SocketAddr, method: &str, path: &str, body: Option<Value>) -> Value {
    let body = body.map(|b| b.to_string()).unwrap_or_default();
    let headers = [("Content-Type", "application/json; charset=utf-8")];
    let (status, answer) = http(addr, method, path, &headers, body.as_bytes());
    let answer: Value = serde_json::from_slice(&answer)
        .unwrap_or_else(|e| panic!("{method} {path}: {status}: not JSON: {e}"));
    assert_eq!(status, 200, "{method} {path}: {answer}");
    answer["value"].clone()
}

impl Browser {
    pub(crate) fn start() -> Self {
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

    pub(crate) fn call(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let path = format!("/session/{}{path}", self.session);
        webdriver(self.driver, method, &path, body)
    }

    pub(crate) fn script(&self, script: &str) -> Value {
        self.call(
            "POST",
            "/execute/sync",
            Some(json!({"script": script, "args": []})),
        )
    }

    pub(crate) fn click(&self, css: &str) {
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
    pub(crate) fn actions(&self, sources: Value) {
        self.call("POST", "/actions", Some(json!({ "actions": sources })));
        self.call("DELETE", "/actions", None);
    }

    /// A mouse press at viewport point `from` (CSS pixels), moved in steps
    /// to `to` and released: a drag, as the page's pointer events see it.
    pub(crate) fn drag(&self, from: (f64, f64), to: (f64, f64)) {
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
    pub(crate) fn keys(&self, keys: &[&[&str]]) {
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
    pub(crate) fn until(&self, script: &str, what: &str) {
        self.until_within(script, what, 30);
    }

    /// Waits up to `seconds` until `script` returns true.
    pub(crate) fn until_within(&self, script: &str, what: &str, seconds: u64) {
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
    pub(crate) fn screenshot(&self, path: &Path) {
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

pub(crate) fn screenshot_dir() -> PathBuf {
    let dir = match std::env::var_os("OMNISURF_SCREENSHOTS") {
        Some(d) => PathBuf::from(d),
        None => Path::new(env!("CARGO_TARGET_TMPDIR")).join("console"),
    };
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
