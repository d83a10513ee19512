//! `omnisurf eval`: the evaluations on simulated sessions, a table and a
//! JSON report.

use std::path::PathBuf;

use super::SurfaceModelArg;

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Evaluation {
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

#[derive(clap::Args)]
pub struct Args {
    /// Detection method.
    pub method: Evaluation,
    /// JSON report.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Directory for pictures.
    #[arg(long, default_value = ".")]
    pub pictures: PathBuf,
    /// Random seed of the simulated sessions.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Minutes of touch episodes and of hovering.
    #[arg(long, default_value_t = 3.0)]
    pub minutes: f64,
    /// Hand-overs per sensor array (fusion).
    #[arg(long, default_value_t = 120)]
    pub crossings: usize,
    /// Surface evaluation: seconds of session per surface type and view.
    #[arg(long, default_value_t = 80.0)]
    pub seconds: f32,
    /// Surface evaluation: the surface model.
    #[arg(long, value_enum, default_value = "bspline")]
    pub model: SurfaceModelArg,
    /// Surface evaluation: surface types (comma-separated; default all).
    #[arg(long, value_delimiter = ',')]
    pub surfaces: Vec<String>,
    /// Robustness: randomised rigs per method and surface type.
    #[arg(long, default_value_t = 5)]
    pub rigs: usize,
    /// Robustness: write each rig's calibration session to OUT/KIND-I/.
    #[arg(long)]
    pub keep_recordings: bool,
    /// Robustness: leave out room, objects and/or noise (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub without: Vec<String>,
}

/// The surface types `--surfaces` names (all when it names none), and
/// whether it names the lateral method (robustness only). A name that is
/// none of them is refused, not left out in silence.
fn chosen_surfaces(
    names: &[String],
    lateral_allowed: bool,
) -> Result<(Vec<omnisurf_sim::SurfaceKind>, bool), String> {
    let all = omnisurf_sim::SurfaceKind::ALL;
    let known = |n: &str| all.iter().any(|k| k.name() == n) || (lateral_allowed && n == "lateral");
    if let Some(bad) = names.iter().find(|n| !known(n)) {
        let mut choices: Vec<&str> = all.iter().map(|k| k.name()).collect();
        if lateral_allowed {
            choices.push("lateral");
        }
        return Err(format!(
            "--surfaces: {bad:?} is none of {}",
            choices.join(", ")
        ));
    }
    let kinds = all
        .into_iter()
        .filter(|k| names.is_empty() || names.iter().any(|s| s == k.name()))
        .collect();
    Ok((
        kinds,
        names.is_empty() || names.iter().any(|s| s == "lateral"),
    ))
}

pub fn run(args: Args) -> Result<(), String> {
    let Args {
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
    } = args;

    let (json, table, name) = match method {
        Evaluation::Robustness => {
            let dir = out.clone().unwrap_or_else(|| PathBuf::from("robustness"));
            let (kinds, lateral) = chosen_surfaces(&surfaces, true)?;
            let report = omnisurf_eval::eval_robustness::robustness(
                &omnisurf_eval::eval_robustness::RobustOptions {
                    rigs,
                    seed,
                    out: dir.clone(),
                    keep_recordings,
                    lateral,
                    surfaces: kinds,
                    without,
                },
            )
            .map_err(|e| e.to_string())?;
            let json = serde_json::to_string_pretty(&report);
            println!("{}", report.table());
            let path = dir.join("eval-robustness.json");
            std::fs::write(&path, json.map_err(|e| e.to_string())?)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            println!("wrote {}", path.display());
            return Ok(());
        }
        Evaluation::Surface => {
            let (kinds, _) = chosen_surfaces(&surfaces, false)?;
            let report = omnisurf_eval::eval_surface::surface(
                seed,
                seconds,
                model.into(),
                &kinds,
                &pictures,
            )
            .map_err(|e| e.to_string())?;
            (
                serde_json::to_string_pretty(&report),
                report.table(),
                "eval-surface.json",
            )
        }
        Evaluation::Lateral => {
            let report = omnisurf_eval::eval::lateral(seed, minutes, &pictures)
                .map_err(|e| e.to_string())?;
            (
                serde_json::to_string_pretty(&report),
                report.table(),
                "eval-lateral.json",
            )
        }
        Evaluation::Gestures => {
            let report = omnisurf_eval::eval_gestures::gestures(seed, &pictures)
                .map_err(|e| e.to_string())?;
            (
                serde_json::to_string_pretty(&report),
                report.table(),
                "eval-gestures.json",
            )
        }
        Evaluation::Fusion => {
            let report = omnisurf_eval::eval_fusion::fusion(seed, crossings, &pictures)
                .map_err(|e| e.to_string())?;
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
