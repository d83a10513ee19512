//! `omnisurf sim`: a simulated scenario written as a recording directory.

use std::path::PathBuf;

use omnisurf_runtime::scenarios;

use super::Method;

#[derive(clap::Args)]
pub struct Args {
    /// Detection method the scene is made for.
    pub method: Method,
    /// Scenario name (see `omnisurf sim lateral --scenario list`).
    #[arg(long)]
    pub scenario: String,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Length of open-ended scenarios (episodes, hover), seconds.
    #[arg(long, default_value_t = 20.0)]
    pub duration: f64,
}

pub fn run(args: Args) -> Result<(), String> {
    match args.method {
        Method::Surface => surface(args),
        Method::Lateral => lateral(args),
    }
}

fn surface(args: Args) -> Result<(), String> {
    let Args {
        scenario,
        out,
        seed,
        duration,
        ..
    } = args;

    let n = scenarios::write_surface(&scenario, seed, duration, &out).map_err(|e| e.to_string())?;
    println!("wrote {n} frames of `{scenario}` to {}", out.display());
    Ok(())
}

fn lateral(args: Args) -> Result<(), String> {
    let Args {
        scenario,
        out,
        seed,
        duration,
        ..
    } = args;

    let recorded = scenarios::lateral(&scenario, seed, duration).map_err(|e| e.to_string())?;
    let n = scenarios::write(&recorded, &out).map_err(|e| e.to_string())?;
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
