//! Surface calibration: the empty surface averaged per pixel over the first
//! N frames, a plane through it for the surface frame, the B-spline fitted to
//! it (or the per-pixel background kept as the model), the depth noise σ(z)
//! measured from the per-pixel spread, then the target touches: the
//! fingertip distance τ when touching, H from the touches to the targets,
//! and Q around them.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector2, Vector3};
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::geometry::{Homography, Polygon};
use omnisurf_core::stats::FrameStats;
use omnisurf_core::surface::{self, BackgroundPixel, Band, DepthNoise, Grid, SurfaceDepth};
use omnisurf_core::surface_pipeline::{
    fill_map, MapError, SurfaceCalibration, SurfaceDetector, SurfaceMap, SurfaceModel,
    SurfaceThresholds,
};
use omnisurf_core::tracker::{Detection, TrackerConfig};
use omnisurf_replay::Target;

use crate::bspline_fit::{fit_surface, FitOptions, SurfaceFit};
use crate::calib_file::{BackgroundError, PlaneSection, SensorCalibration, SensorError};
use crate::error::{fail, CalibrateError};
use crate::fit::median;
use crate::fit::{self, RansacOptions};
use crate::sample_mask::SampleMask;
use crate::surface_region::{find_region, SurfaceRegion, REGION_STEP};
use crate::targets::workspace_polygon;
use crate::targets::{fit_targets, TargetTouch, TouchList, MAD_TO_SIGMA};
use omnisurf_frames::Frames;
use omnisurf_picture::Canvas;

/// Spreads of the touches' d* the touch margin is: 2.5 σ, about 99 % of a
/// normal spread's frames on one side.
const TOUCH_SPREADS: f32 = 2.5;
/// Smallest touch margin, mm: what the detector's own rounding and a
/// finger's pressure leave even on a quiet sensor.
const MIN_TOUCH_MARGIN_MM: f32 = 2.0;

/// The range of τ a fingertip resting on the surface can give, mm: a
/// little below the surface (noise) up to a thick finger's whole thickness.
const MIN_TAU_MM: f32 = -5.0;
/// See [`MIN_TAU_MM`]: a thick finger's whole thickness, seen steeply from
/// behind, with the surface's slope under it.
const MAX_TAU_MM: f32 = 40.0;
/// The fit's RMS error may reach this share of the sensor's depth noise σ
/// at the surface's typical distance when that is more than E.
const FIT_NOISE_SHARE: f32 = 0.5;

/// Highest the band's bottom may start above the surface at its typical
/// distance, mm: a thick fingertip's thickness. Above it, every touching
/// fingertip's lowest part lies under the band, and what the band shows of
/// a hand is its top. (From 15 mm on, thin fingers are already missed:
/// `eval robustness` rigs with the band at 15–20 mm score F1 0.1–0.9.)
const MAX_BAND_BOTTOM_MM: f32 = 20.0;

/// Which surface model the calibration keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ModelChoice {
    /// The fitted B-spline (the paper's method).
    #[default]
    BSpline,
    /// The per-pixel background (mean and spread), the baseline.
    Background,
}

/// What the operator chooses.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceOptions {
    /// Frames of the empty surface at the start of the recording.
    pub empty_frames: usize,
    /// The B-spline fit (E, largest grid).
    pub fit: FitOptions,
    /// The model kept.
    pub model: ModelChoice,
    /// Image pixels between samples.
    pub stride: u16,
    /// Thresholds (τ is measured and replaces `finger_thickness_mm`).
    pub thresholds: SurfaceThresholds,
    /// Tracker settings.
    pub tracker: TrackerConfig,
    /// Q in display coordinates; else the hull of the target touches grown
    /// by `workspace_margin_mm`.
    pub workspace_uv: Option<Vec<(f32, f32)>>,
    /// Growth of the hull, mm.
    pub workspace_margin_mm: f32,
    /// Where to write the picture of the region fitted (written as soon as
    /// it is found, so that a calibration that fails later shows it too).
    pub region_picture: Option<std::path::PathBuf>,
}

impl Default for SurfaceOptions {
    fn default() -> Self {
        Self {
            empty_frames: 30,
            fit: FitOptions::default(),
            model: ModelChoice::BSpline,
            stride: 2,
            thresholds: SurfaceThresholds::default(),
            tracker: TrackerConfig {
                dwell_frames: omnisurf_core::config::SURFACE_DWELL_FRAMES,
                ..TrackerConfig::default()
            },
            workspace_uv: None,
            workspace_margin_mm: 100.0,
            region_picture: None,
        }
    }
}

/// What the calibration measured.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceReport {
    /// Pixels read in at least half of the empty frames.
    pub valid_pixels: usize,
    /// The B-spline fit (always made: it also checks the surface is smooth).
    pub fit_rms_mm: f64,
    /// Its parts at and below the scale of the control grid's knot spans, mm.
    pub fit_coarse_mm: f64,
    /// See `fit_coarse_mm`.
    pub fit_fine_mm: f64,
    /// Largest fit error, mm.
    pub fit_max_mm: f64,
    /// Control grid side.
    pub fit_grid: usize,
    /// Samples the fit used / was given.
    pub fit_samples: (usize, usize),
    /// σ(z) = a + b z².
    pub noise: DepthNoise,
    /// τ measured over the targets, mm.
    pub finger_thickness_mm: f32,
    /// How far the touches' d* spread about τ, frame to frame and target
    /// to target (σ, robust), mm.
    pub touch_spread_mm: f32,
    /// The touch margin taken from it, mm.
    pub touch_margin_mm: f32,
    /// Targets seen / given.
    pub targets: (usize, usize),
    /// RMS error of H, display pixels.
    pub homography_rms_px: f32,
    /// Vertices of Q.
    pub workspace_vertices: usize,
    /// The region of the surface: grid samples kept / that read the empty
    /// surface, and the pieces the view fell into.
    pub region: (usize, usize, usize),
    /// Detection grid samples masked (things lying on the surface) / all.
    pub masked: (usize, usize),
    /// What was seen of each target's touch.
    pub touches: Vec<TargetTouch>,
    /// How the surface frame was leaned to the display, if it was.
    pub lean: Option<FrameLean>,
}

/// The surface frame leaned to the display ([`calibrate_surface`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameLean {
    /// Angle between the plane fitted to the surface and the frame, °.
    pub degrees: f32,
    /// H's RMS error in the plane's frame, display pixels.
    pub plain_rms_px: f32,
}

impl std::fmt::Display for SurfaceReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (kept, valid, pieces) = self.region;
        writeln!(
            f,
            "surface region: {kept} of {valid} samples that read the empty surface ({:.1} %); \
             {} left out, in {} pieces off the surface",
            100.0 * kept as f64 / valid.max(1) as f64,
            valid - kept,
            pieces.saturating_sub(1)
        )?;
        writeln!(
            f,
            "masked: {} of {} detection samples, where the empty surface stands in the band \
             (things lying on it)",
            self.masked.0, self.masked.1
        )?;
        writeln!(
            f,
            "surface fit: RMS {:.2} mm ({:.2} at the knot spans' scale, {:.2} finer), max {:.2} mm, \
             {g}x{g} control points, {} of {} samples ({} valid pixels)",
            self.fit_rms_mm, self.fit_coarse_mm, self.fit_fine_mm, self.fit_max_mm,
            self.fit_samples.0, self.fit_samples.1, self.valid_pixels,
            g = self.fit_grid
        )?;
        writeln!(
            f,
            "depth noise with the fit RMS: sigma(z) = {:.3} mm + {:.3e} /mm * z^2 ({:.2} mm at 1 m)",
            self.noise.a_mm,
            self.noise.b_per_mm,
            self.noise.sigma_mm(1000.0)
        )?;
        write!(
            f,
            "finger thickness tau {:.1} mm, touches spread {:.1} mm (sigma) about it, touch margin \
             {:.1} mm; H from {} of {} targets, RMS {:.2} px; Q {} vertices",
            self.finger_thickness_mm,
            self.touch_spread_mm,
            self.touch_margin_mm,
            self.targets.0,
            self.targets.1,
            self.homography_rms_px,
            self.workspace_vertices
        )?;
        if let Some(lean) = self.lean {
            write!(
                f,
                "\nsurface frame leaned {:.1} deg from the surface's plane to the display's (H RMS \
                 {:.2} px in the plane's frame)",
                lean.degrees, lean.plain_rms_px
            )?;
        }
        write!(f, "{}", TouchList(&self.touches))
    }
}

/// A calibrated surface sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceCalibrated {
    /// The core's calibration.
    pub calib: SurfaceCalibration,
    /// The background per grid sample, when that is the model.
    pub background: Option<Vec<BackgroundPixel>>,
    /// The fitted B-spline (kept in the file whichever the model).
    pub surface: omnisurf_core::bspline::BSplineSurface,
    /// The plane of the surface frame.
    pub plane: PlaneSection,
    /// What was measured.
    pub report: SurfaceReport,
    /// Where nothing is detected.
    pub mask: SampleMask,
}

/// Buffers of a surface map, owned, for [`SurfaceMap`] to borrow.
#[derive(Debug, Clone, Default)]
pub struct MapBuffers {
    /// Bands per sample.
    pub bands: Vec<Band>,
    /// Surface depths per sample.
    pub depths: Vec<SurfaceDepth>,
}

impl MapBuffers {
    /// Fills the buffers for `calib`, nothing detected where `mask` says.
    pub fn new(
        calib: &SurfaceCalibration,
        background: Option<&[BackgroundPixel]>,
        mask: &SampleMask,
    ) -> Result<Self, MapBuffersError> {
        let grid = calib.grid().ok_or(MapBuffersError::Stride)?;
        let mut b = Self {
            bands: vec![Band::EMPTY; grid.len()],
            depths: vec![SurfaceDepth::default(); grid.len()],
        };
        fill_map(calib, background, &mut b.bands, &mut b.depths).map_err(MapBuffersError::Map)?;
        mask.apply(&mut b.bands, grid.cols);
        Ok(b)
    }

    /// The map the detector reads.
    pub fn map(&self) -> SurfaceMap<'_> {
        SurfaceMap {
            bands: &self.bands,
            depths: &self.depths,
        }
    }
}

/// Why [`MapBuffers::new`] cannot fill a surface map.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum MapBuffersError {
    /// The calibration's stride is not positive: it has no sample grid.
    Stride,
    /// The core refused the calibration or the background.
    Map(MapError),
}

impl std::fmt::Display for MapBuffersError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Stride => f.write_str("surface: stride must be positive"),
            Self::Map(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for MapBuffersError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Stride => None,
            Self::Map(e) => Some(e),
        }
    }
}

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
    camera: omnisurf_camera::CameraInfo,
    /// The empty frames.
    empty: Vec<Vec<u16>>,
    per_pixel: Vec<BackgroundPixel>,
    min_count: u16,
    /// Pixels read in at least half of the empty frames.
    pub valid: usize,
    /// The region of the surface fitted.
    pub region: SurfaceRegion,
    plane: fit::Plane,
    inliers: usize,
    to_surface: omnisurf_core::geometry::RigidTransform,
    /// The region's samples in camera coordinates and in the surface
    /// frame, and their pixels.
    points: Vec<Vector3<f64>>,
    samples: Vec<Vector3<f64>>,
    sample_pixels: Vec<(u16, u16)>,
    /// The B-spline fit.
    pub fitted: SurfaceFit,
    /// σ(z) of the sensor over the region.
    sensor_noise: DepthNoise,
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
    fn leaned(&self, lean: Vector2<f64>, options: &SurfaceOptions) -> Result<Self, CalibrateError> {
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

/// Calibrates a surface sensor from a recording whose first
/// `options.empty_frames` frames show the empty surface and whose targets
/// are touched later. When the targets show that the display leans from
/// the surface frame (a curved surface whose display is laid out on the
/// plane it stands on, not on the plane fitted through what the camera
/// sees of it), the surface is fitted again in the frame that takes the
/// lean out, and that calibration is kept if its H fits better.
pub fn calibrate_surface(
    frames: &mut dyn Frames,
    targets: &[Target],
    options: &SurfaceOptions,
) -> Result<SurfaceCalibrated, CalibrateError> {
    let empty = fit_empty_surface(frames, targets, options)?;
    let first = calibrate_in(&empty, frames, targets, options)?;
    let Some(lean) = display_lean(&first) else {
        return Ok(first);
    };
    match empty
        .leaned(lean, options)
        .and_then(|leaned| calibrate_in(&leaned, frames, targets, options))
    {
        Ok(mut second) if second.report.homography_rms_px < first.report.homography_rms_px => {
            second.report.lean = Some(FrameLean {
                degrees: lean.norm().atan().to_degrees() as f32,
                plain_rms_px: first.report.homography_rms_px,
            });
            Ok(second)
        }
        _ => Ok(first),
    }
}

/// Significance of [`display_lean`]'s F-test.
const LEAN_SIGNIFICANCE: f64 = 0.01;

/// The lean of the display from the surface frame that the kept target
/// touches show ([`fit::fit_leaned_homography`] over their contacts and the
/// surface's height there), if it explains them better than a plain H by
/// more than its two parameters would by chance: an F-test at
/// [`LEAN_SIGNIFICANCE`] (the F(2, d) quantile has a closed form).
fn display_lean(calibrated: &SurfaceCalibrated) -> Option<Vector2<f64>> {
    let s = &calibrated.surface;
    let (src, dst): (Vec<Vector3<f64>>, Vec<Vector2<f64>>) = calibrated
        .report
        .touches
        .iter()
        .filter(|t| t.kept())
        .filter_map(|t| {
            let c = t.contact?;
            let uv = s.guess(&c);
            let z = s.point(uv.x, uv.y).z;
            Some((Vector3::new(c.x, c.y, z).cast::<f64>(), t.uv()))
        })
        .unzip();
    let xy: Vec<Vector2<f64>> = src.iter().map(|p| p.xy()).collect();
    let (_, plain) = fit::fit_homography(&xy, &dst).ok()?;
    let (lean, _, leaned) = fit::fit_leaned_homography(&src, &dst).ok()?;
    let n = src.len() as f64;
    let d = 2.0 * n - 10.0;
    if d < 2.0 || lean.norm() == 0.0 {
        return None;
    }
    let (ssr_plain, ssr_leaned) = (n * plain * plain, n * leaned * leaned);
    let critical = d / 2.0 * (LEAN_SIGNIFICANCE.powf(-2.0 / d) - 1.0);
    let f = (ssr_plain - ssr_leaned) / 2.0 / (ssr_leaned / d).max(f64::MIN_POSITIVE);
    (f > critical).then_some(lean)
}

/// Calibrates in the frame of `surface`: the map, the targets' touches, τ,
/// H and Q.
fn calibrate_in(
    surface: &EmptySurface,
    frames: &mut dyn Frames,
    targets: &[Target],
    options: &SurfaceOptions,
) -> Result<SurfaceCalibrated, CalibrateError> {
    let EmptySurface {
        camera,
        empty,
        per_pixel,
        min_count,
        valid,
        region,
        plane,
        inliers,
        to_surface,
        samples,
        fitted,
        noise,
        ..
    } = surface;
    let k = camera.intrinsics;
    let (w, h) = (k.width, k.height);
    let views: Vec<DepthFrame<'_>> = empty
        .iter()
        .filter_map(|px| camera.frame(px).ok())
        .collect();
    let mut buf = Vec::new();
    let (mut lo, mut hi) = (
        Vector2::new(f64::MAX, f64::MAX),
        Vector2::new(f64::MIN, f64::MIN),
    );
    for p in samples {
        lo = lo.inf(&p.xy());
        hi = hi.sup(&p.xy());
    }
    let domain: Vec<Vector2<f32>> = [
        Vector2::new(lo.x, lo.y),
        Vector2::new(hi.x, lo.y),
        Vector2::new(hi.x, hi.y),
        Vector2::new(lo.x, hi.y),
    ]
    .iter()
    .map(|p| p.cast::<f32>())
    .collect();
    let everywhere = Polygon::new_checked(&domain).map_err(fail("surface fit"))?;

    let grid = Grid::new(w, h, options.stride)
        .ok_or_else(|| fail("options")("stride must be positive"))?;
    let background = match options.model {
        ModelChoice::BSpline => None,
        ModelChoice::Background => Some(
            (0..grid.rows)
                .flat_map(|r| (0..grid.cols).map(move |c| (c, r)))
                .map(|(c, r)| {
                    let (x, y) = grid.pixel(c, r);
                    per_pixel[usize::from(y) * usize::from(w) + usize::from(x)]
                })
                .collect::<Vec<_>>(),
        ),
    };
    let model = match options.model {
        ModelChoice::BSpline => SurfaceModel::BSpline(fitted.surface.clone()),
        ModelChoice::Background => SurfaceModel::Background,
    };
    let provisional = SurfaceCalibration {
        intrinsics: k,
        to_surface: *to_surface,
        homography: Homography::new_checked(Matrix3::identity()).map_err(fail("targets"))?,
        workspace: everywhere,
        model,
        noise: *noise,
        stride: options.stride,
        depth_unit_mm: camera.depth_unit_mm,
        thresholds: options.thresholds,
        tracker: options.tracker,
    };

    // 4. The targets: the lowest fingertip of each held frame.
    let unmasked = MapBuffers::new(&provisional, background.as_deref(), &SampleMask::default())
        .map_err(fail("surface map"))?;
    let mask = SampleMask::of_objects(
        grid,
        &unmasked.bands,
        &unmasked.depths,
        per_pixel,
        w,
        *min_count,
        camera.depth_unit_mm,
    );
    let buffers =
        MapBuffers::new(&provisional, background.as_deref(), &mask).map_err(fail("surface map"))?;
    let mut detector: SurfaceDetector =
        SurfaceDetector::new(provisional.clone(), buffers.map(), 0).map_err(fail("surface map"))?;
    // What looks like a fingertip while nothing touches (an object lying
    // on the surface, its edge) is no target's touch.
    let mut fixed = Vec::new();
    for view in &views {
        let mut contacts: heapless::Vec<Detection, 16> = heapless::Vec::new();
        let mut stats = FrameStats::default();
        if detector.detect(view, &mut contacts, &mut stats).is_ok() {
            fixed.extend(detector.fingertips().iter().map(|tip| tip.contact));
        }
    }
    let mut holds = Vec::with_capacity(targets.len());
    for t in targets {
        // Every frame of the hold but its first and last (the finger
        // settling or leaving).
        let mut per_frame = Vec::new();
        for i in t.frame_start.saturating_add(1)..t.frame_end {
            let i = i as usize;
            if i >= frames.len() || frames.read(i, &mut buf).is_err() {
                continue;
            }
            let Ok(frame) = camera.frame(&buf) else {
                continue;
            };
            let mut contacts: heapless::Vec<Detection, 16> = heapless::Vec::new();
            let mut stats = FrameStats::default();
            if detector.detect(&frame, &mut contacts, &mut stats).is_err() {
                continue;
            }
            per_frame.push(
                detector
                    .fingertips()
                    .iter()
                    .map(|tip| (tip.contact, tip.distance_mm))
                    .collect::<Vec<_>>(),
            );
        }
        holds.push(per_frame);
    }
    let aimed = fit_targets(targets, &holds, fixed)?;
    let kept: Vec<&TargetTouch> = aimed.kept().collect();
    let src: Vec<Vector2<f64>> = kept
        .iter()
        .filter_map(|t| t.contact.map(|c| c.cast::<f64>()))
        .collect();
    let homography =
        Homography::new_checked(aimed.homography.cast::<f32>()).map_err(fail("homography"))?;
    let mut distances: Vec<f32> = kept.iter().map(|t| t.value_mm).collect();
    let tau = median(&mut distances).ok_or_else(|| fail("targets")("no target touch seen"))?;
    let touch_spread = touch_spread_mm(&kept, tau);
    let touch_margin = touch_margin_mm(touch_spread, options.thresholds.touch_margin_mm);

    // A touching tip's lowest part is seen at most about a finger's
    // thickness from the surface (from straight above, at its side); more
    // means the touches seen were not fingers on the surface.
    if !(MIN_TAU_MM..=MAX_TAU_MM).contains(&tau) {
        // Far above: what was seen over the targets is the hand, its
        // fingertips hidden under it (the camera looks at the hand's back).
        let why = if tau > MAX_TAU_MM {
            "the camera saw the hands over the targets but not their fingertips: they were \
             hidden under the hand, as when the finger points away from the camera. Touch \
             with the finger pointing across the view or towards the camera, or mount the \
             camera more nearly above the surface; or the empty surface at the start of the \
             recording (--empty-frames) is not the surface the targets are on"
        } else {
            "is the empty surface at the start of the recording, --empty-frames, the same \
             surface the targets are on?"
        };
        return Err(fail("finger thickness")(format!(
            "the touching fingertips were seen {tau:.1} mm from the surface, outside the \
             {MIN_TAU_MM}-{MAX_TAU_MM} mm of a fingertip resting on it ({why}):{}",
            TouchList(&aimed.touches)
        )));
    }

    // 5. Q.
    let workspace = workspace_polygon(
        &homography,
        options.workspace_uv.as_deref(),
        &src,
        options.workspace_margin_mm,
    )?;
    let calib = SurfaceCalibration {
        homography,
        workspace,
        thresholds: SurfaceThresholds {
            finger_thickness_mm: tau.max(0.0),
            touch_margin_mm: touch_margin,
            // The hysteresis keeps its width.
            release_margin_mm: touch_margin + options.thresholds.release_margin_mm
                - options.thresholds.touch_margin_mm,
            ..options.thresholds
        },
        ..provisional
    }
    .new_checked()
    .map_err(fail("calibration"))?;
    // What `run` fills from the file must fill.
    MapBuffers::new(&calib, background.as_deref(), &mask).map_err(fail("check"))?;
    let report = SurfaceReport {
        valid_pixels: *valid,
        fit_rms_mm: fitted.rms_mm,
        fit_coarse_mm: fitted.coarse_rms_mm,
        fit_fine_mm: fitted.fine_rms_mm,
        fit_max_mm: fitted.max_mm,
        fit_grid: fitted.grid,
        fit_samples: (fitted.samples_used, fitted.samples_given),
        noise: *noise,
        finger_thickness_mm: tau,
        touch_spread_mm: touch_spread,
        touch_margin_mm: touch_margin,
        targets: (src.len(), targets.len()),
        homography_rms_px: aimed.rms as f32,
        workspace_vertices: calib.workspace.vertices().len(),
        region: (region.len(), region.valid, region.pieces),
        masked: (mask.len(), grid.len()),
        touches: aimed.touches,
        lean: None,
    };
    let plane = PlaneSection {
        normal: plane.normal.cast::<f32>().into(),
        offset_mm: plane.offset as f32,
        inliers: *inliers as u32,
    };
    Ok(SurfaceCalibrated {
        calib,
        surface: fitted.surface.clone(),
        background,
        plane,
        report,
        mask,
    })
}

/// A surface sensor's calibration and its filled map, from a loaded file.
pub fn load_surface(
    sensor: &SensorCalibration,
    path: &Path,
) -> Result<
    (
        omnisurf_core::surface_pipeline::SurfaceCalibration,
        MapBuffers,
    ),
    SurfaceLoadError,
> {
    let sensor_error = |error| SurfaceLoadError::Sensor {
        path: path.to_owned(),
        error,
    };
    let calib = sensor.to_surface_core().map_err(sensor_error)?;
    let background = sensor
        .load_background(path)
        .map_err(SurfaceLoadError::Background)?;
    let mask = sensor.sample_mask().map_err(sensor_error)?;
    let maps = MapBuffers::new(&calib, background.as_deref(), &mask).map_err(|error| {
        SurfaceLoadError::Map {
            path: path.to_owned(),
            error,
        }
    })?;
    Ok((calib, maps))
}

/// [`load_surface`], its error as text, for callers that carry messages as
/// `String` (the console's `LoadError::Surface`).
pub fn load(
    sensor: &SensorCalibration,
    path: &Path,
) -> Result<
    (
        omnisurf_core::surface_pipeline::SurfaceCalibration,
        MapBuffers,
    ),
    String,
> {
    load_surface(sensor, path).map_err(|e| e.to_string())
}

/// Why [`load_surface`] cannot use a surface sensor of a loaded file. All
/// but `Background` display as `<path>: <error>` (the background's error
/// names its own file).
#[derive(Debug)]
#[non_exhaustive]
pub enum SurfaceLoadError {
    /// The sensor's entry or its mask is refused.
    Sensor {
        /// The calibration file.
        path: PathBuf,
        /// The sensor's error.
        error: SensorError,
    },
    /// Its background file cannot be read or does not fit.
    Background(BackgroundError),
    /// The map cannot be filled from the calibration and background.
    Map {
        /// The calibration file.
        path: PathBuf,
        /// Why.
        error: MapBuffersError,
    },
}

impl std::fmt::Display for SurfaceLoadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Sensor { path, error } => write!(f, "{}: {error}", path.display()),
            Self::Background(e) => write!(f, "{e}"),
            Self::Map { path, error } => write!(f, "{}: {error}", path.display()),
        }
    }
}

impl std::error::Error for SurfaceLoadError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Sensor { error, .. } => Some(error),
            Self::Background(e) => Some(e),
            Self::Map { error, .. } => Some(error),
        }
    }
}

/// How far the kept touches' d* lie from τ (σ, robust): the median of the
/// targets' own spreads and the median absolute deviation of the targets'
/// values from τ, in quadrature. Robust, since a touch whose tip the hand
/// half hides reads a finger's slope higher and is not what the margin is
/// for.
fn touch_spread_mm(kept: &[&TargetTouch], tau: f32) -> f32 {
    let mut own: Vec<f32> = kept.iter().map(|t| t.value_spread_mm).collect();
    let mut dev: Vec<f32> = kept.iter().map(|t| (t.value_mm - tau).abs()).collect();
    let own = median(&mut own).unwrap_or(0.0);
    let across = MAD_TO_SIGMA * median(&mut dev).unwrap_or(0.0);
    own.hypot(across)
}

/// The touch margin (d* ≤ τ + margin starts a contact): [`TOUCH_SPREADS`]
/// times the touches' measured spread, so that a touch is called in nearly
/// every frame and a hover is not called as soon as it clears them, within
/// [`MIN_TOUCH_MARGIN_MM`] and `most` (the configured margin: half the 10 mm
/// a hover must be). A hover reads lower than τ plus its height, since the
/// band hides less of a raised tip: on quiet sensors the configured margin
/// alone called a third of the 10-20 mm hovers touches.
fn touch_margin_mm(spread_mm: f32, most: f32) -> f32 {
    (TOUCH_SPREADS * spread_mm).clamp(MIN_TOUCH_MARGIN_MM.min(most), most)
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

    /// Touches with d* `values` (medians) and per-frame spreads `own`.
    fn touches(values: &[f32], own: f32) -> Vec<TargetTouch> {
        values
            .iter()
            .map(|&v| TargetTouch {
                target: Target {
                    u: 0.0,
                    v: 0.0,
                    frame_start: 0,
                    frame_end: 0,
                },
                frames: 18,
                seen: 18,
                contact: Some(Vector2::zeros()),
                spread_mm: 1.0,
                value_mm: v,
                value_spread_mm: own,
                residual: None,
                outlier: false,
                above_tips: false,
            })
            .collect()
    }

    #[test]
    fn the_touch_margin_follows_the_touches_spread_not_a_half_hidden_one() {
        let quiet = touches(&[15.4, 16.2, 16.4, 16.7, 15.9, 16.1], 0.5);
        let kept: Vec<&TargetTouch> = quiet.iter().collect();
        let spread = touch_spread_mm(&kept, 16.15);
        assert!((0.5..0.9).contains(&spread), "{spread}");
        assert!((touch_margin_mm(spread, 5.0) - 2.0).abs() < 1e-6);
        // One tip half hidden, read 8 mm higher: the margin stays.
        let mut one = quiet.clone();
        one[0].value_mm = 24.3;
        let kept: Vec<&TargetTouch> = one.iter().collect();
        assert!(touch_margin_mm(touch_spread_mm(&kept, 16.3), 5.0) < 2.5);
        // A noisy sensor: the configured margin at most.
        let noisy = touches(&[14.0, 22.0, 18.0, 25.0, 12.0], 3.0);
        let kept: Vec<&TargetTouch> = noisy.iter().collect();
        assert_eq!(touch_margin_mm(touch_spread_mm(&kept, 18.0), 5.0), 5.0);
        // A configured margin below the smallest one is kept.
        assert_eq!(touch_margin_mm(0.1, 1.0), 1.0);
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
