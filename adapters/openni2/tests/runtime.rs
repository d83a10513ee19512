//! The adapter against Debian's OpenNI2 runtime (libopenni2-0), which the
//! test command installs: the runtime's Dummy device streams frames, and
//! recordings made by OpenNI2's own recorder play back frame for frame.
//! These tests fail, not skip, when the runtime is missing.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use std::path::Path;

use omnisurf_core::io::{DepthSource, SourceError};
use omnisurf_openni2::{IntrinsicsFrom, ModeRequest, OpenNi2Error, OpenNi2Source, OpenOptions};

/// Reads `n` frames (or to the end), copying pixels, checking indices run 0, 1, 2...
fn read_frames(source: &mut OpenNi2Source, n: usize) -> Vec<(Vec<u16>, u64)> {
    let mut frames = Vec::new();
    while frames.len() < n {
        match source.next_frame() {
            Ok((frame, info)) => {
                assert_eq!(
                    info.index as usize,
                    frames.len(),
                    "indices run without gaps"
                );
                let pixels: Vec<u16> = (0..frame.height())
                    .flat_map(|v| frame.row(v).unwrap_or(&[]).to_vec())
                    .collect();
                frames.push((pixels, info.t_us));
            }
            Err(SourceError::End) => break,
            Err(e) => panic!("frame {}: {e}", frames.len()),
        }
    }
    frames
}

#[test]
fn dummy_device_streams_depth_frames() {
    let mut source = OpenNi2Source::open("Dummy", OpenOptions::new()).expect("open Dummy");
    let camera = source.camera().clone();
    assert_eq!(
        (camera.intrinsics.width, camera.intrinsics.height),
        (320, 240)
    );
    assert_eq!(camera.depth_unit_mm, 1.0, "the Dummy streams 1 mm depth");
    // The Dummy reports no field of view: the nominal one is assumed and said so.
    assert_eq!(source.intrinsics_from(), IntrinsicsFrom::NominalFov);
    assert!(
        (camera.intrinsics.fx - 288.7).abs() < 0.5,
        "{}",
        camera.intrinsics.fx
    );
    assert_eq!(source.len(), None, "a live device has no length");

    let frames = read_frames(&mut source, 30);
    assert_eq!(frames.len(), 30);
    for (pixels, _) in &frames {
        assert_eq!(pixels.len(), 320 * 240);
        assert!(pixels.iter().any(|&d| d > 0), "frames carry depth");
    }
    // Timestamps from the device clock: increasing, about 30 fps.
    let gaps: Vec<u64> = frames.windows(2).map(|w| w[1].1 - w[0].1).collect();
    assert!(gaps.iter().all(|&g| g > 0), "{gaps:?}");
    let mean = gaps.iter().sum::<u64>() as f64 / gaps.len() as f64;
    assert!((mean - 33_333.0).abs() < 5_000.0, "mean gap {mean} us");
    assert_eq!(frames[0].1, 0, "time starts at 0");

    // Reopening carries indices and time on.
    let last_t = frames.last().unwrap().1;
    source.reopen().expect("reopen");
    let (_, info) = source.next_frame().expect("frame after reopen");
    assert_eq!(info.index, 30);
    assert!(info.t_us > last_t);
}

#[test]
fn modes_that_do_not_exist_are_refused_with_the_ones_that_do() {
    let options = OpenOptions {
        mode: ModeRequest {
            width: Some(1234),
            ..ModeRequest::default()
        },
        ..OpenOptions::new()
    };
    let err = OpenNi2Source::open("Dummy", options).unwrap_err();
    assert!(matches!(err, OpenNi2Error::NoSuchMode { .. }), "{err}");
    assert!(err.to_string().contains("320x240@30 (1 mm)"), "{err}");
}

#[test]
fn a_missing_device_or_file_is_an_error_naming_it() {
    let err = OpenNi2Source::open("/nonexistent/take.oni", OpenOptions::new()).unwrap_err();
    assert!(err.to_string().contains("oniDeviceOpen"), "{err}");
}

/// The Dummy stream does not answer the cropping property, so OpenNI2's
/// recorder leaves `xnCropping` out, and OpenNI2's player then delivers
/// no frame at all (PlayerStream needs the property). This writes the
/// record in the place of the recorder's `xnIsGenerating` record (which
/// only OpenNI 1.x playback reads), which has exactly the same size:
/// header (28 bytes) + name (4 + 11) + size (4) + XnCropping (12) = 59.
fn add_cropping_record(path: &Path, width: u16, height: u16) {
    const MAGIC: u32 = 0x0052_494E; // "NIR\0"
    const GENERAL_PROPERTY: u32 = 0x06;
    let mut bytes = std::fs::read(path).unwrap();
    let name = b"xnIsGenerating\0";
    let at = bytes
        .windows(name.len())
        .position(|w| w == name)
        .expect("the recorder writes xnIsGenerating")
        - 32;
    let u32_at = |b: &[u8], i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap());
    assert_eq!(u32_at(&bytes, at), MAGIC, "record header");
    assert_eq!(
        u32_at(&bytes, at + 12),
        59,
        "fields size of the record replaced"
    );
    let node = u32_at(&bytes, at + 8);
    let mut record = Vec::new();
    for v in [MAGIC, GENERAL_PROPERTY, node, 59, 0] {
        record.extend_from_slice(&v.to_le_bytes());
    }
    record.extend_from_slice(&0u64.to_le_bytes()); // undo position
    record.extend_from_slice(&11u32.to_le_bytes());
    record.extend_from_slice(b"xnCropping\0");
    record.extend_from_slice(&12u32.to_le_bytes());
    record.extend_from_slice(&0i32.to_le_bytes()); // disabled
    for v in [0u16, 0, width, height] {
        record.extend_from_slice(&v.to_le_bytes());
    }
    assert_eq!(record.len(), 59);
    bytes[at..at + 59].copy_from_slice(&record);
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn recordings_by_openni2s_recorder_play_back_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let first = dir.path().join("dummy.oni");
    let second = dir.path().join("replayed.oni");

    // 1. Record the Dummy with OpenNI2's recorder.
    let mut live = OpenNi2Source::open("Dummy", OpenOptions::new()).unwrap();
    live.start_recording(&first).unwrap();
    let live_frames = read_frames(&mut live, 20);
    live.stop_recording();
    drop(live);
    // As the notes say: without the cropping property it plays as zero frames.
    let mut unplayable = OpenNi2Source::open(first.to_str().unwrap(), OpenOptions::new()).unwrap();
    assert!(unplayable.len().unwrap() > 0, "frames were recorded");
    assert_eq!(read_frames(&mut unplayable, 100).len(), 0);
    drop(unplayable);

    // 2. With the cropping record added, every recorded frame plays back.
    add_cropping_record(&first, 320, 240);
    let mut player = OpenNi2Source::open(first.to_str().unwrap(), OpenOptions::new()).unwrap();
    let recorded = player.len().unwrap() as usize;
    assert!(recorded >= 15, "{recorded} frames recorded of 20 read");
    // 3. Play it and record it again: the player's stream answers the
    // cropping property, so this recording is OpenNI2's own, unpatched.
    player.start_recording(&second).unwrap();
    let played = read_frames(&mut player, 1000);
    player.stop_recording();
    drop(player);
    assert_eq!(played.len(), recorded, "every frame of the recording");
    for (i, (pixels, _)) in played.iter().enumerate() {
        assert!(
            live_frames.iter().any(|(live, _)| live == pixels),
            "played frame {i} is one the Dummy streamed"
        );
    }
    // Manual playback keeps the recorded times: 33 ms apart.
    assert!(played.windows(2).all(|w| w[1].1 - w[0].1 == 33_000));

    // 4. The second recording plays back the same frames, pixel for pixel.
    let mut again = OpenNi2Source::open(second.to_str().unwrap(), OpenOptions::new()).unwrap();
    assert_eq!(again.len(), Some(recorded as u32));
    assert_eq!(again.camera().depth_unit_mm, 1.0);
    let replayed = read_frames(&mut again, 1000);
    assert_eq!(replayed.len(), recorded);
    for (i, (a, b)) in played.iter().zip(&replayed).enumerate() {
        assert!(a.0 == b.0, "frame {i} differs after a second recording");
    }
    assert_eq!(again.next_frame().err(), Some(SourceError::End));
}
