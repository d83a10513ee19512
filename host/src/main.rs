//! `omnisurf`: depth-camera touch detection from the command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use omnisurf::calib_file::{CalibrationFile, SensorCalibration};
use omnisurf::calibrate::{calibrate_lateral, propose_horizon, LateralOptions};
use omnisurf::cli::{self, SinkSpec, SourceSpec};
use omnisurf::frames::Frames;
use omnisurf::jsonl::JsonlWriter;
use omnisurf::run::{run, RunOptions};
use omnisurf::scenarios;
use omnisurf_core::pipeline::Pipeline;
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

#[derive(Clone, Copy, ValueEnum)]
enum Method {
    /// TR-459: the camera looks along a flat surface.
    Lateral,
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
    },
    /// Detect touches and write events.
    Run {
        /// replay:DIR, fakenect:DIR or sim:SCENARIO.
        #[arg(long)]
        source: SourceSpec,
        /// Calibration file.
        #[arg(long)]
        calib: PathBuf,
        /// jsonl:PATH or jsonl:- (stdout).
        #[arg(long, default_value = "jsonl:-")]
        sink: SinkSpec,
        /// Stop at the first bad frame instead of skipping it.
        #[arg(long)]
        strict: bool,
        /// Seed of a sim: source.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Reproduce the paper's experiments on simulated data.
    Eval {
        /// Detection method.
        method: Method,
        /// JSON report.
        #[arg(long, default_value = "eval-lateral.json")]
        out: PathBuf,
        /// Directory for pictures.
        #[arg(long, default_value = ".")]
        pictures: PathBuf,
        /// Random seed of the simulated sessions.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Minutes of touch episodes and of hovering.
        #[arg(long, default_value_t = 3.0)]
        minutes: f64,
    },
    /// Benchmark the core pipeline against a plain copy of the zone.
    Bench {
        /// Batches to take the median over.
        #[arg(long, default_value_t = 15)]
        batches: usize,
    },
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

fn open_frames(source: &SourceSpec, seed: u64) -> Result<Box<dyn Frames>, String> {
    Ok(match source {
        SourceSpec::Replay(dir) => Box::new(Recording::open(dir).map_err(|e| e.to_string())?),
        SourceSpec::Fakenect(dir) => Box::new(Fakenect::open(dir).map_err(|e| e.to_string())?),
        SourceSpec::Sim(name) => scenarios::lateral(name, seed, 20.0)?.frames,
    })
}

fn execute(command: Command) -> Result<(), String> {
    match command {
        Command::Sim {
            method: Method::Lateral,
            scenario,
            out,
            seed,
            duration,
        } => {
            let mut recorded = scenarios::lateral(&scenario, seed, duration)?;
            let n = scenarios::write(&mut recorded, &out)?;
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
        } => {
            let [near, far] = cli::numbers::<2>(&depth_range, "depth range")?;
            let mut frames = match source {
                SourceSpec::Sim(_) => {
                    return Err(
                        "calibrate reads recordings: expected replay:DIR or fakenect:DIR".into(),
                    )
                }
                s => open_frames(&s, 0)?,
            };
            let (line, zone_rows) = match horizon {
                Some(h) => {
                    let [u1, v1, u2, v2] = cli::numbers::<4>(&h, "horizon")?;
                    ([(u1, v1), (u2, v2)], zone_rows.unwrap_or(24))
                }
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
            let (calib, plane, report) = calibrate_lateral(frames.as_mut(), &targets, &options)
                .map_err(|e| e.to_string())?;
            println!(
                "plane: {} of {} fingertip samples are inliers; touches moved P by {:+.2} mm",
                report.plane_inliers, report.plane_samples, report.height_offset_mm
            );
            println!(
                "homography: {} of {} targets, RMS error {:.2} px",
                report.targets_used, report.targets_given, report.homography_rms_px
            );
            println!(
                "workspace: {} vertices around {} contacts",
                report.workspace_vertices, report.workspace_contacts
            );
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
            sink,
            strict,
            seed,
        } => {
            let file = CalibrationFile::load(&calib).map_err(|e| e.to_string())?;
            let core = file.sensor[0]
                .to_core()
                .map_err(|e| format!("{}: {e}", calib.display()))?;
            let mut pipeline: Box<Pipeline> = Box::new(
                Pipeline::new(core, file.sensor[0].id)
                    .map_err(|e| format!("{}: {e}", calib.display()))?,
            );
            let mut frames = open_frames(&source, seed)?;
            let progress = scenarios::progress(frames.len() as u64, "frames");
            let out: Box<dyn std::io::Write> = match &sink {
                SinkSpec::Jsonl(None) => Box::new(std::io::stdout().lock()),
                SinkSpec::Jsonl(Some(path)) => Box::new(std::io::BufWriter::new(
                    std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?,
                )),
            };
            let mut writer = JsonlWriter::new(out);
            let summary = run(
                frames.as_mut(),
                &mut pipeline,
                Some(&mut writer),
                RunOptions { strict },
                |_, _, _| progress.inc(1),
            )?;
            progress.finish_and_clear();
            eprintln!(
                "{} frames ({} dropped), {} touches, {} events",
                summary.frames, summary.frames_dropped, summary.touches, summary.events
            );
            Ok(())
        }
        Command::Eval {
            method: Method::Lateral,
            out,
            pictures,
            seed,
            minutes,
        } => {
            let report = omnisurf::eval::lateral(seed, minutes, &pictures)?;
            println!("{}", report.table());
            std::fs::write(
                &out,
                serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?,
            )
            .map_err(|e| format!("{}: {e}", out.display()))?;
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Bench { batches } => omnisurf::bench::command(batches),
        Command::Demo { out } => omnisurf::demo::demo(&out),
    }
}
