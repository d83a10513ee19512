//! Renders frames of a scenario, prints the rendering speed and writes
//! false-colour PNGs for looking at: `cargo run -p omnisurf-sim --release
//! --example sim_view -- [wall|bench] [scenario] [frame...]`.

use std::fs::File;
use std::io::BufWriter;
use std::time::Instant;

use omnisurf_sim::{Rig, Scenario};

fn colour(d: u16, lo: f32, hi: f32) -> [u8; 3] {
    if d == 0 {
        return [0, 0, 0];
    }
    let t = ((f32::from(d) - lo) / (hi - lo)).clamp(0.0, 1.0);
    let r = (255.0 * (1.0 - t)) as u8;
    let g = (255.0 * (1.0 - (2.0 * t - 1.0).abs())) as u8;
    let b = (255.0 * t) as u8;
    [r, g, b]
}

fn save(path: &str, rig: &Rig, depth: &[u16]) -> std::io::Result<()> {
    let (w, h) = (
        u32::from(rig.intrinsics.width),
        u32::from(rig.intrinsics.height),
    );
    let (lo, hi) = rig.depth_range_mm;
    let mut rgb: Vec<u8> = depth.iter().flat_map(|&d| colour(d, lo, hi)).collect();
    // Horizon L (red) and the zone's top (white).
    let tau = f32::from(rig.zone_rows());
    for x in 0..w {
        let r = rig.horizon_row_at(x as f32);
        for (row, c) in [(r, [255, 0, 0]), (r - tau, [255, 255, 255])] {
            let y = row.round() as i64;
            if (0..i64::from(h)).contains(&y) && x % 4 == 0 {
                let i = (y as usize * w as usize + x as usize) * 3;
                if let Some(px) = rgb.get_mut(i..i + 3) {
                    px.copy_from_slice(&c);
                }
            }
        }
    }
    let f = BufWriter::new(File::create(path)?);
    let mut enc = png::Encoder::new(f, w, h);
    enc.set_color(png::ColorType::Rgb);
    let mut wr = enc.write_header().map_err(std::io::Error::other)?;
    wr.write_image_data(&rgb).map_err(std::io::Error::other)?;
    Ok(())
}

/// A 4x enlargement of the 160x100 pixels around (cx, cy).
fn save_zoom(path: &str, rig: &Rig, depth: &[u16], c: (f32, f32), z: f32) -> std::io::Result<()> {
    let (w, h) = (
        usize::from(rig.intrinsics.width),
        usize::from(rig.intrinsics.height),
    );
    let (zw, zh, k) = (160usize, 100usize, 4usize);
    let x0 = (c.0 as i64 - 80).clamp(0, (w - zw) as i64) as usize;
    let y0 = (c.1 as i64 - 70).clamp(0, (h - zh) as i64) as usize;
    let (lo, hi) = (z - 150.0, z + 650.0);
    let tau = f32::from(rig.zone_rows());
    let mut rgb = vec![0u8; zw * k * zh * k * 3];
    for y in 0..zh * k {
        for x in 0..zw * k {
            let (sx, sy) = (x0 + x / k, y0 + y / k);
            let mut px = colour(depth[sy * w + sx], lo, hi);
            let l = rig.horizon_row_at(sx as f32);
            if (sy as f32 - l.round()).abs() < 0.5 && x % 8 < 4 {
                px = [255, 0, 0];
            }
            if (sy as f32 - (l - tau).round()).abs() < 0.5 && x % 8 < 4 {
                px = [255, 255, 255];
            }
            let i = (y * zw * k + x) * 3;
            rgb[i..i + 3].copy_from_slice(&px);
        }
    }
    let f = BufWriter::new(File::create(path)?);
    let mut enc = png::Encoder::new(f, (zw * k) as u32, (zh * k) as u32);
    enc.set_color(png::ColorType::Rgb);
    let mut wr = enc.write_header().map_err(std::io::Error::other)?;
    wr.write_image_data(&rgb).map_err(std::io::Error::other)?;
    Ok(())
}

fn main() -> std::io::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rig = match args.first().map(String::as_str) {
        Some("bench") => Rig::bench(),
        _ => Rig::wall(),
    };
    let scen: Scenario = match args.get(1).map(String::as_str) {
        Some("grid") => omnisurf_sim::grid_on(&rig, 1),
        Some("calibration") => omnisurf_sim::calibration(&rig, 1),
        Some("sensitivity") => omnisurf_sim::sensitivity_on(&rig, 1),
        Some("episodes") => omnisurf_sim::episodes(&rig, 60.0, 1),
        Some("hover") => omnisurf_sim::hover(&rig, 60.0, 1),
        Some("multi2") => omnisurf_sim::multi2(&rig, 1),
        Some("multi3") => omnisurf_sim::multi3(&rig, 1),
        Some("fig4") => omnisurf_sim::fig4(&rig, 1),
        _ => omnisurf_sim::demo(&rig, 1),
    };
    println!(
        "{}: {} frames, L = {:?}, zone rows = {}",
        scen.name,
        scen.len(),
        rig.horizon_line(),
        rig.zone_rows()
    );
    let mut buf = vec![0u16; scen.frame_len()];
    let t0 = Instant::now();
    let n = scen.len().min(300);
    for i in 0..n {
        scen.render_frame(i, &mut buf);
    }
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "one thread: {:.2} ms/frame, {:.0} frames/s",
        1e3 * dt / f64::from(n),
        f64::from(n) / dt
    );
    let t0 = Instant::now();
    let frames = scen.render_range(0..n);
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "all cores: {:.0} frames/s ({} frames)",
        f64::from(n) / dt,
        frames.len()
    );
    for a in args.iter().skip(2) {
        let Ok(i) = a.parse::<u32>() else { continue };
        scen.render_frame(i, &mut buf);
        let path = format!("/tmp/sim_{}_{i}.png", scen.name);
        save(&path, &rig, &buf)?;
        let truth = scen.truth(i);
        println!("{path}: {:?}", truth);
        if let Some((c, z)) = truth
            .contacts
            .first()
            .and_then(|c| Some((c.image?, c.depth_mm)))
        {
            let path = format!("/tmp/sim_{}_{i}_zoom.png", scen.name);
            save_zoom(&path, &rig, &buf, c, z)?;
        }
    }
    Ok(())
}
