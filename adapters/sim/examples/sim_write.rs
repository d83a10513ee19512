//! Writes a scenario as a recording directory:
//! `cargo run -p omnisurf-sim --release --example sim_write -- RIG SCENARIO DIR [SEED] [SECONDS]`
//! with RIG `wall` or `bench` and SCENARIO one of calibration, grid,
//! sensitivity, episodes, hover, multi2, multi3, fig4, demo.

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use omnisurf_sim::{Rig, Scenario};

fn scenario(rig: &Rig, name: &str, seed: u64, secs: f32) -> Option<Scenario> {
    Some(match name {
        "calibration" => omnisurf_sim::calibration(rig, seed),
        "grid" => omnisurf_sim::grid_on(rig, seed),
        "sensitivity" => omnisurf_sim::sensitivity_on(rig, seed),
        "episodes" => omnisurf_sim::episodes(rig, secs, seed),
        "hover" => omnisurf_sim::hover(rig, secs, seed),
        "multi2" => omnisurf_sim::multi2(rig, seed),
        "multi3" => omnisurf_sim::multi3(rig, seed),
        "fig4" => omnisurf_sim::fig4(rig, seed),
        "demo" => omnisurf_sim::demo(rig, seed),
        _ => return None,
    })
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(rig), Some(name), Some(dir)) = (args.first(), args.get(1), args.get(2)) else {
        eprintln!("usage: sim_write wall|bench SCENARIO DIR [SEED] [SECONDS]");
        return ExitCode::FAILURE;
    };
    let rig = if rig == "bench" {
        Rig::bench()
    } else {
        Rig::wall()
    };
    let seed = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let secs = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(60.0);
    let Some(scen) = scenario(&rig, name, seed, secs) else {
        eprintln!("unknown scenario {name}");
        return ExitCode::FAILURE;
    };
    let t = Instant::now();
    match omnisurf_sim::write_scenario(&scen, Path::new(dir)) {
        Ok(n) => {
            let s = t.elapsed().as_secs_f64();
            println!(
                "{}: {n} frames to {dir} in {s:.1} s ({:.0} frames/s)",
                scen.name,
                n as f64 / s
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::FAILURE
        }
    }
}
