//! What the program's end-to-end tests share: running the program, reading
//! its output, a calibrated simulated wall and free ports (the Python
//! clients have their own harness, tests/clients/harness.rs).
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::ffi::OsStr;
use std::fmt::Debug;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// Runs the program.
pub fn omnisurf<S: AsRef<OsStr> + Debug>(args: &[S]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args(args)
        .output()
        .expect("the omnisurf binary runs")
}

/// Runs the program, which must succeed; its standard output.
pub fn ok<S: AsRef<OsStr> + Debug>(args: &[S]) -> String {
    let out = omnisurf(args);
    assert!(
        out.status.success(),
        "omnisurf {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// What follows `label` on its line of `text`.
pub fn line_after<'a>(text: &'a str, label: &str) -> &'a str {
    text.lines()
        .find_map(|l| l.strip_prefix(label))
        .map(str::trim)
        .unwrap_or_else(|| panic!("no `{label}` in {text}"))
}

/// Simulates the lateral `scenario` with `seed` into `dir/NAME`: the
/// recording and what the program said (its rig's horizon, zone rows,
/// depth range).
pub fn sim_lateral(dir: &Path, scenario: &str, seed: u64, name: &str) -> (PathBuf, String) {
    let rec = dir.join(name);
    let said = ok(&[
        "sim",
        "lateral",
        "--scenario",
        scenario,
        "--seed",
        &seed.to_string(),
        "--out",
        rec.to_str().unwrap(),
    ]);
    (rec, said)
}

/// `omnisurf calibrate` of the recording `rec` with the rig `sim` said
/// (see [`sim_lateral`]) and `targets`, to `out`.
pub fn calibrate_args(rec: &Path, sim: &str, targets: &Path, out: &Path) -> Vec<String> {
    [
        "calibrate",
        "--mode",
        "lateral",
        "--source",
        &format!("replay:{}", rec.display()),
        "--horizon",
        line_after(sim, "horizon:"),
        "--zone-rows",
        line_after(sim, "zone rows:"),
        "--depth-range",
        line_after(sim, "depth range:"),
        "--targets",
        targets.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]
    .map(String::from)
    .to_vec()
}

/// Simulates a wall calibration session in `dir` and calibrates from it
/// through the command line, as a user would; the calibration file.
pub fn calibrate(dir: &Path) -> PathBuf {
    let (rec, sim) = sim_lateral(dir, "calibration-wall", 3, "calibration");
    let calib = dir.join("calib.toml");
    let out = ok(&calibrate_args(
        &rec,
        &sim,
        &rec.join("targets.csv"),
        &calib,
    ));
    assert!(out.contains("RMS error"), "{out}");
    calib
}

/// Simulates the lateral `multi2` scenario (two fingers) into `dir/NAME`.
pub fn multi2(dir: &Path, name: &str) -> PathBuf {
    sim_lateral(dir, "multi2", 11, name).0
}

/// `omnisurf run` of the recording `rec` with `calib`, to each of `sinks`
/// (`--sink` specs); its standard output.
pub fn run_replay(rec: &Path, calib: &Path, sinks: &[String]) -> String {
    let mut args = vec![
        "run".to_owned(),
        "--source".to_owned(),
        format!("replay:{}", rec.display()),
        "--calib".to_owned(),
        calib.to_str().unwrap().to_owned(),
    ];
    for sink in sinks {
        args.extend(["--sink".to_owned(), sink.clone()]);
    }
    ok(&args)
}

/// Each line of a JSON lines file.
pub fn read_jsonl(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// A loopback TCP port nothing listens on (for a moment).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}
