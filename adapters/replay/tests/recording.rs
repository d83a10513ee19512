//! Recording directories end to end: write, read back, and every way a
//! directory can be wrong.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::fs;
use std::path::Path;

use omnisurf_camera::CameraInfo;
use omnisurf_core::camera::{Distortion, Intrinsics};
use omnisurf_core::frame::FrameError;
use omnisurf_core::io::{DepthSource, SourceError};
use omnisurf_replay::{
    read_camera, write_camera, Recording, RecordingWriter, ReplayErrorKind, ReplaySource,
    TruthContact, TruthFrame,
};

fn camera(width: u16, height: u16) -> CameraInfo {
    CameraInfo {
        intrinsics: Intrinsics::pinhole(width, height, 570.3, 571.0, 319.5, 239.5),
        depth_unit_mm: 0.25,
        name: Some("test cam".to_owned()),
    }
}

fn frame(width: u16, height: u16, seed: u16) -> Vec<u16> {
    (0..usize::from(width) * usize::from(height))
        .map(|i| {
            (i as u16)
                .wrapping_mul(31)
                .wrapping_add(seed.wrapping_mul(977))
        })
        .collect()
}

/// Writes a recording of `n` 8x6 frames at 10 ms steps.
fn record(dir: &Path, n: u16) -> Vec<Vec<u16>> {
    let mut writer = RecordingWriter::create(dir, &camera(8, 6)).unwrap();
    let frames: Vec<_> = (0..n).map(|k| frame(8, 6, k)).collect();
    for (k, f) in frames.iter().enumerate() {
        writer.write_frame(f, k as u64 * 10_000).unwrap();
    }
    assert_eq!(writer.finish().unwrap(), usize::from(n));
    frames
}

/// The error text without the path, after checking that it names `path`.
fn what(e: &omnisurf_replay::ReplayError, path: &Path) -> String {
    let text = e.to_string();
    let prefix = format!("{}: ", path.display());
    assert!(
        text.starts_with(&prefix),
        "{text:?} should start with {prefix:?}"
    );
    text[prefix.len()..].to_owned()
}

#[test]
fn frames_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let frames = record(dir.path(), 3);
    let rec = Recording::open(dir.path()).unwrap();
    assert_eq!(rec.len(), 3);
    assert!(!rec.is_empty());
    assert_eq!(rec.camera(), &camera(8, 6));
    let mut buf = Vec::new();
    for (k, expected) in frames.iter().enumerate() {
        rec.read_frame(k, &mut buf).unwrap();
        assert_eq!(&buf, expected);
        assert_eq!(rec.t_us(k), k as u64 * 10_000);
    }
    assert_eq!(
        rec.frame_path(1),
        Some(dir.path().join("frames/000001.png").as_path())
    );
    assert_eq!(rec.frame_path(3), None);
    assert!(rec.read_frame(3, &mut buf).is_err());
    assert_eq!(
        rec.truth().unwrap(),
        None,
        "no truth.jsonl unless truth is written"
    );
    assert!(!dir.path().join("truth.jsonl").exists());
}

#[test]
fn camera_round_trips_with_and_without_distortion() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("camera.toml");
    let mut cam = camera(640, 480);
    write_camera(&cam, &path).unwrap();
    assert_eq!(read_camera(&path).unwrap(), cam);
    cam.intrinsics.distortion = Some(Distortion {
        k1: 0.1,
        k2: -0.05,
        p1: 0.001,
        p2: 0.0,
        k3: 0.01,
    });
    cam.name = None;
    write_camera(&cam, &path).unwrap();
    assert_eq!(read_camera(&path).unwrap(), cam);
}

#[test]
fn truth_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let mut writer = RecordingWriter::create(dir.path(), &camera(4, 4)).unwrap();
    let truth = vec![
        TruthFrame {
            frame: 0,
            contacts: vec![],
        },
        TruthFrame {
            frame: 1,
            contacts: vec![
                TruthContact {
                    u: 12.5,
                    v: 80.25,
                    height_mm: 0.0,
                    touching: true,
                    finger: Some(2),
                },
                TruthContact {
                    u: 1.0,
                    v: 2.0,
                    height_mm: 35.5,
                    touching: false,
                    finger: None,
                },
            ],
        },
    ];
    for (k, t) in truth.iter().enumerate() {
        writer.write_frame(&[1; 16], k as u64).unwrap();
        writer.write_truth(t).unwrap();
    }
    writer.finish().unwrap();
    let rec = Recording::open(dir.path()).unwrap();
    assert_eq!(rec.truth().unwrap(), Some(truth));
}

#[test]
fn without_frames_csv_30_fps_is_assumed() {
    let dir = tempfile::tempdir().unwrap();
    record(dir.path(), 3);
    fs::remove_file(dir.path().join("frames.csv")).unwrap();
    let rec = Recording::open(dir.path()).unwrap();
    assert_eq!([rec.t_us(0), rec.t_us(1), rec.t_us(2)], [0, 33_333, 66_667]);
}

#[test]
fn frames_are_ordered_by_sorted_name() {
    let dir = tempfile::tempdir().unwrap();
    let frames = record(dir.path(), 2);
    let f = dir.path().join("frames");
    fs::rename(f.join("000000.png"), f.join("b.png")).unwrap();
    fs::rename(f.join("000001.png"), f.join("a.png")).unwrap();
    fs::write(f.join("notes.txt"), "not a frame").unwrap();
    let rec = Recording::open(dir.path()).unwrap();
    let mut buf = Vec::new();
    rec.read_frame(0, &mut buf).unwrap();
    assert_eq!(buf, frames[1]);
}

#[test]
fn missing_camera_toml() {
    let dir = tempfile::tempdir().unwrap();
    record(dir.path(), 1);
    let path = dir.path().join("camera.toml");
    fs::remove_file(&path).unwrap();
    let e = Recording::open(dir.path()).err().unwrap();
    assert_eq!(what(&e, &path), "not found");
}

#[test]
fn bad_camera_toml_names_the_field() {
    let dir = tempfile::tempdir().unwrap();
    record(dir.path(), 1);
    let path = dir.path().join("camera.toml");
    let good = fs::read_to_string(&path).unwrap();
    let cases = [
        (good.replace("fx = 570.3\n", ""), "field `fx` is missing"),
        (
            good.replace("fx = 570.3", "fx = -570.3"),
            "field `fx` must be positive, found -570.3",
        ),
        (
            good.replace("fx = 570.3", "fx = \"570\""),
            "field `fx` must be a number, found string \"570\"",
        ),
        (
            good.replace("width = 8", "width = true"),
            "field `width` must be an integer, found boolean true",
        ),
        (
            good.replace("depth_unit_mm = 0.25\n", ""),
            "field `depth_unit_mm` is missing",
        ),
    ];
    for (text, expected) in cases {
        fs::write(&path, text).unwrap();
        let e = Recording::open(dir.path()).err().unwrap();
        assert_eq!(what(&e, &path), expected);
    }
}

#[test]
fn directory_without_frames() {
    let dir = tempfile::tempdir().unwrap();
    write_camera(&camera(8, 6), &dir.path().join("camera.toml")).unwrap();
    let e = Recording::open(dir.path()).err().unwrap();
    assert_eq!(what(&e, dir.path()), "no frames/ directory");
    assert!(matches!(e.kind, ReplayErrorKind::NoFramesDir));

    let frames = dir.path().join("frames");
    fs::create_dir(&frames).unwrap();
    fs::write(frames.join("000000.png.tmp"), "half-written").unwrap();
    let e = Recording::open(dir.path()).err().unwrap();
    assert_eq!(what(&e, &frames), "holds no frames");
}

#[test]
fn frames_csv_with_a_bad_line() {
    let dir = tempfile::tempdir().unwrap();
    record(dir.path(), 2);
    let path = dir.path().join("frames.csv");
    fs::write(&path, "index,t_us\n0,0\n1,soon\n").unwrap();
    let e = Recording::open(dir.path()).err().unwrap();
    assert_eq!(
        what(&e, &path),
        "line 3, field `t_us`: not a non-negative integer: \"soon\""
    );
    fs::write(&path, "index,t_us\n0,0\n").unwrap();
    let e = Recording::open(dir.path()).err().unwrap();
    assert_eq!(what(&e, &path), "no row for frame 1");
}

#[test]
fn wrong_size_frame() {
    let dir = tempfile::tempdir().unwrap();
    record(dir.path(), 1);
    let path = dir.path().join("frames/000000.png");
    omnisurf_replay::write_png16(&path, 4, 3, &[0; 12]).unwrap();
    let rec = Recording::open(dir.path()).unwrap();
    let e = rec.read_frame(0, &mut Vec::new()).err().unwrap();
    assert_eq!(what(&e, &path), "expected 8x6, found 4x3");
}

#[test]
fn writer_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let mut writer = RecordingWriter::create(dir.path(), &camera(8, 6)).unwrap();
    let e = writer.write_frame(&[0; 47], 0).err().unwrap();
    assert!(
        e.to_string()
            .ends_with("expected 48 pixels (width x height), got 47"),
        "{e}"
    );
    writer.write_frame(&[0; 48], 100).unwrap();
    let e = writer.write_frame(&[0; 48], 99).err().unwrap();
    assert!(
        e.to_string().contains("before the previous frame's 100"),
        "{e}"
    );
    assert_eq!(writer.finish().unwrap(), 1);
    // A second recording into the same directory would mix frames.
    let e = RecordingWriter::create(dir.path(), &camera(8, 6))
        .err()
        .unwrap();
    assert!(matches!(e.kind, ReplayErrorKind::AlreadyRecorded));
    // A camera that would not load back is refused up front.
    let mut bad = camera(8, 6);
    bad.intrinsics.fy = f32::NAN;
    assert!(RecordingWriter::create(&dir.path().join("other"), &bad).is_err());
}

#[test]
fn a_recording_cut_before_its_last_rename_still_opens() {
    let dir = tempfile::tempdir().unwrap();
    let frames = record(dir.path(), 3);
    // As if the writer died after writing frame 2's row but before renaming it.
    let f = dir.path().join("frames");
    fs::rename(f.join("000002.png"), f.join("000002.png.tmp")).unwrap();
    let rec = Recording::open(dir.path()).unwrap();
    assert_eq!(rec.len(), 2);
    let mut buf = Vec::new();
    rec.read_frame(1, &mut buf).unwrap();
    assert_eq!(buf, frames[1]);
}

/// A 5-frame recording whose frame 2 is truncated.
fn recording_with_corrupt_middle_frame(dir: &Path) -> Vec<Vec<u16>> {
    let frames = record(dir, 5);
    let path = dir.join("frames/000002.png");
    let bytes = fs::read(&path).unwrap();
    fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    frames
}

#[test]
fn source_skips_a_corrupt_middle_frame() {
    let dir = tempfile::tempdir().unwrap();
    let frames = recording_with_corrupt_middle_frame(dir.path());
    let mut source = ReplaySource::new(Recording::open(dir.path()).unwrap(), false);
    assert_eq!(source.camera(), &camera(8, 6));
    let mut seen = Vec::new();
    loop {
        match source.next_frame() {
            Ok((f, info)) => {
                let k = info.index as usize;
                assert_eq!(info.t_us, k as u64 * 10_000);
                assert_eq!(f.depth_unit_mm(), 0.25);
                assert_eq!((f.width(), f.height()), (8, 6));
                let pixels: Vec<u16> = (0..6).flat_map(|y| f.row(y).unwrap().to_vec()).collect();
                assert_eq!(pixels, frames[k]);
                seen.push(info.index);
            }
            Err(SourceError::End) => break,
            Err(e) => panic!("unexpected {e}"),
        }
    }
    assert_eq!(seen, [0, 1, 3, 4]);
    assert_eq!(source.skipped(), 1);
    let e = source.last_error().unwrap();
    assert!(
        e.to_string().starts_with(&format!(
            "{}: truncated or corrupt",
            dir.path().join("frames/000002.png").display()
        )),
        "{e}"
    );
    assert!(
        matches!(source.next_frame(), Err(SourceError::End)),
        "the end stays the end"
    );
}

#[test]
fn strict_source_stops_on_a_corrupt_frame() {
    let dir = tempfile::tempdir().unwrap();
    recording_with_corrupt_middle_frame(dir.path());
    let mut source = ReplaySource::new(Recording::open(dir.path()).unwrap(), true);
    assert_eq!(source.next_frame().unwrap().1.index, 0);
    assert_eq!(source.next_frame().unwrap().1.index, 1);
    assert_eq!(
        source.next_frame().err(),
        Some(SourceError::BadFrame(FrameError::TooShort))
    );
    assert!(matches!(source.next_frame(), Err(SourceError::End)));
    assert_eq!(source.skipped(), 0);
    assert!(source
        .last_error()
        .unwrap()
        .to_string()
        .contains("000002.png"));
}

#[test]
fn try_next_gives_the_full_error_in_strict_mode() {
    let dir = tempfile::tempdir().unwrap();
    recording_with_corrupt_middle_frame(dir.path());
    let mut source = ReplaySource::new(Recording::open(dir.path()).unwrap(), true);
    let mut indices = Vec::new();
    let mut error = None;
    while let Some(next) = source.try_next() {
        match next {
            Ok((_, info)) => indices.push(info.index),
            Err(e) => error = Some(e.to_string()),
        }
    }
    assert_eq!(indices, [0, 1]);
    assert!(error.unwrap().contains("000002.png: truncated or corrupt"));
}

#[test]
fn wrong_size_frame_is_a_wrong_size_source_error() {
    let dir = tempfile::tempdir().unwrap();
    record(dir.path(), 2);
    omnisurf_replay::write_png16(&dir.path().join("frames/000000.png"), 4, 3, &[0; 12]).unwrap();
    let mut source = ReplaySource::new(Recording::open(dir.path()).unwrap(), true);
    assert_eq!(
        source.next_frame().err(),
        Some(SourceError::BadFrame(FrameError::WrongSize))
    );
}
