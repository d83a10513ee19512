//! Fakenect dumps written here the way `fakenect-record` writes them.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::fs;
use std::path::Path;

use omnisurf_camera::CameraInfo;
use omnisurf_core::io::{DepthSource, SourceError};
use omnisurf_replay::{disparity_to_mm, kinect_v1_camera, write_camera, Fakenect, ReplaySource};

const W: usize = 640;
const H: usize = 480;

/// `P5 640 480 65535\n` then little-endian raw disparity, as record.c does.
fn pgm(raw: &[u16]) -> Vec<u8> {
    let mut bytes = b"P5 640 480 65535\n".to_vec();
    bytes.extend(raw.iter().flat_map(|r| r.to_le_bytes()));
    bytes
}

/// A frame of raw 600 with raw 2047 (no reading) in the first row and a
/// few other values at known places.
fn raw_frame(k: u16) -> Vec<u16> {
    let mut raw = vec![600u16; W * H];
    raw[..W].fill(2047);
    raw[W] = 0;
    raw[W + 1] = 1052;
    raw[W + 2] = 1053;
    raw[W + 3] = 1200;
    raw[2 * W] = 400 + k;
    raw
}

/// Three depth frames, 0.5 s and then 0.033334 s apart.
fn dump(dir: &Path) {
    let names = [
        "d-1294269588.092318-100.pgm",
        "d-1294269588.592318-200.pgm",
        "d-1294269588.625652-300.pgm",
    ];
    let mut index = String::new();
    for (k, name) in names.iter().enumerate() {
        index.push_str(&format!("r-1294269588.0{k}-99.ppm\n"));
        index.push_str(name);
        index.push('\n');
        index.push_str("a-1294269588.1-100.dump\n");
        fs::write(dir.join(name), pgm(&raw_frame(k as u16))).unwrap();
    }
    fs::write(dir.join("INDEX.txt"), index).unwrap();
}

#[test]
fn reads_depth_in_mm() {
    let dir = tempfile::tempdir().unwrap();
    dump(dir.path());
    let nect = Fakenect::open(dir.path()).unwrap();
    assert_eq!(nect.len(), 3, "r-*.ppm and a-*.dump lines are ignored");
    assert_eq!(nect.camera(), &kinect_v1_camera());
    assert_eq!(nect.camera().depth_unit_mm, 1.0);
    assert_eq!(
        [nect.t_us(0), nect.t_us(1), nect.t_us(2)],
        [0, 500_000, 533_334]
    );

    let mut buf = Vec::new();
    nect.read_frame(1, &mut buf).unwrap();
    assert_eq!(buf.len(), W * H);
    // 1000 / (600 * -0.0030711016 + 3.3309495161) = 671.9 mm
    assert_eq!(buf[W * 100 + 17], 672);
    assert!(buf[..W].iter().all(|&d| d == 0), "raw 2047 is no reading");
    assert_eq!(buf[W], 300, "raw 0 = 30 cm");
    assert_eq!(buf[W + 1], 9985, "just under 10 m");
    assert_eq!(buf[W + 2], 0, "10.3 m is dropped");
    assert_eq!(buf[W + 3], 0, "negative depth is dropped");
    assert_eq!(buf[2 * W], disparity_to_mm(401));
}

#[test]
fn is_a_depth_source() {
    let dir = tempfile::tempdir().unwrap();
    dump(dir.path());
    let mut source = ReplaySource::new(Fakenect::open(dir.path()).unwrap(), true);
    let mut times = Vec::new();
    loop {
        match source.next_frame() {
            Ok((frame, info)) => {
                assert_eq!(
                    frame.depth_mm(0, 2),
                    Some(f32::from(disparity_to_mm(400 + info.index as u16)))
                );
                assert_eq!(frame.depth_mm(5, 0), None);
                times.push(info.t_us);
            }
            Err(SourceError::End) => break,
            Err(e) => panic!("{e}"),
        }
    }
    assert_eq!(times, [0, 500_000, 533_334]);
}

#[test]
fn camera_toml_overrides_the_defaults() {
    let dir = tempfile::tempdir().unwrap();
    dump(dir.path());
    let mut cam = kinect_v1_camera();
    cam.intrinsics.fx = 580.0;
    cam.name = None;
    write_camera(&cam, &dir.path().join("camera.toml")).unwrap();
    assert_eq!(Fakenect::open(dir.path()).unwrap().camera(), &cam);

    cam.depth_unit_mm = 0.5;
    let path = dir.path().join("camera.toml");
    write_camera(&cam, &path).unwrap();
    let e = Fakenect::open(dir.path()).err().unwrap();
    assert!(
        e.to_string().starts_with(&format!(
            "{}: field `depth_unit_mm` must be 1",
            path.display()
        )),
        "{e}"
    );
}

#[test]
fn bad_pgm_files_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    dump(dir.path());
    let nect = Fakenect::open(dir.path()).unwrap();
    let path = nect.frame_path(0).unwrap().to_owned();
    let mut buf = Vec::new();
    let mut err = |bytes: &[u8]| {
        fs::write(&path, bytes).unwrap();
        let e = nect.read_frame(0, &mut buf).err().unwrap().to_string();
        let prefix = format!("{}: ", path.display());
        assert!(e.starts_with(&prefix), "{e}");
        e[prefix.len()..].to_owned()
    };
    let good = pgm(&raw_frame(0));

    let mut p6 = good.clone();
    p6[1] = b'6';
    assert_eq!(
        err(&p6),
        "not a fakenect depth PGM: expected header \"P5 640 480 65535\", found \"P6 640 480 65535\""
    );
    let mut small = b"P5 320 240 65535\n".to_vec();
    small.extend(vec![0u8; 320 * 240 * 2]);
    assert_eq!(err(&small), "expected 640x480, found 320x240");
    assert_eq!(
        err(&good[..good.len() - 1]),
        "expected 614400 bytes of pixels after the header, found 614399"
    );
    let mut long = good.clone();
    long.push(0);
    assert_eq!(
        err(&long),
        "expected 614400 bytes of pixels after the header, found 614401"
    );
    assert_eq!(
        err(b""),
        "not a fakenect depth PGM: expected header \"P5 640 480 65535\", found \"\""
    );
    fs::remove_file(&path).unwrap();
    assert!(nect
        .read_frame(0, &mut buf)
        .err()
        .unwrap()
        .to_string()
        .ends_with(": not found"));
}

#[test]
fn index_errors_name_index_txt() {
    let dir = tempfile::tempdir().unwrap();
    let index = dir.path().join("INDEX.txt");
    let e = Fakenect::open(dir.path()).err().unwrap();
    assert_eq!(e.to_string(), format!("{}: not found", index.display()));
    fs::write(&index, "r-1.0-1.ppm\na-1.0-1.dump\n").unwrap();
    let e = Fakenect::open(dir.path()).err().unwrap();
    assert_eq!(
        e.to_string(),
        format!("{}: holds no frames", index.display())
    );
    fs::write(&index, "d-1.0-1.pgm\nd-soon-2.pgm\n").unwrap();
    let e = Fakenect::open(dir.path()).err().unwrap();
    assert_eq!(
        e.to_string(),
        format!(
            "{}: line 2: \"d-soon-2.pgm\" is not d-<seconds>.<fraction>-<timestamp>.pgm",
            index.display()
        )
    );
}

#[test]
fn a_missing_pgm_is_skipped_by_a_lenient_source() {
    let dir = tempfile::tempdir().unwrap();
    dump(dir.path());
    let nect = Fakenect::open(dir.path()).unwrap();
    fs::remove_file(nect.frame_path(1).unwrap()).unwrap();
    let mut source = ReplaySource::new(nect, false);
    let mut seen = Vec::new();
    while let Ok((_, info)) = source.next_frame() {
        seen.push(info.index);
    }
    assert_eq!(seen, [0, 2]);
    assert_eq!(source.skipped(), 1);
    let _: &CameraInfo = source.camera();
}
