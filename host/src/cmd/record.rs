//! `omnisurf record`: any source written to a recording directory.

use std::path::PathBuf;

use omnisurf_frames::{FrameStream, Sequential};
use omnisurf_runtime::progress;
use omnisurf_runtime::spec::{self, SourceSpec};

#[derive(clap::Args)]
pub struct Args {
    /// replay:DIR, fakenect:DIR, sim:SCENARIO, openni2:URI or v4l2:DEVICE.
    #[arg(long)]
    pub source: SourceSpec,
    /// The recording directory to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Stop after this many frames (default: when the source ends).
    #[arg(long)]
    pub frames: Option<usize>,
    /// Seed of a sim: source.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

pub fn run(args: Args) -> Result<(), String> {
    let Args {
        source,
        out,
        frames,
        seed,
    } = args;

    // A live source has no length: it is recorded until --frames or its end.
    let (mut stream, len): (Box<dyn FrameStream>, Option<usize>) =
        if matches!(source, SourceSpec::V4l2(_) | SourceSpec::OpenNi2(_)) {
            let live = omnisurf_runtime::live::open(&source).map_err(|e| e.to_string())?;
            (Box::new(live), None)
        } else {
            let stream =
                Sequential::new(spec::open_frames(&source, seed).map_err(|e| e.to_string())?);
            let len = stream.len();
            (Box::new(stream), Some(len))
        };
    let total = match len {
        Some(n) => frames.unwrap_or(n).min(n),
        None => frames.unwrap_or(0),
    };
    let progress = progress::bar(total as u64, "frames");
    let summary = omnisurf_runtime::record::record(stream.as_mut(), &out, frames, |s| {
        progress.set_position(s.frames as u64)
    })
    .map_err(|e| e.to_string())?;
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
