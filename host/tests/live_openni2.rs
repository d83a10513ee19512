//! `omnisurf run --source openni2:FILE.oni` and `omnisurf devices` with the
//! `openni2` feature, against Debian's OpenNI2 runtime (installed by the
//! test command): a recording made by OpenNI2's recorder runs frame for
//! frame through the pipeline, and its end ends the run.
#![cfg(feature = "openni2")]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

use omnisurf_core::io::DepthSource;
use omnisurf_openni2::oni::add_missing_cropping;
use omnisurf_openni2::{OpenNi2Source, OpenOptions};

/// A calibration for the Dummy's 320x240 stream: the fuzz seed's, resized.
fn calibration(dir: &std::path::Path) -> std::path::PathBuf {
    let seed = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/wall.toml");
    let text = std::fs::read_to_string(seed).unwrap();
    let text = text
        .replace("width = 640", "width = 320")
        .replace("height = 480", "height = 240");
    assert!(
        text.contains("width = 320"),
        "the seed calibration changed shape"
    );
    let path = dir.join("calib.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn run_reads_an_oni_recording_to_its_end() {
    let dir = tempfile::tempdir().unwrap();
    let oni = dir.path().join("take.oni");
    let mut live = OpenNi2Source::open("Dummy", OpenOptions::new()).unwrap();
    live.start_recording(&oni).unwrap();
    for _ in 0..15 {
        live.next_frame().unwrap();
    }
    drop(live);
    add_missing_cropping(&oni, 320, 240).unwrap();
    let frames = OpenNi2Source::open(oni.to_str().unwrap(), OpenOptions::new())
        .unwrap()
        .len()
        .unwrap();

    let calib = calibration(dir.path());
    let events = dir.path().join("events.jsonl");
    let out = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .arg("run")
        .arg(format!("--source=openni2:{}", oni.display()))
        .arg(format!("--calib={}", calib.display()))
        .arg(format!("--sink=jsonl:{}", events.display()))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains(&format!("{frames} frames (0 dropped)")),
        "every one of the {frames} frames ran: {stderr}"
    );
    let jsonl = std::fs::read_to_string(&events).unwrap();
    let last = jsonl.lines().last().unwrap();
    assert!(last.contains(r#""health":"ended""#), "{last}");
    assert!(
        last.contains(&format!(r#""frame":{}"#, frames - 1)),
        "{last}"
    );
}

#[test]
fn devices_lists_what_this_build_reads() {
    let out = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .arg("devices")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(stdout.contains("OpenNI2 devices:"), "{stdout}");
    assert!(stdout.contains("openni2:Dummy"), "{stdout}");
}

#[test]
fn record_writes_a_recording_from_the_live_dummy() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec");
    let run = Command::new(env!("CARGO_BIN_EXE_omnisurf"))
        .args([
            "record",
            "--source",
            "openni2:Dummy",
            "--frames",
            "12",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    let recording = omnisurf_replay::Recording::open(&out).unwrap();
    assert_eq!(recording.len(), 12);
    let camera = recording.camera();
    assert_eq!(
        (camera.intrinsics.width, camera.intrinsics.height),
        (320, 240)
    );
    assert_eq!(camera.depth_unit_mm, 1.0);
    // Times from the device clock, about 33 ms apart, as recorded.
    let gaps: Vec<u64> = (1..12)
        .map(|i| recording.t_us(i) - recording.t_us(i - 1))
        .collect();
    assert!(
        gaps.iter().all(|&g| (20_000..50_000).contains(&g)),
        "{gaps:?}"
    );
    let mut buf = Vec::new();
    recording.read_frame(0, &mut buf).unwrap();
    assert!(buf.iter().any(|&d| d > 0), "depths were written");
}
