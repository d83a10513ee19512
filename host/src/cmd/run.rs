//! `omnisurf run`: touches from one or more sources, to every sink.

use std::path::PathBuf;

use omnisurf_core::fusion::FusionConfig;
use omnisurf_frames::{Faulty, FrameStream, Paced, Sequential};
use omnisurf_runtime::outputs::{Gestures, Outputs};
use omnisurf_runtime::progress;
use omnisurf_runtime::run::{calibration_id, run as run_loop, RunOptions};
use omnisurf_runtime::sensors::{load_calibrations, Sensors};
use omnisurf_runtime::spec::{self, RunSource, SinkSpec, SourceSpec};

#[derive(clap::Args)]
pub struct Args {
    /// replay:DIR, fakenect:DIR, sim:SCENARIO, v4l2:DEVICE, openni2:URI
    /// (or from --board), or zenoh:KEYEXPR[,connect=...] (a sensor node's
    /// detections, feature zenoh; docs/zenoh.md); one per sensor, in the
    /// order of the calibrated sensors, to fuse several.
    #[arg(long, required_unless_present = "board")]
    pub source: Vec<RunSource>,
    /// Be a sensor node: publish each frame's detections to
    /// zenoh:KEYEXPR[,connect=ENDPOINT][,listen=ENDPOINT][,mode=peer|client][,wait=MS]
    /// for a fusing node (feature zenoh; one calibrated sensor).
    #[arg(long)]
    pub publish: Option<String>,
    /// A Zenoh configuration file (TLS, access control; docs/zenoh.md) for
    /// every zenoh: sink, source and --publish: `,config=FILE` added to each
    /// that has none.
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// Calibration file (or from --board); several files' sensors are
    /// joined in order.
    #[arg(long, required_unless_present = "board")]
    pub calib: Vec<PathBuf>,
    /// Deliver recorded frames at their own pace, as a camera would (the
    /// clock then drives heartbeats and stall detection).
    #[arg(long)]
    pub realtime: bool,
    /// Inject a fault into every source: lost:A[-B], stall:A[-B],
    /// short:A[-B] or back:A[-B] (frame indices); as many as wanted.
    #[arg(long)]
    pub fault: Vec<omnisurf_frames::Fault>,
    /// A board profile (boards/NAME/board.toml) giving source, calibration, sinks and display;
    /// options given as well override it.
    #[arg(long)]
    pub board: Option<PathBuf>,
    /// Where events go, as many as wanted: jsonl:PATH, jsonl:-, stdout,
    /// serial:PATH[@BAUD], can:slcan:PATH[@BITRATE], can:socketcan:IFACE, tuio:[HOST:PORT], uinput[:NAME],
    /// zenoh:KEYEXPR[,connect=ENDPOINT][,listen=ENDPOINT][,mode=peer|client][,wait=MS],
    /// ros2:/NAMESPACE[,domain=N][,connect=...] (both feature zenoh; docs/zenoh.md, docs/ros2.md).
    #[arg(long)]
    pub sink: Vec<SinkSpec>,
    /// Stop at the first bad frame instead of skipping it.
    #[arg(long)]
    pub strict: bool,
    /// Seed of a sim: source.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Display size WxH, pixels (TUIO positions are normalised to it; the uinput screen has it).
    #[arg(long)]
    pub display: Option<String>,
    /// Recognise gestures and send them (and their commands) to every sink.
    #[arg(long)]
    pub gestures: bool,
    /// Gesture-to-command bindings (TOML); implies --gestures.
    #[arg(long)]
    pub gesture_map: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<(), String> {
    let Args {
        source,
        calib,
        realtime,
        fault,
        board,
        sink,
        strict,
        seed,
        display,
        gestures,
        gesture_map,
        publish,
        zenoh_config,
    } = args;

    let board = board
        .as_deref()
        .map(omnisurf_runtime::board::Board::load)
        .transpose()
        .map_err(|e| e.to_string())?;
    let sources = match (source.is_empty(), &board) {
        (false, _) => source,
        (true, Some(b)) => vec![RunSource::Frames(b.source.clone())],
        (true, None) => return Err("--source is required".into()),
    };
    let calibs = match (calib.is_empty(), &board) {
        (false, _) => calib,
        (true, Some(b)) => vec![b.calib.clone()],
        (true, None) => return Err("--calib is required".into()),
    };
    let sink = match (sink.is_empty(), &board) {
        (false, _) => sink,
        (true, Some(b)) => b.sinks.clone(),
        (true, None) => vec![SinkSpec::Jsonl(None)],
    };
    let with_config = |text: String| match &zenoh_config {
        Some(file) if !text.contains(",config=") => format!("{text},config={}", file.display()),
        _ => text,
    };
    let sink: Vec<SinkSpec> = sink
        .into_iter()
        .map(|s| match s {
            SinkSpec::Zenoh(text) => SinkSpec::Zenoh(with_config(text)),
            other => other,
        })
        .collect();
    let sources: Vec<RunSource> = sources
        .into_iter()
        .map(|s| match s {
            RunSource::Zenoh(text) => RunSource::Zenoh(with_config(text)),
            other => other,
        })
        .collect();
    let publish = publish.map(with_config);
    let display = match (display, &board) {
        (Some(d), _) => spec::size(&d).map_err(|e| e.to_string())?,
        (None, Some(b)) => b.display,
        (None, None) => (1024, 768),
    };
    // Every file's sensors in order; a surface sensor's map is kept here,
    // borrowed by its detector.
    let loaded = load_calibrations(&calibs).map_err(|e| e.to_string())?;
    if loaded.len() != sources.len() {
        return Err(format!(
            "{} sources for {} calibrated sensors: give one --source per sensor, in order",
            sources.len(),
            loaded.len()
        ));
    }
    let calibrated = loaded
        .iter()
        .map(|(id, l)| (*id, l.calibration()))
        .collect();
    let mut sensors =
        Sensors::new(calibrated, FusionConfig::default()).map_err(|e| e.to_string())?;
    let mut outputs = Outputs::open(&sink, display).map_err(|e| e.to_string())?;
    if gestures || gesture_map.is_some() {
        let map = gesture_map
            .as_deref()
            .map(omnisurf_runtime::gestures::GestureMap::load)
            .transpose()
            .map_err(|e| e.to_string())?
            .unwrap_or_default();
        outputs.gestures = Some(Gestures::new(map));
    }
    let options = RunOptions {
        strict,
        calibration_id: calibration_id(&calibs[0]),
    };
    let remote: Vec<&String> = sources
        .iter()
        .filter_map(|s| match s {
            RunSource::Zenoh(text) => Some(text),
            RunSource::Frames(_) => None,
        })
        .collect();
    if !remote.is_empty() {
        if remote.len() != sources.len() {
            return Err(
                "--source zenoh: cannot be mixed with sources read here: run a sensor node for each camera (--publish)".into(),
            );
        }
        if publish.is_some() {
            return Err("--publish is for a sensor node, not for a fusing node".into());
        }
        return fusing(&remote, &mut sensors, outputs, options);
    }
    let sources: Vec<SourceSpec> = sources
        .into_iter()
        .filter_map(|s| match s {
            RunSource::Frames(f) => Some(f),
            RunSource::Zenoh(_) => None,
        })
        .collect();
    let mut publisher = publish
        .as_deref()
        .map(|text| sensor_node(text, &sensors))
        .transpose()?;
    let mut streams: Vec<Box<dyn FrameStream>> = Vec::new();
    let mut total = 0;
    for spec in &sources {
        if matches!(spec, SourceSpec::V4l2(_) | SourceSpec::OpenNi2(_)) {
            let live = omnisurf_runtime::live::open(spec).map_err(|e| e.to_string())?;
            streams.push(if fault.is_empty() {
                Box::new(live)
            } else {
                Box::new(Faulty::new(live, fault.clone()))
            });
            continue;
        }
        let frames = Sequential::new(spec::open_frames(spec, seed).map_err(|e| e.to_string())?);
        total = total.max(frames.len());
        streams.push(match (realtime, fault.is_empty()) {
            (false, true) => Box::new(frames),
            (false, false) => Box::new(Faulty::new(frames, fault.clone())),
            (true, true) => Box::new(Paced::new(frames)),
            (true, false) => Box::new(Faulty::new(Paced::new(frames), fault.clone())),
        });
    }
    outputs.progress = Some(progress::bar(total as u64, "frames"));
    let mut last = None;
    let summary = run_loop(
        streams,
        &mut sensors,
        &mut outputs,
        options,
        |s, info, _| {
            if let Some(p) = publisher.as_mut() {
                if last != Some(info) {
                    publish_step(p, info, s.step_detections());
                }
            }
            last = Some(info);
        },
    )
    .map_err(|e| e.to_string())?;
    if let Some(bar) = outputs.progress.take() {
        bar.finish_and_clear();
    }
    for (name, stats) in outputs.sinks.close(std::time::Duration::from_secs(2)) {
        eprintln!("sink {name}: {stats:?}");
    }
    #[cfg(feature = "zenoh")]
    for (name, stats) in outputs.zenoh.close(std::time::Duration::from_secs(2)) {
        eprintln!("sink {name}: {stats:?}");
    }
    if let Some(p) = publisher.take() {
        let at = last.unwrap_or(omnisurf_core::io::FrameInfo { index: 0, t_us: 0 });
        close_publisher(p, at, summary.frames);
    }
    eprintln!(
        "{} frames ({} dropped), {} touches, {} events",
        summary.frames, summary.frames_dropped, summary.touches, summary.events
    );
    Ok(())
}

#[cfg(feature = "zenoh")]
type Publisher = omnisurf_runtime::remote::SensorPublisher;
#[cfg(not(feature = "zenoh"))]
type Publisher = std::convert::Infallible;

#[cfg(not(feature = "zenoh"))]
const NO_ZENOH: &str = "this omnisurf was built without Zenoh: rebuild with `cargo build --release -p omnisurf --features zenoh` (docs/zenoh.md)";

/// A sensor node's publisher for `--publish zenoh:...`.
fn sensor_node(text: &str, sensors: &Sensors<'_>) -> Result<Publisher, String> {
    let Some(rest) = text.strip_prefix("zenoh:") else {
        return Err(format!(
            "--publish {text}: expected zenoh:KEYEXPR[,options]"
        ));
    };
    if sensors.len() != 1 {
        return Err(format!(
            "--publish: a sensor node runs one sensor, the calibration gives {}",
            sensors.len()
        ));
    }
    #[cfg(feature = "zenoh")]
    return omnisurf_runtime::remote::SensorPublisher::open(rest, sensors.sensor(0).unwrap_or(0))
        .map_err(|e| e.to_string());
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = rest;
        Err(NO_ZENOH.into())
    }
}

#[cfg(feature = "zenoh")]
fn close_publisher(p: Publisher, at: omnisurf_core::io::FrameInfo, frames: u64) {
    let (up, failures) = p.link();
    let (bytes, stats) = p.close(at, std::time::Duration::from_secs(2));
    eprintln!(
        "publish: {bytes} bytes in {} messages ({} B per frame), link up {up}, {failures} failures, {stats:?}",
        frames + 1,
        bytes / (frames + 1)
    );
}

#[cfg(feature = "zenoh")]
fn publish_step(
    p: &mut Publisher,
    info: omnisurf_core::io::FrameInfo,
    detections: &[omnisurf_core::tracker::Detection],
) {
    p.publish(info, omnisurf_core::wire::Health::Ok, detections);
}

#[cfg(not(feature = "zenoh"))]
fn publish_step(
    p: &mut Publisher,
    _: omnisurf_core::io::FrameInfo,
    _: &[omnisurf_core::tracker::Detection],
) {
    match *p {}
}

#[cfg(not(feature = "zenoh"))]
fn close_publisher(p: Publisher, _: omnisurf_core::io::FrameInfo, _: u64) {
    match p {}
}

/// The fusing node: every source a sensor node's detections.
#[cfg(feature = "zenoh")]
fn fusing(
    texts: &[&String],
    sensors: &mut Sensors<'_>,
    mut outputs: Outputs,
    options: RunOptions,
) -> Result<(), String> {
    let specs = omnisurf_runtime::remote::specs(texts).map_err(|e| e.to_string())?;
    let summary =
        omnisurf_runtime::remote::run_remote(&specs, sensors, &mut outputs, options, |_, _, _| {})
            .map_err(|e| e.to_string())?;
    for (name, stats) in outputs.sinks.close(std::time::Duration::from_secs(2)) {
        eprintln!("sink {name}: {stats:?}");
    }
    for (name, stats) in outputs.zenoh.close(std::time::Duration::from_secs(2)) {
        eprintln!("sink {name}: {stats:?}");
    }
    let (run, d) = (summary.run, summary.dropped);
    eprintln!(
        "{} steps, {} touches, {} events, {} sensors lost; messages dropped: {} malformed, {} of another version, {} from an unknown sensor, {} stale",
        run.frames, run.touches, run.events, run.sources_lost, d.malformed, d.version, d.unknown_sensor, d.stale
    );
    Ok(())
}

#[cfg(not(feature = "zenoh"))]
fn fusing(_: &[&String], _: &mut Sensors<'_>, _: Outputs, _: RunOptions) -> Result<(), String> {
    Err(NO_ZENOH.into())
}
