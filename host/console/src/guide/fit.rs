//! The fits a guided session asks for, run off the frame loop: the empty
//! surface after step 1, the calibration after the last target.

use std::path::PathBuf;

use serde::Serialize;

use omnisurf_calib::bspline_fit::FitOptions;
use omnisurf_calib::calib_file::CalibrationFile;
use omnisurf_calib::calibrate::{calibrate_lateral, propose_horizon, LateralOptions};
use omnisurf_calib::calibrate_surface::{
    calibrate_surface, fit_empty_surface, ModelChoice, SurfaceOptions,
};
use omnisurf_calib::targets::{TargetTouch, TouchList};
use omnisurf_replay::{Recording, Target};

use super::GuideMethod;

/// One target's check after the fit.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TargetCheck {
    /// The target, display pixels.
    pub target: [f32; 2],
    /// Its hold, frames of the session's recording.
    pub frames: [u32; 2],
    /// |H(touch) - target|, display pixels (none: no touch found).
    pub residual_px: Option<f32>,
    /// Left out of H.
    pub outlier: bool,
}

/// The fit's figures, as the page shows them.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FitView {
    /// RMS of H over the targets used, display pixels.
    pub homography_rms_px: f32,
    /// Targets used of those given.
    pub targets_used: usize,
    /// Per target.
    pub checks: Vec<TargetCheck>,
    /// The rest of the fit's report, lines as `omnisurf calibrate` prints
    /// them (lateral: the zone, P and Q; surface: the region, the fit, the
    /// noise, τ, H and Q).
    pub report: Vec<String>,
}

/// A fitted calibration, kept until it is saved.
pub struct Fitted {
    pub(super) file: CalibrationFile,
    pub(super) view: FitView,
    /// Lateral: the L and τh it used.
    pub(super) horizon: Option<([[f32; 2]; 2], u16)>,
}

/// Surface: the fit of the empty surface after step 1.
pub struct EmptyFit {
    /// As the page shows it.
    pub(super) lines: Vec<String>,
    /// Its error map, PNG.
    pub(super) picture: Vec<u8>,
}

/// What a fit job gives back.
pub enum FitResult {
    /// The empty surface, after step 1.
    EmptySurface(Result<EmptyFit, FitError>),
    /// The calibration, after the last target.
    Calibration(Result<Fitted, FitError>),
}

/// Why a fit of the session failed. Its text is shown to the user.
#[derive(Debug)]
#[non_exhaustive]
pub enum FitError {
    /// The session's recording cannot be read.
    Recording(omnisurf_replay::ReplayError),
    /// The calibration refused the recording and the holds.
    Fit(omnisurf_calib::CalibrateError),
    /// The empty surface's error map cannot be encoded as PNG.
    Picture(omnisurf_picture::EncodeError),
}

impl std::fmt::Display for FitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Recording(e) => write!(f, "{e}"),
            Self::Fit(e) => write!(f, "{e}"),
            Self::Picture(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for FitError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Recording(e) => Some(e),
            Self::Fit(e) => Some(e),
            Self::Picture(e) => Some(e),
        }
    }
}

/// Which fit a job makes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum FitKind {
    /// Surface: the empty surface, after step 1.
    EmptySurface,
    /// The calibration, after the last target.
    Calibration,
}

/// The recording and holds a fit reads.
pub struct FitJob {
    pub(super) kind: FitKind,
    pub(super) method: GuideMethod,
    pub(super) recording: PathBuf,
    pub(super) targets: Vec<Target>,
    pub(super) depth_range_mm: (f32, f32),
    pub(super) empty_frames: usize,
    pub(super) max_rms_mm: f64,
    pub(super) model: ModelChoice,
    /// L and τh as moved on the page, else proposed from the recording.
    pub(super) horizon: Option<([(f32, f32); 2], u16)>,
}

impl FitJob {
    /// `omnisurf calibrate` on the session so far, with its default
    /// options but what the guide was given.
    pub fn run(&self) -> FitResult {
        let frames = Recording::open(&self.recording).map_err(FitError::Recording);
        match self.kind {
            FitKind::EmptySurface => {
                FitResult::EmptySurface(frames.and_then(|mut f| self.empty_surface(&mut f)))
            }
            FitKind::Calibration => {
                FitResult::Calibration(frames.and_then(|mut f| match self.method {
                    GuideMethod::Lateral => self.lateral(&mut f),
                    GuideMethod::Surface => self.surface(&mut f),
                }))
            }
        }
    }

    /// `calibrate --mode surface`'s options, with what the guide was given.
    pub(super) fn surface_options(&self) -> SurfaceOptions {
        SurfaceOptions {
            empty_frames: self.empty_frames,
            fit: FitOptions {
                max_rms_mm: self.max_rms_mm,
                ..FitOptions::default()
            },
            model: self.model,
            ..SurfaceOptions::default()
        }
    }

    /// The empty surface fitted as `calibrate_surface` begins, no target
    /// touched yet, and its error map.
    fn empty_surface(&self, frames: &mut Recording) -> Result<EmptyFit, FitError> {
        let e = fit_empty_surface(frames, &[], &self.surface_options()).map_err(FitError::Fit)?;
        let f = &e.fitted;
        let lines = vec![
            format!(
                "empty surface fit: RMS {:.2} mm, max {:.2} mm, {g}x{g} control points, \
                 {} of {} samples that read the empty surface ({} valid pixels)",
                f.rms_mm,
                f.max_mm,
                e.region.len(),
                e.region.valid,
                e.valid,
                g = f.grid
            ),
            format!(
                "depth noise with the fit RMS: {:.2} mm at 1 m",
                e.noise.sigma_mm(1000.0)
            ),
        ];
        Ok(EmptyFit {
            lines,
            picture: e.error_picture().png().map_err(FitError::Picture)?,
        })
    }

    /// `--mode lateral`: L and τh as moved on the page (as `--horizon` and
    /// `--zone-rows`), else proposed from the whole recording.
    fn lateral(&self, frames: &mut Recording) -> Result<Fitted, FitError> {
        let (line, rows, how) = match self.horizon {
            Some((line, rows)) => (line, rows, "moved on the page"),
            None => {
                let p = propose_horizon(frames, self.depth_range_mm).map_err(FitError::Fit)?;
                (p.line, p.rows, "proposed")
            }
        };
        let options = LateralOptions {
            horizon: line,
            zone_rows: rows,
            depth_range_mm: self.depth_range_mm,
            workspace_uv: None,
            ..LateralOptions::default()
        };
        let unit = frames.camera().depth_unit_mm;
        let (calib, plane, report) =
            calibrate_lateral(frames, &self.targets, &options).map_err(FitError::Fit)?;
        let [(u1, v1), (u2, v2)] = line;
        let (near, far) = self.depth_range_mm;
        let view = FitView {
            homography_rms_px: report.homography_rms_px,
            targets_used: report.targets_used,
            checks: checks(&report.touches),
            report: vec![
                format!(
                    "zone: L ({u1:.1}, {v1:.1}) to ({u2:.1}, {v2:.1}), τh {rows} rows ({how}), \
                     depth {near}-{far} mm"
                ),
                format!(
                    "plane: {} of {} fingertip samples are inliers",
                    report.plane_inliers, report.plane_samples
                ),
                format!("workspace: {} vertices", report.workspace_vertices),
            ],
        };
        let file = CalibrationFile::of_lateral(&calib, plane, &report, unit);
        Ok(Fitted {
            file,
            view,
            horizon: Some(([[u1, v1], [u2, v2]], rows)),
        })
    }

    /// `--mode surface`: the recording's first `empty_frames` frames are
    /// the empty surface; the B-spline model and Q the hull of the touches.
    fn surface(&self, frames: &mut Recording) -> Result<Fitted, FitError> {
        let cal = calibrate_surface(frames, &self.targets, &self.surface_options())
            .map_err(FitError::Fit)?;
        let r = &cal.report;
        let full = r.to_string();
        let list = TouchList(&r.touches).to_string();
        let view = FitView {
            homography_rms_px: r.homography_rms_px,
            targets_used: r.targets.0,
            checks: checks(&r.touches),
            report: full
                .strip_suffix(&list)
                .unwrap_or(&full)
                .lines()
                .map(str::to_owned)
                .collect(),
        };
        Ok(Fitted {
            file: CalibrationFile::of_surface(&cal, None),
            view,
            horizon: None,
        })
    }
}

/// Each target's check from the fit's touches.
pub(super) fn checks(touches: &[TargetTouch]) -> Vec<TargetCheck> {
    touches
        .iter()
        .map(|t| TargetCheck {
            target: [t.target.u, t.target.v],
            frames: [t.target.frame_start, t.target.frame_end],
            residual_px: t.residual,
            outlier: t.outlier || t.above_tips,
        })
        .collect()
}
