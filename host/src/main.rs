//! `omnisurf`: depth-camera touch detection from the command line. A thin
//! program over the libraries: each subcommand's options and steps are in
//! its module under `cmd/`; every error ends here, as exit code 2.

mod cmd;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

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

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario and write it as a recording directory.
    Sim(cmd::sim::Args),
    /// Calibrate a sensor from a recording of touches on targets.
    Calibrate(cmd::calibrate::Args),
    /// Detect touches and write events.
    Run(cmd::run::Args),
    /// Write any source to a recording directory (frames, time stamps, camera), to replay later.
    Record(cmd::record::Args),
    /// Print the messages of a capture, flagging bad CRCs, sequence gaps and stale heartbeats.
    Decode(cmd::decode::Args),
    /// Reproduce the paper's experiments on simulated data.
    Eval(cmd::eval::Args),
    /// Benchmark the core pipelines against a plain copy of what they read.
    Bench(cmd::bench::Args),
    /// A web console: the live view of one sensor, or of each sensor of a
    /// fused surface (depth, zone, blobs, touches with ids and trails,
    /// frame rate, drops), pausing and stepping a recording
    /// (docs/console.md).
    Console(cmd::console::Args),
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
    let result = match cli.command {
        Command::Sim(args) => cmd::sim::run(args),
        Command::Calibrate(args) => cmd::calibrate::run(args),
        Command::Run(args) => cmd::run::run(args),
        Command::Record(args) => cmd::record::run(args),
        Command::Decode(args) => cmd::decode::run(args),
        Command::Eval(args) => cmd::eval::run(args),
        Command::Bench(args) => cmd::bench::run(args),
        Command::Console(args) => cmd::console::run(args),
        Command::Devices => {
            print!("{}", omnisurf_runtime::live::devices_report());
            Ok(())
        }
        Command::Demo { out } => omnisurf_eval::demo::demo(&out).map_err(|e| e.to_string()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Every error here is about the input (files, sources, options): exit 2, as clap does.
            eprintln!("omnisurf: {e}");
            ExitCode::from(2)
        }
    }
}
