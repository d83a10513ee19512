//! Inside the kernel test rig: the kernel's virtual camera (vivid) streams
//! `Y16 ` frames that [`V4l2Source`] captures through `DepthSource`,
//! checked frame by frame: size, buffer contents, sequence without gaps,
//! timestamps increasing at the negotiated rate. Also: the node is listed
//! as depth-capable, and a format it lacks (`Z16 `) is refused by name.
//! Exits non-zero on the first failed check.

use std::process::ExitCode;

use omnisurf_core::io::{DepthSource, SourceError};
use omnisurf_v4l2::{nodes, DepthFormat, V4l2Options, V4l2Source};

const FRAMES: u32 = 30;

fn main() -> ExitCode {
    match check() {
        Ok(()) => {
            println!("vm-v4l2-vivid: all checks passed");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("vm-v4l2-vivid: FAILED: {e}");
            ExitCode::FAILURE
        }
    }
}

fn ensure(ok: bool, what: impl FnOnce() -> String) -> Result<(), String> {
    if ok {
        Ok(())
    } else {
        Err(what())
    }
}

fn check() -> Result<(), String> {
    // Listing: vivid's capture node offers Y16 and so is depth-capable.
    let listed = nodes();
    for n in &listed {
        let formats: Vec<String> = n
            .formats
            .iter()
            .map(|f| String::from_utf8_lossy(&f.fourcc).trim().to_owned())
            .collect();
        println!(
            "node {} card {:?} driver {} depth {} formats {}",
            n.path,
            n.card,
            n.driver,
            n.depth_capable,
            formats.join(",")
        );
    }
    let node = listed
        .iter()
        .find(|n| n.driver == "vivid" && n.depth_capable)
        .ok_or("no depth-capable vivid node listed")?;

    // A format the node does not offer is refused, naming what it offers.
    let mut z16 = V4l2Options::new(&node.path);
    z16.format = Some(DepthFormat::Z16);
    match V4l2Source::open(z16) {
        Ok(_) => return Err("Z16 was accepted from vivid, which has none".into()),
        Err(e) => ensure(e.to_string().contains("Y16"), || {
            format!("the Z16 refusal does not name Y16: {e}")
        })?,
    }

    let spec = format!(
        "{},format=Y16,size=640x480,buffers=4,unit=1.0,fov=60,45",
        node.path
    );
    let options = V4l2Options::from_spec(&spec, |path| {
        Err(std::io::Error::other(format!(
            "{}: no camera file is read here",
            path.display()
        )))
    })
    .map_err(|e| e.to_string())?;
    let mut source = V4l2Source::open(options).map_err(|e| e.to_string())?;
    let n = source.negotiated();
    println!("negotiated {n:?}");
    ensure((n.width, n.height) == (640, 480), || format!("size {n:?}"))?;
    ensure(n.format == DepthFormat::Y16, || format!("format {n:?}"))?;
    let camera = source.camera().clone();
    ensure(
        camera.intrinsics.width == 640 && camera.intrinsics.height == 480,
        || format!("camera {camera:?}"),
    )?;

    let mut previous: Option<(u32, u64)> = None;
    let mut gaps = Vec::new();
    let mut first_pixels: Option<Vec<u16>> = None;
    for k in 0..FRAMES {
        let (frame, info) = match source.next_frame() {
            Ok(f) => f,
            Err(SourceError::BadFrame(e)) => return Err(format!("frame {k} bad: {e}")),
            Err(e) => return Err(format!("frame {k}: {e}")),
        };
        ensure(frame.width() == 640 && frame.height() == 480, || {
            format!("frame {k} is {}x{}", frame.width(), frame.height())
        })?;
        let pixels: Vec<u16> = (0..frame.height())
            .flat_map(|v| frame.row(v).unwrap_or(&[]).to_vec())
            .collect();
        ensure(pixels.len() == 640 * 480, || {
            format!("frame {k}: {} pixels", pixels.len())
        })?;
        // vivid's test pattern has bars of different grey: many values.
        let mut distinct: Vec<u16> = pixels.iter().step_by(97).copied().collect();
        distinct.sort_unstable();
        distinct.dedup();
        ensure(distinct.len() >= 4, || {
            format!(
                "frame {k} has only {} grey values: not a test pattern",
                distinct.len()
            )
        })?;
        if first_pixels.is_none() {
            first_pixels = Some(pixels);
        }
        match previous {
            None => ensure(info.index == 0 && info.t_us == 0, || {
                format!("first frame is {info:?}, not index 0 at 0 us")
            })?,
            Some((index, t_us)) => {
                ensure(info.index == index + 1, || {
                    format!("sequence jumps from {index} to {}", info.index)
                })?;
                ensure(info.t_us > t_us, || {
                    format!(
                        "time goes from {t_us} to {} us at frame {}",
                        info.t_us, info.index
                    )
                })?;
                gaps.push(info.t_us - t_us);
            }
        }
        previous = Some((info.index, info.t_us));
    }
    ensure(source.bad_frames() == 0, || {
        format!("{} bad frames", source.bad_frames())
    })?;
    // The driver's clock against the negotiated rate (emulation is slow,
    // vivid keeps its own time: its timestamps follow the rate it set).
    let mean = gaps.iter().sum::<u64>() as f64 / gaps.len().max(1) as f64;
    let period = 1e6 / f64::from(n.fps.max(1));
    println!(
        "{FRAMES} frames, mean interval {mean:.0} us, nominal {period:.0} us at {} fps",
        n.fps
    );
    ensure(n.fps > 0, || "the driver reports no frame rate".into())?;
    ensure(mean > 0.5 * period && mean < 4.0 * period, || {
        format!("mean frame interval {mean:.0} us against {period:.0} us")
    })?;

    // Reopening the node carries the sequence on.
    let last = previous.map_or(0, |p| p.0);
    source.reopen().map_err(|e| e.to_string())?;
    let (_, info) = source
        .next_frame()
        .map_err(|e| format!("after reopen: {e}"))?;
    ensure(info.index == last + 1, || {
        format!("after reopen index {}", info.index)
    })?;

    damaged_frame_is_dropped(&node.path, &mut source)?;
    unplug_is_lost_and_replug_reopens(&node.path, &mut source)
}

/// Presses one of vivid's test buttons (by name) through a handle of its own.
fn press(path: &str, name: &str) -> Result<v4l::Device, String> {
    let device = v4l::Device::with_path(path).map_err(|e| format!("control handle: {e}"))?;
    let controls = device
        .query_controls()
        .map_err(|e| format!("controls: {e}"))?;
    let id = controls
        .iter()
        .find(|c| c.name == name)
        .map(|c| c.id)
        .ok_or_else(|| {
            let names: Vec<&str> = controls.iter().map(|c| c.name.as_str()).collect();
            format!("vivid has no control {name:?}; it has {names:?}")
        })?;
    device
        .set_control(v4l::control::Control {
            id,
            value: v4l::control::Value::None,
        })
        .map_err(|e| format!("pressing {name:?}: {e}"))?;
    Ok(device)
}

/// vivid marks the next buffer with V4L2_BUF_FLAG_ERROR: that frame is
/// dropped and counted, the stream goes on.
fn damaged_frame_is_dropped(path: &str, source: &mut V4l2Source) -> Result<(), String> {
    let before = source.bad_frames();
    let _control = press(path, "Inject V4L2_BUF_FLAG_ERROR")?;
    let mut saw_bad = false;
    for _ in 0..8 {
        match source.next_frame() {
            Ok(_) if saw_bad => {
                println!("damaged frame dropped and counted, the next one read");
                return ensure(source.bad_frames() == before + 1, || {
                    format!("bad frames {} after one damaged", source.bad_frames())
                });
            }
            Ok(_) => {}
            Err(SourceError::BadFrame(e)) => {
                println!("damaged frame: {e}");
                saw_bad = true;
            }
            Err(e) => return Err(format!("after injecting a buffer error: {e}")),
        }
    }
    Err(format!(
        "no damaged frame then a good one in 8 frames (saw bad: {saw_bad})"
    ))
}

/// vivid emulates a USB disconnect: the source reports the loss, and once
/// every handle is closed the node comes back and the source reopens it.
fn unplug_is_lost_and_replug_reopens(path: &str, source: &mut V4l2Source) -> Result<(), String> {
    let last = source.last_info().map_or(0, |i| i.index);
    let control = press(path, "Disconnect")?;
    drop(control);
    let lost = (0..10).find_map(|_| source.next_frame().err());
    ensure(lost == Some(SourceError::Lost), || {
        format!("after the disconnect: {lost:?}, not Lost")
    })?;
    ensure(source.next_frame().err() == Some(SourceError::Lost), || {
        "a lost source gave a frame before being reopened".into()
    })?;
    println!("disconnect reported as lost");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    loop {
        match source.reopen() {
            Ok(()) => break,
            Err(e) if std::time::Instant::now() > deadline => {
                return Err(format!("the node did not come back: {e}"))
            }
            Err(_) => std::thread::sleep(std::time::Duration::from_millis(200)),
        }
    }
    let (_, info) = source
        .next_frame()
        .map_err(|e| format!("after the replug: {e}"))?;
    ensure(info.index > last, || {
        format!("index {} after {last}", info.index)
    })?;
    println!("reopened after the disconnect at index {}", info.index);
    Ok(())
}
