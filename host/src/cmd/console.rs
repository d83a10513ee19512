//! `omnisurf console`: the live web view of one sensor.

use std::path::PathBuf;

use omnisurf_runtime::spec::{self, SourceSpec};

#[derive(clap::Args)]
pub struct Args {
    /// replay:DIR, fakenect:DIR, sim:SCENARIO, v4l2:DEVICE or openni2:URI.
    #[arg(long)]
    pub source: SourceSpec,
    /// Calibration file of that sensor (without it only the depth image is shown).
    #[arg(long)]
    pub calib: Option<PathBuf>,
    /// Address and port to listen on; any address but 127.0.0.1 or ::1
    /// needs the token printed with the URL.
    #[arg(long, default_value = omnisurf_console::DEFAULT_LISTEN)]
    pub listen: std::net::SocketAddr,
    /// Display size WxH, pixels (the extent of the touch view).
    #[arg(long, default_value = "1024x768")]
    pub display: String,
    /// Seed of a sim: source.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

pub fn run(args: Args) -> Result<(), String> {
    let Args {
        source,
        calib,
        listen,
        display,
        seed,
    } = args;

    omnisurf_console::serve(&omnisurf_console::ConsoleOptions {
        source,
        calib,
        listen,
        display: spec::size(&display)?,
        seed,
    })
}
