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

use omnisurf_core::io::{DepthSource, SourceError};
use omnisurf_openni2::oni::{add_missing_cropping, Repair};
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
    // The Dummy's pattern moves from frame to frame, so frames can be told
    // apart (a frozen source has none). On a busy machine the runtime hands
    // out frames twice (at a load of 4, 17 of 29 pairs differed; a CI run
    // beside an evaluation saw every frame twice, with the same timestamp):
    // the source skips a frame with the timestamp and counter of the one
    // before, so times below always increase.
    let moved = frames.windows(2).filter(|w| w[0].0 != w[1].0).count();
    assert!(
        moved * 3 >= frames.len(),
        "{moved} of 29 consecutive pairs differ"
    );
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
fn a_device_that_stops_giving_frames_is_lost_and_reopens() {
    // The Dummy gives a frame every 33 ms: waiting at most 1 ms for one
    // soon finds none, which is how an unplugged device looks.
    let options = OpenOptions {
        timeout_ms: 1,
        ..OpenOptions::new()
    };
    let mut source = OpenNi2Source::open("Dummy", options).unwrap();
    let mut delivered = 0;
    let lost = (0..200).find_map(|_| match source.next_frame() {
        Ok(_) => {
            delivered += 1;
            None
        }
        Err(e) => Some(e),
    });
    assert_eq!(lost, Some(SourceError::Lost));
    assert!(!source.is_open());
    // Lost stays lost until reopened.
    assert_eq!(source.next_frame().err(), Some(SourceError::Lost));
    source.set_timeout_ms(2000);
    source.reopen().unwrap();
    assert!(source.is_open());
    let (_, info) = source.next_frame().unwrap();
    assert_eq!(info.index, delivered, "indices carry on after the reopen");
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
    assert_eq!(
        add_missing_cropping(&first, 320, 240).unwrap(),
        Repair::Added
    );
    assert_eq!(
        add_missing_cropping(&first, 320, 240).unwrap(),
        Repair::AlreadyPlayable
    );
    let mut player = OpenNi2Source::open(first.to_str().unwrap(), OpenOptions::new()).unwrap();
    let recorded = player.len().unwrap() as usize;
    assert!(recorded >= 20, "{recorded} frames recorded, 20 read");
    // 3. Play it and record it again: the player's stream answers the
    // cropping property, so this recording is OpenNI2's own, unpatched.
    player.start_recording(&second).unwrap();
    let played = read_frames(&mut player, 1000);
    player.stop_recording();
    drop(player);
    assert_eq!(played.len(), recorded, "every frame of the recording");
    // The recorder takes every frame the Dummy delivers; reading may skip
    // some, so each frame read live is one of those played back.
    for (i, (live, _)) in live_frames.iter().enumerate() {
        assert!(
            played.iter().any(|(p, _)| p == live),
            "live frame {i} is not in the recording"
        );
    }
    // Manual playback keeps the recorded times, 33 ms apart. On a busy
    // machine the Dummy hands the recorder a frame twice (a gap of 0) or
    // one a frame late (a gap of -33 ms), and skips some (66 ms and more):
    // once seen with two thirds of the gaps 0, so the median is taken over
    // the steps forward (played at wall-clock times they would be the
    // reads' microseconds apart).
    let gaps: Vec<i64> = played
        .windows(2)
        .map(|w| w[1].1 as i64 - w[0].1 as i64)
        .collect();
    assert!(gaps.iter().all(|&g| g >= -33_000), "{gaps:?}");
    assert!(played.last().unwrap().1 > played[0].1, "{gaps:?}");
    let mut forward: Vec<i64> = gaps.iter().copied().filter(|&g| g > 0).collect();
    forward.sort_unstable();
    assert_eq!(forward[forward.len() / 2], 33_000, "{gaps:?}");

    // 4. The second recording (it has the record of its own) plays back
    // the same frames, pixel for pixel.
    assert_eq!(
        add_missing_cropping(&second, 320, 240).unwrap(),
        Repair::AlreadyPlayable
    );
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
