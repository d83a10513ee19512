//! Shared by the real-client tests of the adapters and of the program
//! (included with `#[path]`): finding the clients, pty pairs made by socat, and client
//! scripts that print `READY` and then one JSON document. A missing client
//! is a test failure, never a skip: run `tests/clients/setup.sh` to install.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

/// The workspace root: the nearest directory above the including crate
/// that holds `tests/clients`.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .canonicalize()
        .unwrap()
        .ancestors()
        .find(|d| d.join("tests/clients/harness.rs").is_file())
        .expect("the crate lies inside the workspace")
        .to_path_buf()
}

/// The venv's python (or `OMNISURF_PYTHON`), which must exist.
pub fn python() -> PathBuf {
    let p = std::env::var_os("OMNISURF_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("tests/clients/.venv/bin/python"));
    assert!(
        p.exists(),
        "client python {} is missing: run tests/clients/setup.sh (it installs the clients' Python modules)",
        p.display()
    );
    p
}

/// A fresh scratch directory.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("omnisurf-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A socat pty pair with links `a` and `b`; killed on drop.
pub struct PtyPair {
    pub a: PathBuf,
    pub b: PathBuf,
    child: Child,
}

impl PtyPair {
    pub fn new(dir: &Path) -> Self {
        let a = dir.join("a");
        let b = dir.join("b");
        let child = Command::new("socat")
            .arg(format!("pty,raw,echo=0,link={}", a.display()))
            .arg(format!("pty,raw,echo=0,link={}", b.display()))
            .stdin(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("socat is missing ({e}): run tests/clients/setup.sh"));
        let t0 = Instant::now();
        while !(a.exists() && b.exists()) {
            assert!(t0.elapsed() < Duration::from_secs(5), "socat made no ptys");
            std::thread::sleep(Duration::from_millis(10));
        }
        Self { a, b, child }
    }

    /// Kills socat: both ptys disappear, and so do their links. A killed
    /// socat leaves its links dangling, and a dangling link comes alive
    /// again when another test's new pty gets the same /dev/pts number:
    /// the "dead" port would then open onto someone else's pty.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_file(&self.a);
        let _ = std::fs::remove_file(&self.b);
        assert!(
            self.a.symlink_metadata().is_err() && self.b.symlink_metadata().is_err(),
            "socat's links outlived it"
        );
    }
}

impl Drop for PtyPair {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A client script started from `tests/clients/`.
pub struct Client {
    child: Child,
    out: BufReader<ChildStdout>,
    /// What followed `READY` on its line.
    pub ready_args: String,
}

impl Client {
    /// Starts `script` with `args` and waits for its `READY` line.
    pub fn start(script: &str, args: &[&str]) -> Self {
        let dir = root().join("tests/clients");
        let mut child = Command::new(python())
            .arg(dir.join(script))
            .args(args)
            .current_dir(&dir)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        out.read_line(&mut line).unwrap();
        assert!(
            line.starts_with("READY"),
            "{script} did not start (said {line:?}); are its modules installed? run tests/clients/setup.sh"
        );
        let ready_args = line.trim_start_matches("READY").trim().to_owned();
        Self {
            child,
            out,
            ready_args,
        }
    }

    /// Waits for the script to finish; returns its JSON and exit success.
    pub fn finish(mut self) -> (serde_json::Value, bool) {
        let mut rest = String::new();
        self.out.read_to_string(&mut rest).unwrap();
        let ok = self.child.wait().unwrap().success();
        let v = serde_json::from_str(rest.trim())
            .unwrap_or_else(|e| panic!("client output is not JSON ({e}): {rest:?}"));
        (v, ok)
    }
}
