//! What the program's end-to-end tests share: running the program, reading
//! its output, a calibrated simulated wall.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository's root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Runs the program.
pub fn omnisurf(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args(args)
        .output()
        .expect("the omnisurf binary runs")
}

/// Runs the program, which must succeed; its standard output.
pub fn ok(args: &[&str]) -> String {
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

/// Simulates a wall calibration session in `dir` and calibrates from it
/// through the command line, as a user would; the calibration file.
pub fn calibrate(dir: &Path) -> PathBuf {
    let rec = dir.join("calibration");
    let rec_s = rec.to_str().unwrap();
    let sim = ok(&[
        "sim",
        "lateral",
        "--scenario",
        "calibration-wall",
        "--seed",
        "3",
        "--out",
        rec_s,
    ]);
    let calib = dir.join("calib.toml");
    let targets = rec.join("targets.csv");
    let out = ok(&[
        "calibrate",
        "--mode",
        "lateral",
        "--source",
        &format!("replay:{rec_s}"),
        "--horizon",
        line_after(&sim, "horizon:"),
        "--zone-rows",
        line_after(&sim, "zone rows:"),
        "--depth-range",
        line_after(&sim, "depth range:"),
        "--targets",
        targets.to_str().unwrap(),
        "--out",
        calib.to_str().unwrap(),
    ]);
    assert!(out.contains("RMS error"), "{out}");
    calib
}

/// Simulates the lateral `multi2` scenario (two fingers) into `dir/NAME`.
pub fn multi2(dir: &Path, name: &str) -> PathBuf {
    let rec = dir.join(name);
    ok(&[
        "sim",
        "lateral",
        "--scenario",
        "multi2",
        "--seed",
        "11",
        "--out",
        rec.to_str().unwrap(),
    ]);
    rec
}
