//! How far the surface calibration's touches are from the simulator's
//! truth: per target, the contact found (the median over its hold, surface
//! frame) less the true contact, mm; and H against the truth over a 16 x 10
//! grid of the display, px RMS. Flat and curved surfaces, both views.
//!
//! `cargo run --release -p omnisurf-eval --example tip_truth -- 1,2,3`
//! (the seeds; `VIEW=above` or `VIEW=angled` for one view).
use nalgebra::{Vector2, Vector3};
use omnisurf_calib::calibrate_surface::ModelChoice;
use omnisurf_sim::{surface_rig, SurfaceKind, View};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seeds: Vec<u64> = match std::env::args().nth(1) {
        Some(s) => s.split(',').map(str::parse).collect::<Result<_, _>>()?,
        None => vec![1, 2, 3],
    };
    let mut all = Vec::new();
    let views: Vec<View> = match std::env::var("VIEW").as_deref() {
        Ok("above") => vec![View::Above],
        Ok("angled") => vec![View::Angled],
        _ => View::ALL.to_vec(),
    };
    for kind in [SurfaceKind::Flat, SurfaceKind::Curved] {
        for &view in &views {
            let rig = surface_rig(kind, view);
            for &seed in &seeds {
                let (cal, _) =
                    omnisurf_eval::eval_surface::calibrate_rig(&rig, ModelChoice::BSpline, seed)?;
                let t = &cal.calib.to_surface;
                let truth = |u: f32, v: f32| {
                    let (x, y) = rig.display.from_uv(u, v);
                    let w = Vector3::new(x, y, rig.relief.height(x, y));
                    t.apply(&rig.pose.world_to_camera(&w)).xy()
                };
                let mut sum = 0.0;
                let mut errs = String::new();
                for touch in &cal.report.touches {
                    let Some(c) = touch.contact else { continue };
                    let d = c - truth(touch.target.u, touch.target.v);
                    sum += d.norm_squared();
                    errs += &format!(" ({:+.1},{:+.1})", d.x, d.y);
                }
                let n = cal.report.touches.len() as f32;
                // H vs truth over a 16x10 grid of the display.
                let (w, h) = (
                    f32::from(rig.display.width_px),
                    f32::from(rig.display.height_px),
                );
                let mut hs = 0.0;
                let mut k = 0;
                for i in 0..16 {
                    for j in 0..10 {
                        let (u, v) = (w * (i as f32 + 0.5) / 16.0, h * (j as f32 + 0.5) / 10.0);
                        let q = cal
                            .calib
                            .homography
                            .apply(&truth(u, v))
                            .ok_or("H maps a grid point to infinity")?;
                        hs += (q - Vector2::new(u, v)).norm_squared();
                        k += 1;
                    }
                }
                let hrms = (hs / k as f32).sqrt();
                let crms = (sum / n).sqrt();
                all.push((format!("{:?}-{:?}", kind, view), hrms, crms));
                println!("{:?} {:?} seed {seed}: H vs truth {hrms:.2} px, contacts {crms:.2} mm RMS, H rms {:.2};{errs}", kind, view, cal.report.homography_rms_px);
            }
        }
    }
    for name in ["Flat-Above", "Flat-Angled", "Curved-Above", "Curved-Angled"] {
        let v: Vec<_> = all.iter().filter(|a| a.0 == name).collect();
        let m = |f: &dyn Fn(&(String, f32, f32)) -> f32| {
            v.iter().map(|a| f(a)).sum::<f32>() / v.len() as f32
        };
        println!(
            "{name}: mean H vs truth {:.2} px, contacts {:.2} mm",
            m(&|a| a.1),
            m(&|a| a.2)
        );
    }
    Ok(())
}
