//! The empty surface: averaged per pixel, its region, the plane and
//! surface frame through it, the B-spline fitted to it and the depth
//! noise σ(z) measured from its per-pixel spread.

use nalgebra::{Vector2, Vector3};
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::surface::{self, BackgroundPixel, DepthNoise, Grid};
use omnisurf_frames::Frames;
use omnisurf_picture::Canvas;
use omnisurf_replay::Target;

use super::SurfaceOptions;
use crate::bspline_fit::{fit_surface, FitOptions, SurfaceFit};
use crate::error::{fail, CalibrateError};
use crate::fit::{self, median, RansacOptions};
use crate::surface_region::{find_region, SurfaceRegion, REGION_STEP};

/// The fit's RMS error may reach this share of the sensor's depth noise σ
/// at the surface's typical distance when that is more than E.
const FIT_NOISE_SHARE: f32 = 0.5;

/// Highest the band's bottom may start above the surface at its typical
/// distance, mm: a thick fingertip's thickness. Above it, every touching
/// fingertip's lowest part lies under the band, and what the band shows of
/// a hand is its top. (From 15 mm on, thin fingers are already missed:
/// `eval robustness` rigs with the band at 15–20 mm score F1 0.1–0.9.)
const MAX_BAND_BOTTOM_MM: f32 = 20.0;
/// Width of the depth bins the noise model is fitted over, mm.
const NOISE_BIN_MM: f64 = 50.0;
/// Samples a depth bin needs to count in the noise model.
const NOISE_BIN_SAMPLES: usize = 16;

/// σ(z) = a + b z², a and b ≥ 0, fitted to the median spread of each
/// [`NOISE_BIN_MM`] depth bin, weighted by its samples. Medians, because a
/// few samples on a depth edge or a flying pixel spread by hundreds of mm
/// and would pull a fit over the samples themselves; the bounds are part
/// of the fit (a negative a is not clamped after it, which would raise σ
/// everywhere by what it took off).
fn noise_model(pairs: &[(f64, f64)]) -> DepthNoise {
    let mut bins: std::collections::BTreeMap<i64, Vec<(f64, f64)>> = Default::default();
    for &(z, s) in pairs.iter().filter(|(z, s)| z.is_finite() && s.is_finite()) {
        bins.entry((z / NOISE_BIN_MM).floor() as i64)
            .or_default()
            .push((z, s));
    }
    let median_of = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    };
    let mut points: Vec<(f64, f64, f64)> = bins
        .values()
        .filter(|b| b.len() >= NOISE_BIN_SAMPLES)
        .map(|b| {
            let mut z: Vec<f64> = b.iter().map(|p| p.0).collect();
            let mut s: Vec<f64> = b.iter().map(|p| p.1).collect();
            (median_of(&mut z), median_of(&mut s), b.len() as f64)
        })
        .collect();
    if points.is_empty() && !pairs.is_empty() {
        let mut z: Vec<f64> = pairs.iter().map(|p| p.0).collect();
        let mut s: Vec<f64> = pairs.iter().map(|p| p.1).collect();
        points.push((median_of(&mut z), median_of(&mut s), 1.0));
    }
    let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(z, s, w) in &points {
        let x = z * z;
        sw += w;
        sx += w * x;
        sy += w * s;
        sxx += w * x * x;
        sxy += w * x * s;
    }
    let den = sw * sxx - sx * sx;
    let free = (den.abs() > 1e-9 * sxx.max(1.0) * sw.max(1.0)).then(|| {
        let b = (sw * sxy - sx * sy) / den;
        ((sy - b * sx) / sw, b)
    });
    let (a, b) = match free {
        Some((a, b)) if a >= 0.0 && b >= 0.0 => (a, b),
        // The bound a = 0: σ grows as z², through the bins.
        Some((a, _)) if a < 0.0 && sxx > 0.0 => (0.0, sxy / sxx),
        // One bin or b < 0: one σ for every depth.
        _ => (if sw > 0.0 { sy / sw } else { 0.0 }, 0.0),
    };
    DepthNoise {
        a_mm: a.max(0.0) as f32,
        b_per_mm: b.max(0.0) as f32,
    }
}

/// The empty surface and the surface fitted to it: steps 1–3 of
/// [`calibrate_surface`] (the empty frames per pixel, the region of the
/// surface, the plane of its frame, the B-spline and the depth noise). The
/// console's guide fits it as soon as the empty surface is recorded, with
/// no targets yet (the region is then the largest piece of the view), to
/// show [`EmptySurface::error_picture`] before any target is touched.
#[derive(Clone)]
pub struct EmptySurface {
    pub(super) camera: omnisurf_camera::CameraInfo,
    /// The empty frames.
    pub(super) empty: Vec<Vec<u16>>,
    pub(super) per_pixel: Vec<BackgroundPixel>,
    pub(super) min_count: u16,
    /// Pixels read in at least half of the empty frames.
    pub valid: usize,
    /// The region of the surface fitted.
    pub region: SurfaceRegion,
    pub(super) plane: fit::Plane,
    pub(super) inliers: usize,
    pub(super) to_surface: omnisurf_core::geometry::RigidTransform,
    /// The region's samples in camera coordinates and in the surface
    /// frame, and their pixels.
    pub(super) points: Vec<Vector3<f64>>,
    pub(super) samples: Vec<Vector3<f64>>,
    pub(super) sample_pixels: Vec<(u16, u16)>,
    /// The B-spline fit.
    pub fitted: SurfaceFit,
    /// σ(z) of the sensor over the region.
    pub(super) sensor_noise: DepthNoise,
    /// σ(z), the fit's RMS error included.
    pub noise: DepthNoise,
}

/// Fits the empty surface of a recording whose first
/// `options.empty_frames` frames show it; `targets` (their holds' middle
/// frames) choose the region, none the largest piece of the view.
pub fn fit_empty_surface(
    frames: &mut dyn Frames,
    targets: &[Target],
    options: &SurfaceOptions,
) -> Result<EmptySurface, CalibrateError> {
    let camera = frames.camera().clone();
    let k = camera.intrinsics;
    let (w, h) = (k.width, k.height);
    let n = options.empty_frames;
    if n == 0 || frames.len() < n {
        return Err(fail("empty frames")(format!(
            "the recording has {} frames, {n} empty ones were asked for",
            frames.len()
        )));
    }
    // 1. The empty surface, per pixel.
    let mut empty = Vec::with_capacity(n);
    let mut buf = Vec::new();
    for i in 0..n {
        frames.read(i, &mut buf).map_err(fail("empty frames"))?;
        empty.push(buf.clone());
    }
    let views: Vec<DepthFrame<'_>> = empty
        .iter()
        .filter_map(|px| camera.frame(px).ok())
        .collect();
    if views.len() != n {
        return Err(fail("empty frames")("a frame has the wrong size"));
    }
    let full = Grid::new(w, h, 1).ok_or_else(|| fail("empty frames")("empty image"))?;
    let mut per_pixel = vec![BackgroundPixel::default(); full.len()];
    surface::fit_background(&views, full, &mut per_pixel);
    let min_count = (n as u16).div_ceil(2);
    let valid = per_pixel.iter().filter(|b| b.count >= min_count).count();
    let needed = 2000;
    if valid < needed {
        return Err(fail("empty frames")(format!(
            "only {valid} pixels read the empty surface in at least half of the {n} frames; {needed} are needed"
        )));
    }

    // 2. The region of the surface: the piece of the view the hand was
    // over while touching the targets (the middle frame of each hold).
    let noise_pairs = |keep: &dyn Fn(u16, u16) -> bool| {
        let mut pairs = Vec::new();
        for y in (0..h).step_by(usize::from(REGION_STEP)) {
            for x in (0..w).step_by(usize::from(REGION_STEP)) {
                let b = per_pixel[usize::from(y) * usize::from(w) + usize::from(x)];
                if b.count >= min_count && keep(x, y) {
                    pairs.push((f64::from(b.mean_mm), f64::from(b.spread_mm)));
                }
            }
        }
        pairs
    };
    let view_noise = noise_model(&noise_pairs(&|_, _| true));
    let mut holds = Vec::new();
    for t in targets {
        let i = (t.frame_start as usize + t.frame_end as usize) / 2;
        if i < frames.len() && frames.read(i, &mut buf).is_ok() && buf.len() == full.len() {
            holds.push(buf.clone());
        }
    }
    let hold_views: Vec<&[u16]> = holds.iter().map(Vec::as_slice).collect();
    let region = find_region(
        &k,
        &per_pixel,
        min_count,
        &view_noise,
        camera.depth_unit_mm,
        &hold_views,
    );
    if let Some(path) = &options.region_picture {
        region
            .picture(&k, &per_pixel, min_count)
            .save(path)
            .map_err(fail("region picture"))?;
    }
    // Noise and the points of the surface, over the region.
    let noise = noise_model(&noise_pairs(&|x, y| region.contains_pixel(x, y)));
    let mut points = Vec::new();
    let mut sample_pixels = Vec::new();
    for y in (0..h).step_by(usize::from(REGION_STEP)) {
        for x in (0..w).step_by(usize::from(REGION_STEP)) {
            let b = per_pixel[usize::from(y) * usize::from(w) + usize::from(x)];
            if b.count >= min_count && region.contains_pixel(x, y) {
                sample_pixels.push((x, y));
                points.push(
                    k.deproject(f32::from(x), f32::from(y), b.mean_mm)
                        .cast::<f64>(),
                );
            }
        }
    }
    let ransac = RansacOptions {
        threshold_mm: 30.0,
        iterations: 300,
        min_inlier_fraction: 0.2,
        seed: 1,
    };
    let (plane, inliers) =
        fit::fit_plane_ransac(&points, &ransac).map_err(fail("surface plane"))?;
    let framed = Framed::new(&points, &plane, noise, options)?;
    Ok(EmptySurface {
        camera,
        empty,
        per_pixel,
        min_count,
        valid,
        region,
        plane,
        inliers,
        to_surface: framed.to_surface,
        points,
        samples: framed.samples,
        sample_pixels,
        fitted: framed.fitted,
        sensor_noise: noise,
        noise: framed.noise,
    })
}

/// The empty surface in a surface frame: the frame, the samples in it, the
/// B-spline fitted to them and the noise with the fit's error.
struct Framed {
    to_surface: omnisurf_core::geometry::RigidTransform,
    samples: Vec<Vector3<f64>>,
    fitted: SurfaceFit,
    noise: DepthNoise,
}

impl Framed {
    /// Fits the region's `points` (camera coordinates) in the frame of
    /// `plane`, with the sensor's `noise` over the region.
    fn new(
        points: &[Vector3<f64>],
        plane: &fit::Plane,
        noise: DepthNoise,
        options: &SurfaceOptions,
    ) -> Result<Self, CalibrateError> {
        let frame64 = fit::surface_frame_f64(plane).map_err(fail("surface plane"))?;
        let to_surface = frame64.to_core().map_err(fail("surface plane"))?;
        let samples: Vec<Vector3<f64>> = points.iter().map(|p| frame64.apply(p)).collect();

        // 3. The B-spline.
        // E, unless the sensor itself is coarser: a fit cannot follow the
        // surface closer than a fraction of the depth noise at its distance
        // (disparity steps that 30 frames do not average away).
        let mut depths: Vec<f32> = points.iter().map(|p| p.z as f32).collect();
        let typical = median(&mut depths).unwrap_or(0.0);
        let fit_options = FitOptions {
            max_rms_mm: options
                .fit
                .max_rms_mm
                .max(f64::from(FIT_NOISE_SHARE * noise.sigma_mm(typical))),
            // A frame's noise bounds the pattern finer than any grid: the
            // sensor's own, which the band's bottom clears (below).
            max_fine_rms_mm: f64::from(noise.sigma_mm(typical)),
            ..options.fit
        };
        let fitted: SurfaceFit =
            fit_surface(&samples, &fit_options).map_err(fail("surface fit"))?;
        // The band's bottom must clear the fit's own error as well as the noise.
        let noise = DepthNoise {
            a_mm: noise.a_mm + fitted.rms_mm as f32,
            ..noise
        };
        let band = options.thresholds.band;
        let bottom = band.low_mm.max(band.noise_sigmas * noise.sigma_mm(typical));
        if bottom > MAX_BAND_BOTTOM_MM {
            return Err(fail("depth noise")(format!(
                "the depth noise at the surface ({:.1} mm, {:.2} m away, with the fit's {:.2} mm) \
                 puts the band's bottom {bottom:.0} mm above it, more than the {MAX_BAND_BOTTOM_MM:.0} mm \
                 of a thick fingertip: no touching fingertip would be seen in it. Move the camera \
                 nearer the surface, or use a sensor with less noise at this distance",
                noise.sigma_mm(typical),
                typical / 1000.0,
                fitted.rms_mm
            )));
        }
        Ok(Self {
            to_surface,
            samples,
            fitted,
            noise,
        })
    }
}

impl EmptySurface {
    /// The same surface in the frame whose z axis leans by `lean` (a, b)
    /// from this one's (the direction (-a, -b, 1) of this frame), through
    /// the samples' centroid: the frame in which the display is a function
    /// of x and y alone (see [`fit::fit_leaned_homography`]).
    pub(super) fn leaned(
        &self,
        lean: Vector2<f64>,
        options: &SurfaceOptions,
    ) -> Result<Self, CalibrateError> {
        let n = self.points.len().max(1) as f64;
        let centroid = self.points.iter().fold(Vector3::zeros(), |s, p| s + p) / n;
        let rotation = self.to_surface.rotation.cast::<f64>();
        let normal = (rotation.transpose() * Vector3::new(-lean.x, -lean.y, 1.0)).normalize();
        let plane = fit::Plane {
            normal,
            offset: -normal.dot(&centroid),
        };
        let framed = Framed::new(&self.points, &plane, self.sensor_noise, options)?;
        Ok(Self {
            plane,
            to_surface: framed.to_surface,
            samples: framed.samples,
            fitted: framed.fitted,
            noise: framed.noise,
            ..self.clone()
        })
    }
}

/// |fit - surface| at which [`EmptySurface::error_picture`] is full colour,
/// mm: the default E.
const ERROR_FULL_MM: f64 = 1.5;

impl EmptySurface {
    /// The fit's error map: over the region, each sample's height error
    /// (the fit above the empty surface red, below it blue, white where
    /// they agree, full colour at 1.5 mm); the rest of the view dim grey
    /// (near bright), unread pixels dark.
    pub fn error_picture(&self) -> Canvas {
        let k = self.camera.intrinsics;
        let (w, h) = (u32::from(k.width), u32::from(k.height));
        let read = |b: &BackgroundPixel| b.count >= self.min_count && b.mean_mm > 0.0;
        let (lo, hi) = self
            .per_pixel
            .iter()
            .filter(|b| read(b))
            .fold((f32::MAX, f32::MIN), |(lo, hi), b| {
                (lo.min(b.mean_mm), hi.max(b.mean_mm))
            });
        let mut c = Canvas::new(w, h, [0, 0, 40]);
        for (i, b) in self.per_pixel.iter().enumerate().take((w * h) as usize) {
            if read(b) {
                let t = ((b.mean_mm - lo) / (hi - lo).max(1.0)).clamp(0.0, 1.0);
                let g = (110.0 - 70.0 * t) as u8;
                c.put(i64::from(i as u32 % w), i64::from(i as u32 / w), [g, g, g]);
            }
        }
        let step = i64::from(REGION_STEP);
        for (p, &(x, y)) in self.samples.iter().zip(&self.sample_pixels) {
            let s = &self.fitted.surface;
            let uv = s.guess(&Vector2::new(p.x as f32, p.y as f32));
            let e = f64::from(s.point(uv.x, uv.y).z) - p.z;
            let t = (e.abs() / ERROR_FULL_MM).clamp(0.0, 1.0);
            let fade = (255.0 * (1.0 - t)) as u8;
            let colour = if e >= 0.0 {
                [255, fade, fade]
            } else {
                [fade, fade, 255]
            };
            // The sample's block of the grid, centred on it.
            let (x0, y0) = (i64::from(x) - step / 2, i64::from(y) - step / 2);
            for yy in y0..y0 + step {
                for xx in x0..x0 + step {
                    c.put(xx, yy, colour);
                }
            }
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (depth, spread) pairs of a sensor with σ = a + b z² over `range`,
    /// every 50th sample a flying pixel spread by 300 mm.
    fn pairs(a: f64, b: f64, range: std::ops::Range<f64>) -> Vec<(f64, f64)> {
        let n = 4000;
        (0..n)
            .map(|i| {
                let z = range.start + (range.end - range.start) * f64::from(i) / f64::from(n);
                let jitter = 1.0 + 0.2 * (f64::from(i) * 0.7).sin();
                let s = if i % 50 == 0 {
                    300.0
                } else {
                    (a + b * z * z) * jitter
                };
                (z, s)
            })
            .collect()
    }

    #[test]
    fn the_noise_model_follows_the_typical_spread_not_the_edges() {
        for (a, b, range) in [
            (0.5, 2e-6, 700.0..1600.0),
            (0.0, 3e-6, 1100.0..1450.0),
            (1.0, 0.0, 900.0..1000.0),
        ] {
            let noise = noise_model(&pairs(a, b, range.clone()));
            for z in [range.start, range.end] {
                let want = a + b * z * z;
                let got = f64::from(noise.sigma_mm(z as f32));
                assert!(
                    (got - want).abs() <= 0.1 * want + 0.05,
                    "sigma({z}) = {got}, want {want} ({noise:?})"
                );
            }
        }
    }
}
