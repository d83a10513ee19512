//! Surface calibration: the empty surface averaged per pixel over the first
//! N frames, a plane through it for the surface frame, the B-spline fitted to
//! it (or the per-pixel background kept as the model), the depth noise σ(z)
//! measured from the per-pixel spread, then the target touches: the
//! fingertip distance τ when touching, H from the touches to the targets,
//! and Q around them.
//!
//! `empty`: the empty surface, its region, frame, fit and noise; `map`:
//! the per-sample map buffers and loading a surface sensor's file.

use nalgebra::{Matrix3, Vector2, Vector3};
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::geometry::{Homography, Polygon};
use omnisurf_core::stats::FrameStats;
use omnisurf_core::surface::{BackgroundPixel, DepthNoise, Grid};
use omnisurf_core::surface_pipeline::{
    SurfaceCalibration, SurfaceDetector, SurfaceModel, SurfaceThresholds,
};
use omnisurf_core::tracker::{Detection, TrackerConfig};
use omnisurf_replay::Target;

use crate::bspline_fit::FitOptions;
use crate::calib_file::{CalibrationFile, Figures, PlaneSection, SensorCalibration};
use crate::error::{fail, CalibrateError};
use crate::fit;
use crate::fit::median;
use crate::sample_mask::SampleMask;
use crate::targets::workspace_polygon;
use crate::targets::{fit_targets, TargetTouch, TouchList, MAD_TO_SIGMA};
use omnisurf_frames::Frames;

mod empty;
mod map;

pub use empty::{fit_empty_surface, EmptySurface};
pub use map::{load_surface, MapBuffers, MapBuffersError, SurfaceLoadError};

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

impl CalibrationFile {
    /// The file of one surface sensor (id 0) with its figures: what
    /// `omnisurf calibrate --mode surface` and the console's guided
    /// calibration write from the same fit; `background_file` names the
    /// background model's sidecar file, when that is the model.
    pub fn of_surface(cal: &SurfaceCalibrated, background_file: Option<String>) -> Self {
        let sensor = SensorCalibration::from_surface_core(
            0,
            &cal.calib,
            &cal.surface,
            Figures {
                fit_mm: (cal.report.fit_rms_mm as f32, cal.report.fit_max_mm as f32),
                plane: cal.plane,
                homography_rms_px: cal.report.homography_rms_px,
                targets: cal.report.targets.0 as u32,
            },
            background_file,
            &cal.mask,
        );
        Self::of_sensor(sensor)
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
}
