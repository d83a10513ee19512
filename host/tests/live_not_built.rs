//! A build without a live source's feature says how to get one, instead
//! of failing obscurely.

use std::process::Command;

#[cfg(not(feature = "openni2"))]
#[test]
fn openni2_without_the_feature_names_it() {
    let calib = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/wall.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args(["run", "--source", "openni2:Dummy", "--calib", calib])
        .output()
        .expect("the omnisurf binary runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--features openni2"), "{err}");
}

#[cfg(not(feature = "v4l2"))]
#[test]
fn v4l2_without_the_feature_names_it() {
    let calib = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/wall.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args(["run", "--source", "v4l2:/dev/video0", "--calib", calib])
        .output()
        .expect("the omnisurf binary runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--features v4l2"), "{err}");
}

#[cfg(not(feature = "zenoh"))]
#[test]
fn zenoh_without_the_feature_names_it() {
    let calib = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/wall.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args([
            "run",
            "--source",
            "sim:demo",
            "--calib",
            calib,
            "--sink",
            "zenoh:omnisurf/wall",
        ])
        .output()
        .expect("the omnisurf binary runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--features zenoh"), "{err}");
}

#[test]
fn calibrate_refuses_live_sources() {
    let out = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args([
            "calibrate",
            "--mode",
            "lateral",
            "--source",
            "openni2:Dummy",
            "--targets",
            "t.csv",
            "--out",
            "/nonexistent/out.toml",
        ])
        .output()
        .expect("the omnisurf binary runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("record a live source first"), "{err}");
}
