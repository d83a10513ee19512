//! `omnisurf`: depth-camera touch detection from the command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use omnisurf::calib_file::{CalibrationFile, SensorCalibration};
use omnisurf::calibrate::{calibrate_lateral, propose_horizon, LateralOptions};
use omnisurf::cli::{self, SinkSpec, SourceSpec};
use omnisurf::frames::Frames;
use omnisurf::jsonl::JsonlWriter;
use omnisurf::run::{run, Outputs, RunOptions};
use omnisurf::scenarios;
use omnisurf::sensors::{Calibration, Sensors};
use omnisurf::stream::{Faulty, FrameStream, Paced, Sequential};
use omnisurf_core::fusion::FusionConfig;
use omnisurf_replay::{Fakenect, Recording};

#[derive(Parser)]
#[command(
    name = "omnisurf",
    version,
    about = "Turn a surface into a multi-touch surface with depth cameras"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Method {
    /// TR-459: the camera looks along a flat surface.
    Lateral,
    /// Omni-surface: the camera looks at a surface of any shape.
    Surface,
}

#[derive(Clone, Copy, ValueEnum)]
enum Evaluation {
    /// TR-459's experiments with the lateral method.
    Lateral,
    /// Gesture recognition on scripted simulated sequences.
    Gestures,
    /// Several sensors as one surface: hand-overs on two- and three-sensor arrays.
    Fusion,
    /// The surface method on simulated surfaces (flat, curved, concave, convex, bumpy).
    Surface,
    /// Both methods on randomised rooms, placements, sensors and hands
    /// (`--out` is a directory).
    Robustness,
}

#[derive(Clone, Copy, ValueEnum)]
enum SurfaceModelArg {
    /// B-spline surface fitted to the empty surface (the paper's method).
    Bspline,
    /// Per-pixel background mean and spread (the baseline).
    Background,
}

impl From<SurfaceModelArg> for omnisurf::calibrate_surface::ModelChoice {
    fn from(m: SurfaceModelArg) -> Self {
        match m {
            SurfaceModelArg::Bspline => Self::BSpline,
            SurfaceModelArg::Background => Self::Background,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum CaptureFormat {
    /// COBS-framed binary wire messages, as a serial sink writes them.
    Binary,
    /// SLCAN (Lawicel) text lines.
    Slcan,
    /// candump log lines: `(t) can0 123#DEADBEEF`.
    Candump,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario and write it as a recording directory.
    Sim {
        /// Detection method the scene is made for.
        method: Method,
        /// Scenario name (see `omnisurf sim lateral --scenario list`).
        #[arg(long)]
        scenario: String,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Random seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Length of open-ended scenarios (episodes, hover), seconds.
        #[arg(long, default_value_t = 20.0)]
        duration: f64,
    },
    /// Calibrate a sensor from a recording of touches on targets.
    Calibrate {
        /// Detection method.
        #[arg(long, value_enum)]
        mode: Method,
        /// replay:DIR or fakenect:DIR.
        #[arg(long)]
        source: SourceSpec,
        /// The horizon line L: u1,v1,u2,v2 (image pixels); proposed from the recording when left out.
        #[arg(long)]
        horizon: Option<String>,
        /// Targets CSV: frame_start,frame_end,u,v.
        #[arg(long)]
        targets: PathBuf,
        /// Output calibration file.
        #[arg(long)]
        out: PathBuf,
        /// τh: rows of the zone above L (proposed with L when left out, else 24).
        #[arg(long)]
        zone_rows: Option<u16>,
        /// τa,τc: usable depth range, mm.
        #[arg(long, default_value = "500,2000")]
        depth_range: String,
        /// Workspace Q in display coordinates, u,v;u,v;... (default: hull of the contacts).
        #[arg(long)]
        workspace: Option<String>,
        /// Surface mode: frames of the empty surface at the start of the recording.
        #[arg(long, default_value_t = 30)]
        empty_frames: usize,
        /// Surface mode: E, the RMS error the B-spline fit must reach, mm.
        #[arg(long, default_value_t = 1.5)]
        max_rms: f64,
        /// Surface mode: the surface model.
        #[arg(long, value_enum, default_value = "bspline")]
        model: SurfaceModelArg,
    },
    /// Detect touches and write events.
    Run {
        /// replay:DIR, fakenect:DIR or sim:SCENARIO (or from --board); one per
        /// sensor, in the order of the calibrated sensors, to fuse several.
        #[arg(long, required_unless_present = "board")]
        source: Vec<SourceSpec>,
        /// Calibration file (or from --board); several files' sensors are
        /// joined in order.
        #[arg(long, required_unless_present = "board")]
        calib: Vec<PathBuf>,
        /// Deliver recorded frames at their own pace, as a camera would (the
        /// clock then drives heartbeats and stall detection).
        #[arg(long)]
        realtime: bool,
        /// Inject a fault into every source: lost:A[-B], stall:A[-B],
        /// short:A[-B] or back:A[-B] (frame indices); as many as wanted.
        #[arg(long)]
        fault: Vec<omnisurf::stream::Fault>,
        /// A board profile (boards/NAME/board.toml) giving source, calibration, sinks and display;
        /// options given as well override it.
        #[arg(long)]
        board: Option<PathBuf>,
        /// Where events go, as many as wanted: jsonl:PATH, jsonl:-, stdout,
        /// serial:PATH[@BAUD], can:slcan:PATH[@BITRATE], can:socketcan:IFACE, tuio:[HOST:PORT], uinput[:NAME],
        /// zenoh:KEYEXPR[,connect=ENDPOINT][,listen=ENDPOINT][,mode=peer|client][,wait=MS] (feature zenoh).
        #[arg(long)]
        sink: Vec<SinkSpec>,
        /// Stop at the first bad frame instead of skipping it.
        #[arg(long)]
        strict: bool,
        /// Seed of a sim: source.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Display size WxH, pixels (TUIO positions are normalised to it; the uinput screen has it).
        #[arg(long)]
        display: Option<String>,
        /// Recognise gestures and send them (and their commands) to every sink.
        #[arg(long)]
        gestures: bool,
        /// Gesture-to-command bindings (TOML); implies --gestures.
        #[arg(long)]
        gesture_map: Option<PathBuf>,
    },
    /// Write any source to a recording directory (frames, time stamps, camera), to replay later.
    Record {
        /// replay:DIR, fakenect:DIR, sim:SCENARIO, openni2:URI or v4l2:DEVICE.
        #[arg(long)]
        source: SourceSpec,
        /// The recording directory to write.
        #[arg(long)]
        out: PathBuf,
        /// Stop after this many frames (default: when the source ends).
        #[arg(long)]
        frames: Option<usize>,
        /// Seed of a sim: source.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Print the messages of a capture, flagging bad CRCs, sequence gaps and stale heartbeats.
    Decode {
        /// What the capture holds.
        #[arg(long, value_enum)]
        format: CaptureFormat,
        /// The capture file.
        file: PathBuf,
        /// CAN base identifier (slcan and candump captures).
        #[arg(long, default_value = "0x300")]
        base: String,
        /// CAN identifiers are 29-bit.
        #[arg(long)]
        extended: bool,
    },
    /// Reproduce the paper's experiments on simulated data.
    Eval {
        /// Detection method.
        method: Evaluation,
        /// JSON report.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Directory for pictures.
        #[arg(long, default_value = ".")]
        pictures: PathBuf,
        /// Random seed of the simulated sessions.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Minutes of touch episodes and of hovering.
        #[arg(long, default_value_t = 3.0)]
        minutes: f64,
        /// Hand-overs per sensor array (fusion).
        #[arg(long, default_value_t = 120)]
        crossings: usize,
        /// Surface evaluation: seconds of session per surface type and view.
        #[arg(long, default_value_t = 80.0)]
        seconds: f32,
        /// Surface evaluation: the surface model.
        #[arg(long, value_enum, default_value = "bspline")]
        model: SurfaceModelArg,
        /// Surface evaluation: surface types (comma-separated; default all).
        #[arg(long, value_delimiter = ',')]
        surfaces: Vec<String>,
        /// Robustness: randomised rigs per method and surface type.
        #[arg(long, default_value_t = 5)]
        rigs: usize,
        /// Robustness: write each rig's calibration session to OUT/KIND-I/.
        #[arg(long)]
        keep_recordings: bool,
        /// Robustness: leave out room, objects and/or noise (comma-separated).
        #[arg(long, value_delimiter = ',')]
        without: Vec<String>,
    },
    /// Benchmark the core pipelines against a plain copy of what they read.
    Bench {
        /// Batches to take the median over.
        #[arg(long, default_value_t = 15)]
        batches: usize,
        /// Only this method's rows (default: both).
        #[arg(long, value_enum)]
        method: Option<Method>,
    },
    /// A web console: the live view of one sensor (depth, zone, blobs,
    /// touches with ids and trails, frame rate, drops), pausing and stepping
    /// a recording (docs/console.md).
    Console {
        /// replay:DIR, fakenect:DIR, sim:SCENARIO, v4l2:DEVICE or openni2:URI.
        #[arg(long)]
        source: SourceSpec,
        /// Calibration file of that sensor (without it only the depth image is shown).
        #[arg(long)]
        calib: Option<PathBuf>,
        /// Address and port to listen on; any address but 127.0.0.1 or ::1
        /// needs the token printed with the URL.
        #[arg(long, default_value = omnisurf::console::DEFAULT_LISTEN)]
        listen: std::net::SocketAddr,
        /// Display size WxH, pixels (the extent of the touch view).
        #[arg(long, default_value = "1024x768")]
        display: String,
        /// Seed of a sim: source.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// List the live depth sources this build can open (V4L2 nodes, OpenNI2
    /// devices, known USB depth cameras) and the --source for each.
    Devices,
    /// Simulate, calibrate, run and draw: no hardware, no arguments.
    Demo {
        /// Where demo.png and the recordings go.
        #[arg(long, default_value = "omnisurf-demo")]
        out: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match execute(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Every error here is about the input (files, sources, options): exit 2, as clap does.
            eprintln!("omnisurf: {e}");
            ExitCode::from(2)
        }
    }
}

/// A sensor's calibration as loaded, owning what its detector borrows.
#[allow(clippy::large_enum_variant)] // one per sensor, made once
enum Loaded {
    Lateral(omnisurf_core::calib::LateralCalibration),
    Surface(
        omnisurf_core::surface_pipeline::SurfaceCalibration,
        omnisurf::calibrate_surface::MapBuffers,
    ),
}

fn open_frames(source: &SourceSpec, seed: u64) -> Result<Box<dyn Frames + Send>, String> {
    Ok(match source {
        SourceSpec::Replay(dir) => Box::new(Recording::open(dir).map_err(|e| e.to_string())?),
        SourceSpec::Fakenect(dir) => Box::new(Fakenect::open(dir).map_err(|e| e.to_string())?),
        SourceSpec::Sim(name) => scenarios::lateral(name, seed, 20.0)?.frames,
        SourceSpec::V4l2(_) | SourceSpec::OpenNi2(_) => {
            return Err("live sources are read in order by `omnisurf run` only".into())
        }
    })
}

/// Opens every sink named on the command line.
fn outputs(specs: &[SinkSpec], (width, height): (u32, u32)) -> Result<Outputs, String> {
    let mut out = Outputs::default();
    for spec in specs {
        match spec {
            SinkSpec::Jsonl(path) if out.jsonl.is_some() => {
                return Err(format!(
                    "only one jsonl sink is allowed (a second one: {path:?})"
                ))
            }
            SinkSpec::Jsonl(None) => {
                out.jsonl = Some(JsonlWriter::new(Box::new(std::io::stdout())))
            }
            SinkSpec::Jsonl(Some(path)) => {
                let file =
                    std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
                out.jsonl = Some(JsonlWriter::new(Box::new(std::io::BufWriter::new(file))));
            }
            SinkSpec::Stdout => out.human = Some(Box::new(std::io::stdout())),
            SinkSpec::Serial(rest) => {
                let config = omnisurf_serial::SerialConfig::from_spec(rest)?;
                out.sinks.add(
                    omnisurf_serial::spawn(config).map_err(|e| format!("serial:{rest}: {e}"))?,
                );
            }
            SinkSpec::Can(rest) => out.sinks.add(omnisurf_can::spawn_spec(rest)?),
            SinkSpec::Tuio(rest) => {
                let config =
                    omnisurf_tuio::TuioConfig::from_spec(rest, width as f32, height as f32)?;
                out.sinks
                    .add(omnisurf_tuio::spawn(config).map_err(|e| format!("tuio:{rest}: {e}"))?);
            }
            SinkSpec::Uinput(name) => {
                let config = omnisurf_uinput::UinputConfig::from_spec(name, width, height)?;
                out.sinks.add(
                    omnisurf_uinput::spawn(config).map_err(|e| format!("uinput:{name}: {e}"))?,
                );
            }
            #[cfg(feature = "zenoh")]
            SinkSpec::Zenoh(rest) => out.zenoh.add(rest)?,
            #[cfg(not(feature = "zenoh"))]
            SinkSpec::Zenoh(rest) => {
                return Err(format!(
                    "zenoh:{rest}: this build has no Zenoh (build with --features zenoh)"
                ))
            }
        }
    }
    Ok(out)
}

/// A calibration's identifier for heartbeats: a hash of the file's bytes,
/// so a receiver can tell when the sensor was recalibrated.
fn calibration_id(path: &std::path::Path) -> u32 {
    let bytes = std::fs::read(path).unwrap_or_default();
    // FNV-1a.
    bytes.iter().fold(0x811c_9dc5u32, |h, &b| {
        (h ^ u32::from(b)).wrapping_mul(0x0100_0193)
    })
}

fn execute(command: Command) -> Result<(), String> {
    match command {
        Command::Sim {
            method: Method::Surface,
            scenario,
            out,
            seed,
            duration,
        } => {
            let n = omnisurf::surface_cli::write_sim(&scenario, seed, duration, &out)?;
            println!("wrote {n} frames of `{scenario}` to {}", out.display());
            Ok(())
        }
        Command::Calibrate {
            mode: Method::Surface,
            source,
            targets,
            out,
            workspace,
            empty_frames,
            max_rms,
            model,
            ..
        } => {
            let mut frames = match source {
                SourceSpec::Sim(_) => {
                    return Err(
                        "calibrate reads recordings: expected replay:DIR or fakenect:DIR".into(),
                    )
                }
                s => open_frames(&s, 0)?,
            };
            let targets = omnisurf_replay::read_targets(&targets).map_err(|e| e.to_string())?;
            let options = omnisurf::calibrate_surface::SurfaceOptions {
                empty_frames,
                fit: omnisurf::bspline_fit::FitOptions {
                    max_rms_mm: max_rms,
                    ..Default::default()
                },
                model: model.into(),
                workspace_uv: workspace.as_deref().map(cli::polygon).transpose()?,
                ..Default::default()
            };
            omnisurf::surface_cli::calibrate(frames.as_mut(), &targets, &options, &out)
        }
        Command::Sim {
            method: Method::Lateral,
            scenario,
            out,
            seed,
            duration,
        } => {
            let recorded = scenarios::lateral(&scenario, seed, duration)?;
            let n = scenarios::write(&recorded, &out)?;
            println!("wrote {n} frames of `{scenario}` to {}", out.display());
            if !recorded.targets.is_empty() {
                println!("targets: {}", out.join("targets.csv").display());
                println!("horizon: {}", scenarios::horizon_arg(&recorded));
                println!("zone rows: {}", recorded.zone_rows);
                println!(
                    "depth range: {:.0},{:.0}",
                    recorded.depth_range_mm.0, recorded.depth_range_mm.1
                );
            }
            Ok(())
        }
        Command::Calibrate {
            mode: Method::Lateral,
            source,
            horizon,
            targets,
            out,
            zone_rows,
            depth_range,
            workspace,
            ..
        } => {
            let [near, far] = cli::numbers::<2>(&depth_range, "depth range")?;
            let horizon = horizon
                .as_deref()
                .map(|h| cli::numbers::<4>(h, "horizon"))
                .transpose()?;
            let mut frames = match source {
                SourceSpec::Sim(_) | SourceSpec::V4l2(_) | SourceSpec::OpenNi2(_) => {
                    return Err(
                        "calibrate reads recordings: expected replay:DIR or fakenect:DIR \
                         (record a live source first)"
                            .into(),
                    )
                }
                s => open_frames(&s, 0)?,
            };
            let (line, zone_rows) = match horizon {
                Some([u1, v1, u2, v2]) => ([(u1, v1), (u2, v2)], zone_rows.unwrap_or(24)),
                None => {
                    let p =
                        propose_horizon(frames.as_mut(), (near, far)).map_err(|e| e.to_string())?;
                    let [(u1, v1), (u2, v2)] = p.line;
                    println!(
                        "horizon (proposed from {} fingertip bottoms): {u1:.1},{v1:.1},{u2:.1},{v2:.1}; zone rows {}",
                        p.samples, p.rows
                    );
                    (p.line, zone_rows.unwrap_or(p.rows))
                }
            };
            let targets = omnisurf_replay::read_targets(&targets).map_err(|e| e.to_string())?;
            let options = LateralOptions {
                horizon: line,
                zone_rows,
                depth_range_mm: (near, far),
                workspace_uv: workspace.as_deref().map(cli::polygon).transpose()?,
                ..LateralOptions::default()
            };
            let unit = frames.camera().depth_unit_mm;
            let result = calibrate_lateral(frames.as_mut(), &targets, &options);
            let missed = result
                .as_ref()
                .map_or(true, |(_, _, r)| r.targets_used < r.targets_given);
            // A zone given by hand that misses targets: say what the
            // recording proposes.
            let hint = if horizon.is_some() && missed {
                match propose_horizon(frames.as_mut(), (near, far)) {
                    Ok(p) => format!(
                        "\nthe given zone (L, {zone_rows} rows, depth {near:.0}-{far:.0} mm) misses \
                         targets; the recording proposes --horizon {:.1},{:.1},{:.1},{:.1} \
                         --zone-rows {} (or leave --horizon out)",
                        p.line[0].0, p.line[0].1, p.line[1].0, p.line[1].1, p.rows
                    ),
                    Err(e) => format!("\nno zone could be proposed either: {e}"),
                }
            } else {
                String::new()
            };
            let (calib, plane, report) = result.map_err(|e| format!("{e}{hint}"))?;
            if !hint.is_empty() {
                eprintln!("warning: {}", hint.trim_start());
            }
            println!(
                "plane: {} of {} fingertip samples are inliers; touches moved P by {:+.2} mm",
                report.plane_inliers, report.plane_samples, report.height_offset_mm
            );
            println!(
                "homography: {} of {} targets, RMS error {:.2} px{}",
                report.targets_used,
                report.targets_given,
                report.homography_rms_px,
                omnisurf::targets::TouchList(&report.touches)
            );
            println!(
                "workspace: {} vertices around {} contacts",
                report.workspace_vertices, report.workspace_contacts
            );
            for m in &calib.masked {
                println!(
                    "masked: a thing lying in the zone at ({:.0}, {:.0}) mm, nothing within {:.0} mm of it is a touch",
                    m.x_mm, m.y_mm, m.radius_mm
                );
            }
            let sensor = SensorCalibration::from_core(
                0,
                unit,
                &calib,
                plane,
                report.homography_rms_px,
                report.targets_used as u32,
            );
            CalibrationFile {
                version: omnisurf::calib_file::VERSION,
                sensor: vec![sensor],
            }
            .save(&out)
            .map_err(|e| e.to_string())?;
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Run {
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
        } => {
            let board = board
                .as_deref()
                .map(omnisurf::board::Board::load)
                .transpose()?;
            let sources = match (source.is_empty(), &board) {
                (false, _) => source,
                (true, Some(b)) => vec![b.source.clone()],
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
            let display = match (display, &board) {
                (Some(d), _) => cli::size(&d)?,
                (None, Some(b)) => b.display,
                (None, None) => (1024, 768),
            };
            // Every file's sensors in order; a surface sensor's map is kept
            // here, borrowed by its detector.
            let mut loaded = Vec::new();
            for path in &calibs {
                let file = CalibrationFile::load(path).map_err(|e| e.to_string())?;
                for sensor in &file.sensor {
                    let here = |e: String| format!("{}: {e}", path.display());
                    loaded.push(match sensor.mode {
                        omnisurf::calib_file::Mode::Surface => {
                            let (core, maps) = omnisurf::surface_cli::load(sensor, path)?;
                            (sensor.id, Loaded::Surface(core, maps))
                        }
                        omnisurf::calib_file::Mode::Lateral => {
                            (sensor.id, Loaded::Lateral(sensor.to_core().map_err(here)?))
                        }
                    });
                }
            }
            if loaded.len() != sources.len() {
                return Err(format!(
                    "{} sources for {} calibrated sensors: give one --source per sensor, in order",
                    sources.len(),
                    loaded.len()
                ));
            }
            let calibrated = loaded
                .iter()
                .map(|(id, l)| {
                    let c = match l {
                        Loaded::Lateral(c) => Calibration::Lateral(c.clone()),
                        Loaded::Surface(c, maps) => Calibration::Surface(c.clone(), maps.map()),
                    };
                    (*id, c)
                })
                .collect();
            let mut sensors = Sensors::new(calibrated, FusionConfig::default())?;
            let mut outputs = outputs(&sink, display)?;
            if gestures || gesture_map.is_some() {
                let map = gesture_map
                    .as_deref()
                    .map(omnisurf::gestures::GestureMap::load)
                    .transpose()?
                    .unwrap_or_default();
                outputs.gestures = Some(omnisurf::run::Gestures::new(map));
            }
            let mut streams: Vec<Box<dyn FrameStream>> = Vec::new();
            let mut total = 0;
            for spec in &sources {
                if matches!(spec, SourceSpec::V4l2(_) | SourceSpec::OpenNi2(_)) {
                    let live = omnisurf::live::open(spec)?;
                    streams.push(if fault.is_empty() {
                        Box::new(live)
                    } else {
                        Box::new(Faulty::new(live, fault.clone()))
                    });
                    continue;
                }
                let frames = Sequential::new(open_frames(spec, seed)?);
                total = total.max(frames.len());
                streams.push(match (realtime, fault.is_empty()) {
                    (false, true) => Box::new(frames),
                    (false, false) => Box::new(Faulty::new(frames, fault.clone())),
                    (true, true) => Box::new(Paced::new(frames)),
                    (true, false) => Box::new(Faulty::new(Paced::new(frames), fault.clone())),
                });
            }
            outputs.progress = Some(scenarios::progress(total as u64, "frames"));
            let options = RunOptions {
                strict,
                calibration_id: calibration_id(&calibs[0]),
            };
            let summary = run(streams, &mut sensors, &mut outputs, options, |_, _, _| {})?;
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
            eprintln!(
                "{} frames ({} dropped), {} touches, {} events",
                summary.frames, summary.frames_dropped, summary.touches, summary.events
            );
            Ok(())
        }
        Command::Record {
            source,
            out,
            frames,
            seed,
        } => {
            // A live source has no length: it is recorded until --frames or its end.
            let (mut stream, len): (Box<dyn FrameStream>, Option<usize>) =
                if matches!(source, SourceSpec::V4l2(_) | SourceSpec::OpenNi2(_)) {
                    (Box::new(omnisurf::live::open(&source)?), None)
                } else {
                    let stream = Sequential::new(open_frames(&source, seed)?);
                    let len = stream.len();
                    (Box::new(stream), Some(len))
                };
            let total = match len {
                Some(n) => frames.unwrap_or(n).min(n),
                None => frames.unwrap_or(0),
            };
            let progress = scenarios::progress(total as u64, "frames");
            let summary = omnisurf::record::record(stream.as_mut(), &out, frames, |s| {
                progress.set_position(s.frames as u64)
            })?;
            progress.finish_and_clear();
            println!(
                "{}: {} frames ({} damaged, not written; source lost {} times)",
                out.display(),
                summary.frames,
                summary.bad,
                summary.lost
            );
            Ok(())
        }
        Command::Decode {
            format,
            file,
            base,
            extended,
        } => {
            let bytes = std::fs::read(&file).map_err(|e| format!("{}: {e}", file.display()))?;
            let stdout = std::io::stdout().lock();
            let io = |e: std::io::Error| format!("writing: {e}");
            match format {
                CaptureFormat::Binary => {
                    omnisurf_serial::decode::decode_to(&bytes, stdout).map_err(io)?;
                }
                CaptureFormat::Slcan | CaptureFormat::Candump => {
                    let text = String::from_utf8_lossy(&bytes);
                    let base = u32::from_str_radix(base.trim_start_matches("0x"), 16)
                        .map_err(|_| format!("base `{base}`: expected a hexadecimal CAN identifier such as 0x300"))?;
                    let ids = omnisurf_core::wire::can::CanConfig::new_checked(base, extended)
                        .map_err(|e| e.to_string())?;
                    let decoded = match format {
                        CaptureFormat::Slcan => omnisurf_can::decode::decode_slcan(&text, ids),
                        _ => omnisurf_can::decode::decode_candump(&text, ids),
                    };
                    omnisurf_can::decode::write_report(&decoded, stdout).map_err(io)?;
                }
            }
            Ok(())
        }
        Command::Eval {
            method,
            out,
            pictures,
            seed,
            minutes,
            crossings,
            seconds,
            model,
            surfaces,
            rigs,
            keep_recordings,
            without,
        } => {
            let (json, table, name) = match method {
                Evaluation::Robustness => {
                    let dir = out.clone().unwrap_or_else(|| PathBuf::from("robustness"));
                    let kinds = omnisurf_sim::SurfaceKind::ALL
                        .into_iter()
                        .filter(|k| surfaces.is_empty() || surfaces.iter().any(|s| s == k.name()))
                        .collect::<Vec<_>>();
                    let report = omnisurf::eval_robustness::robustness(
                        &omnisurf::eval_robustness::RobustOptions {
                            rigs,
                            seed,
                            out: dir.clone(),
                            keep_recordings,
                            lateral: surfaces.is_empty() || surfaces.iter().any(|s| s == "lateral"),
                            surfaces: kinds,
                            without,
                        },
                    )?;
                    let json = serde_json::to_string_pretty(&report);
                    println!("{}", report.table());
                    let path = dir.join("eval-robustness.json");
                    std::fs::write(&path, json.map_err(|e| e.to_string())?)
                        .map_err(|e| format!("{}: {e}", path.display()))?;
                    println!("wrote {}", path.display());
                    return Ok(());
                }
                Evaluation::Surface => {
                    let kinds = omnisurf_sim::SurfaceKind::ALL
                        .into_iter()
                        .filter(|k| surfaces.is_empty() || surfaces.iter().any(|s| s == k.name()))
                        .collect::<Vec<_>>();
                    if kinds.is_empty() {
                        return Err(format!(
                            "--surfaces: none of {surfaces:?} is flat, curved, concave, convex or bumpy"
                        ));
                    }
                    let report = omnisurf::eval_surface::surface(
                        seed,
                        seconds,
                        model.into(),
                        &kinds,
                        &pictures,
                    )?;
                    (
                        serde_json::to_string_pretty(&report),
                        report.table(),
                        "eval-surface.json",
                    )
                }
                Evaluation::Lateral => {
                    let report = omnisurf::eval::lateral(seed, minutes, &pictures)?;
                    (
                        serde_json::to_string_pretty(&report),
                        report.table(),
                        "eval-lateral.json",
                    )
                }
                Evaluation::Gestures => {
                    let report = omnisurf::eval_gestures::gestures(seed, &pictures)?;
                    (
                        serde_json::to_string_pretty(&report),
                        report.table(),
                        "eval-gestures.json",
                    )
                }
                Evaluation::Fusion => {
                    let report = omnisurf::eval_fusion::fusion(seed, crossings, &pictures)?;
                    (
                        serde_json::to_string_pretty(&report),
                        report.table(),
                        "eval-fusion.json",
                    )
                }
            };
            println!("{table}");
            let out = out.unwrap_or_else(|| PathBuf::from(name));
            std::fs::write(&out, json.map_err(|e| e.to_string())?)
                .map_err(|e| format!("{}: {e}", out.display()))?;
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Bench { batches, method } => {
            if method != Some(Method::Surface) {
                omnisurf::bench::command(batches)?;
            }
            if method != Some(Method::Lateral) {
                omnisurf::bench_surface::command(batches)?;
            }
            Ok(())
        }
        Command::Console {
            source,
            calib,
            listen,
            display,
            seed,
        } => omnisurf::console::serve(&omnisurf::console::ConsoleOptions {
            source,
            calib,
            listen,
            display: cli::size(&display)?,
            seed,
        }),
        Command::Devices => {
            print!("{}", omnisurf::live::devices_report());
            Ok(())
        }
        Command::Demo { out } => omnisurf::demo::demo(&out),
    }
}
