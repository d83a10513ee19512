//! The console run as a process, and plain HTTP to it.

use super::*;

/// A child process killed when the test ends, however it ends.
pub(crate) struct Running(pub(crate) Child);

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `omnisurf calibrate --live` in terminal mode (`--mode MODE`), the
/// simulated user playing `sim_source` onto the targets at `targets_at`,
/// saved to `out`: each line it prints goes to `on_line` with its stdin (to
/// answer), and Enter saves when it asks. What it said, once it exited
/// successfully.
pub(crate) fn terminal_calibration(
    mode: &str,
    sim_source: &str,
    targets_at: &str,
    out: &Path,
    mut on_line: impl FnMut(&str, &mut ChildStdin),
) -> String {
    let mut child = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args(["calibrate", "--live", "--mode", mode])
        .args(["--source", sim_source, "--sim-user"])
        .args(["--targets-at", targets_at, "--out"])
        .arg(out)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let stdout = BufReader::new(child.stdout.take().unwrap());
    let mut child = Running(child);
    let mut said = Vec::new();
    for line in stdout.lines() {
        let line = line.unwrap();
        on_line(&line, &mut stdin);
        if line.starts_with("(press Enter to save") {
            stdin.write_all(b"\n").unwrap();
        }
        said.push(line);
    }
    let said = said.join("\n");
    assert!(child.0.wait().unwrap().success(), "{said}");
    said
}

/// A console started on `listen`, with the URL it printed.
pub(crate) struct Console {
    pub(crate) _child: Running,
    pub(crate) _stdout: BufReader<ChildStdout>,
    pub(crate) url: String,
    pub(crate) addr: SocketAddr,
}

pub(crate) fn console(args: &[&str]) -> Console {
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
pub(crate) fn http(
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

pub(crate) fn unchunk(mut data: &[u8]) -> Vec<u8> {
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

pub(crate) fn status_of(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &str,
) -> u16 {
    http(addr, method, path, headers, body.as_bytes()).0
}

pub(crate) const JSON: (&str, &str) = ("Content-Type", "application/json");
