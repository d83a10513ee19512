//! The surface sensor's part of the calibration file: `[sensor.surface]`
//! (the B-spline, σ(z), the thresholds) and the background model's sidecar
//! file, both checked at load with errors that name the field.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use omnisurf_core::bspline::BSplineSurface;
use omnisurf_core::surface::{BackgroundPixel, BandSpec, DepthNoise, Grid};
use omnisurf_core::surface_pipeline::{SurfaceCalibration, SurfaceModel, SurfaceThresholds};
use serde::{Deserialize, Serialize};

use crate::sample_mask::SampleMask;

use super::{
    BackgroundError, BackgroundFileError, CameraSection, HomographySection, Mode, Placement,
    PlaneSection, SensorCalibration, SensorError, SensorErrorKind, TrackerSection,
    TransformSection, WorkspaceSection,
};

/// Which model decides the distance to the surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// The fitted B-spline.
    Bspline,
    /// The per-pixel background (in `background_file`).
    Background,
}

/// `[sensor.surface]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct SurfaceSection {
    pub model: ModelKind,
    /// Image pixels between samples.
    pub stride: u16,
    pub degree: [usize; 2],
    /// Control grid (n_u, n_v); `control` holds n_u * n_v points, u major.
    pub grid: [usize; 2],
    pub knots_u: Vec<f32>,
    pub knots_v: Vec<f32>,
    pub control: Vec<[f32; 3]>,
    pub fit_rms_mm: f32,
    pub fit_max_mm: f32,
    pub noise_a_mm: f32,
    pub noise_b_per_mm: f32,
    pub band_low_mm: f32,
    pub band_high_mm: f32,
    pub noise_sigmas: f32,
    pub merge_distance_mm: f32,
    pub min_hand_points: u16,
    pub finger_band_mm: f32,
    pub min_finger_points: u16,
    pub tip_points: u16,
    pub finger_thickness_mm: f32,
    pub touch_margin_mm: f32,
    pub release_margin_mm: f32,
    /// The background model's file, relative to the calibration file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub background_file: Option<String>,
    /// Samples where nothing is detected (things lying on the surface when
    /// it was calibrated): `[row, first column, last column]` of the grid.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub masked: Vec<[u16; 3]>,
}

/// What a surface calibration measured, kept in the file for reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Figures {
    /// B-spline fit RMS and largest error, mm.
    pub fit_mm: (f32, f32),
    /// The plane of the surface frame.
    pub plane: PlaneSection,
    /// RMS error of H, display pixels.
    pub homography_rms_px: f32,
    /// Targets H was fitted to.
    pub targets: u32,
}

impl SensorCalibration {
    /// A surface sensor's sections.
    pub fn from_surface_core(
        id: u8,
        calib: &SurfaceCalibration,
        surface: &BSplineSurface,
        figures: Figures,
        background_file: Option<String>,
        mask: &SampleMask,
    ) -> Self {
        let t = &calib.thresholds;
        let (du, dv) = surface.degree();
        let (nu, nv) = surface.grid();
        Self {
            id,
            mode: Mode::Surface,
            depth_unit_mm: calib.depth_unit_mm,
            camera: CameraSection::of(&calib.intrinsics),
            zone: None,
            plane: figures.plane,
            to_surface: TransformSection::of(&calib.to_surface),
            homography: HomographySection::of(
                &calib.homography,
                figures.homography_rms_px,
                figures.targets,
            ),
            workspace: WorkspaceSection::of(&calib.workspace),
            thresholds: None,
            tracker: TrackerSection::of(&calib.tracker),
            surface: Some(SurfaceSection {
                model: match calib.model {
                    SurfaceModel::BSpline(_) => ModelKind::Bspline,
                    SurfaceModel::Background => ModelKind::Background,
                },
                stride: calib.stride,
                degree: [du, dv],
                grid: [nu, nv],
                knots_u: surface.knots_u().to_vec(),
                knots_v: surface.knots_v().to_vec(),
                control: surface.control().iter().map(|c| [c.x, c.y, c.z]).collect(),
                fit_rms_mm: figures.fit_mm.0,
                fit_max_mm: figures.fit_mm.1,
                noise_a_mm: calib.noise.a_mm,
                noise_b_per_mm: calib.noise.b_per_mm,
                band_low_mm: t.band.low_mm,
                band_high_mm: t.band.high_mm,
                noise_sigmas: t.band.noise_sigmas,
                merge_distance_mm: t.merge_distance_mm,
                min_hand_points: t.min_hand_points,
                finger_band_mm: t.finger_band_mm,
                min_finger_points: t.min_finger_points,
                tip_points: t.tip_points,
                finger_thickness_mm: t.finger_thickness_mm,
                touch_margin_mm: t.touch_margin_mm,
                release_margin_mm: t.release_margin_mm,
                background_file,
                masked: mask.runs().to_vec(),
            }),
        }
    }

    /// The fitted B-spline of a surface sensor; the error names the field.
    pub fn bspline(&self) -> Result<BSplineSurface, SensorError> {
        let s = self.surface_section()?;
        let control: Vec<Vector3<f32>> = s.control.iter().map(|&c| Vector3::from(c)).collect();
        BSplineSurface::new_checked(
            (s.degree[0], s.degree[1]),
            &s.knots_u,
            &s.knots_v,
            (s.grid[0], s.grid[1]),
            &control,
        )
        .map_err(|e| self.error(SensorErrorKind::Spline(e)))
    }

    fn surface_section(&self) -> Result<&SurfaceSection, SensorError> {
        if self.mode != Mode::Surface {
            return Err(self.error(SensorErrorKind::NotMode("surface")));
        }
        self.surface.as_ref().ok_or_else(|| {
            self.error(SensorErrorKind::MissingField {
                field: "surface",
                needed_by: "a surface sensor",
            })
        })
    }

    /// Where a surface sensor detects nothing, checked against its grid;
    /// the error names the field.
    pub fn sample_mask(&self) -> Result<SampleMask, SensorError> {
        let s = self.surface_section()?;
        let grid = Grid::new(self.camera.width, self.camera.height, s.stride)
            .ok_or_else(|| self.error(SensorErrorKind::Stride))?;
        SampleMask::from_runs(s.masked.clone(), grid)
            .map_err(|e| self.error(SensorErrorKind::Masked(e)))
    }

    /// The core's surface calibration, checked; the error names the field.
    pub fn to_surface_core(&self) -> Result<SurfaceCalibration, SensorError> {
        let s = self.surface_section()?;
        let surface = self.bspline()?;
        self.sample_mask()?;
        let intrinsics = self.checked_intrinsics()?;
        let Placement {
            to_surface,
            homography,
            workspace,
        } = self.placement()?;
        let calib = SurfaceCalibration {
            intrinsics,
            to_surface,
            homography,
            workspace,
            model: match s.model {
                ModelKind::Bspline => SurfaceModel::BSpline(surface),
                ModelKind::Background => SurfaceModel::Background,
            },
            noise: DepthNoise {
                a_mm: s.noise_a_mm,
                b_per_mm: s.noise_b_per_mm,
            },
            stride: s.stride,
            depth_unit_mm: self.depth_unit_mm,
            thresholds: SurfaceThresholds {
                band: BandSpec {
                    low_mm: s.band_low_mm,
                    high_mm: s.band_high_mm,
                    noise_sigmas: s.noise_sigmas,
                },
                merge_distance_mm: s.merge_distance_mm,
                min_hand_points: s.min_hand_points,
                finger_band_mm: s.finger_band_mm,
                min_finger_points: s.min_finger_points,
                tip_points: s.tip_points,
                finger_thickness_mm: s.finger_thickness_mm,
                touch_margin_mm: s.touch_margin_mm,
                release_margin_mm: s.release_margin_mm,
            },
            tracker: self.tracker.config(),
        };
        calib
            .clone()
            .new_checked()
            .map_err(|e| self.error(SensorErrorKind::Surface(e)))?;
        if s.model == ModelKind::Background && s.background_file.is_none() {
            return Err(self.error(SensorErrorKind::MissingField {
                field: "surface.background_file",
                needed_by: "the background model",
            }));
        }
        Ok(calib)
    }

    /// The background model of a surface sensor whose model is the
    /// background, read from its file (relative to `calib_path`).
    pub fn load_background(
        &self,
        calib_path: &Path,
    ) -> Result<Option<Vec<BackgroundPixel>>, BackgroundError> {
        let s = self.surface_section()?;
        let Some(name) = (s.model == ModelKind::Background)
            .then_some(())
            .and(s.background_file.as_ref())
        else {
            return Ok(None);
        };
        let path = sidecar(calib_path, name);
        let calib = self.to_surface_core()?;
        let grid = calib
            .grid()
            .ok_or_else(|| self.error(SensorErrorKind::Stride))?;
        read_background(&path, grid.len()).map(Some)
    }
}

fn sidecar(calib_path: &Path, name: &str) -> PathBuf {
    calib_path.parent().unwrap_or(Path::new(".")).join(name)
}

/// Magic and version of the background file: `OSBG`, 1, then the sample
/// count (u32) and per sample mean (f32), spread (f32), count (u16), all
/// little-endian: exact on a round trip.
const MAGIC: &[u8; 4] = b"OSBG";

/// Writes a background model next to the calibration file.
pub fn write_background(
    calib_path: &Path,
    name: &str,
    pixels: &[BackgroundPixel],
) -> Result<(), BackgroundError> {
    let path = sidecar(calib_path, name);
    let mut out = Vec::with_capacity(12 + pixels.len() * 10);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&1u32.to_le_bytes());
    out.extend_from_slice(&(pixels.len() as u32).to_le_bytes());
    for p in pixels {
        out.extend_from_slice(&p.mean_mm.to_le_bytes());
        out.extend_from_slice(&p.spread_mm.to_le_bytes());
        out.extend_from_slice(&p.count.to_le_bytes());
    }
    std::fs::write(&path, out).map_err(|e| file_error(&path, BackgroundFileError::Write(e)))
}

fn file_error(path: &Path, kind: BackgroundFileError) -> BackgroundError {
    BackgroundError::File {
        path: path.to_path_buf(),
        kind,
    }
}

fn read_background(path: &Path, samples: usize) -> Result<Vec<BackgroundPixel>, BackgroundError> {
    let bytes = std::fs::read(path).map_err(|e| file_error(path, BackgroundFileError::Read(e)))?;
    let bad = |kind| file_error(path, kind);
    if bytes.len() < 12 || &bytes[..4] != MAGIC {
        return Err(bad(BackgroundFileError::NotBackground));
    }
    let word = |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    if word(4) != 1 {
        return Err(bad(BackgroundFileError::Version));
    }
    let n = word(8) as usize;
    if n != samples || bytes.len() != 12 + 10 * n {
        return Err(bad(BackgroundFileError::Samples {
            found: n,
            grid: samples,
        }));
    }
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let i = 12 + 10 * k;
        let mean = f32::from_bits(word(i));
        let spread = f32::from_bits(word(i + 4));
        if !(mean.is_finite() && spread.is_finite() && mean >= 0.0 && spread >= 0.0) {
            return Err(bad(BackgroundFileError::BadSample(k)));
        }
        out.push(BackgroundPixel {
            mean_mm: mean,
            spread_mm: spread,
            count: u16::from_le_bytes([bytes[i + 8], bytes[i + 9]]),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib_file::{CalibrationFile, VERSION};
    use nalgebra::{Matrix3, Vector2};
    use omnisurf_core::camera::Intrinsics;
    use omnisurf_core::geometry::{Homography, Polygon, RigidTransform};
    use omnisurf_core::tracker::TrackerConfig;

    fn surface() -> BSplineSurface {
        let knots = [0.0, 0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 1.0];
        let g = [0.0, 1.0 / 6.0, 0.5, 5.0 / 6.0, 1.0];
        let mut control = Vec::new();
        for a in g {
            for b in g {
                let (x, y) = (-300.0 + 600.0 * a, -220.0 + 440.0 * b);
                control.push(Vector3::new(x, y, 0.0001 * x * x - 3.3));
            }
        }
        BSplineSurface::new_checked((3, 3), &knots, &knots, (5, 5), &control).unwrap()
    }

    fn sample(model: SurfaceModel, background_file: Option<String>) -> CalibrationFile {
        let down = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        let square = [
            Vector2::new(-300.0, -220.0),
            Vector2::new(300.0, -220.0),
            Vector2::new(300.0, 220.0),
            Vector2::new(-300.0, 220.0),
        ];
        let calib = SurfaceCalibration {
            intrinsics: Intrinsics::pinhole(640, 480, 570.3, 570.3, 319.5, 239.5),
            to_surface: RigidTransform::new_checked(down, Vector3::new(0.0, 0.0, 1000.125))
                .unwrap(),
            homography: Homography::new_checked(Matrix3::new(
                1.01, 0.002, 300.3, -0.001, 0.99, 220.7, 1e-6, 2e-7, 1.0,
            ))
            .unwrap(),
            workspace: Polygon::new_checked(&square).unwrap(),
            model,
            noise: DepthNoise {
                a_mm: 0.41,
                b_per_mm: 1.51e-6,
            },
            stride: 2,
            depth_unit_mm: 1.0,
            thresholds: SurfaceThresholds {
                finger_thickness_mm: 15.3,
                ..SurfaceThresholds::default()
            },
            tracker: TrackerConfig::default(),
        };
        let plane = PlaneSection {
            normal: [0.0, 0.0, -1.0],
            offset_mm: 1000.125,
            inliers: 9999,
        };
        CalibrationFile {
            version: VERSION,
            sensor: vec![SensorCalibration::from_surface_core(
                0,
                &calib,
                &surface(),
                Figures {
                    fit_mm: (0.41, 1.9),
                    plane,
                    homography_rms_px: 0.77,
                    targets: 9,
                },
                background_file,
                &SampleMask::from_runs(vec![[0, 0, 3], [5, 2, 4]], calib.grid().unwrap()).unwrap(),
            )],
        }
    }

    #[test]
    fn a_surface_calibration_round_trips_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("calib.toml");
        let file = sample(SurfaceModel::BSpline(surface()), None);
        file.save(&path).unwrap();
        let loaded = CalibrationFile::load(&path).unwrap();
        assert_eq!(loaded, file);
        let core = loaded.sensor[0].to_surface_core().unwrap();
        assert_eq!(core, file.sensor[0].to_surface_core().unwrap());
        assert_eq!(core.model, SurfaceModel::BSpline(surface()));
        assert!(loaded.sensor[0]
            .to_lateral_core()
            .unwrap_err()
            .to_string()
            .contains("not a lateral sensor"));
        // The background model and its file, exactly too.
        let file = sample(
            SurfaceModel::Background,
            Some("calib.toml.background".into()),
        );
        file.save(&path).unwrap();
        let grid = file.sensor[0].to_surface_core().unwrap().grid().unwrap();
        let bg: Vec<BackgroundPixel> = (0..grid.len())
            .map(|i| BackgroundPixel {
                mean_mm: 1000.0 + i as f32 * 0.001,
                spread_mm: 1.0 / (1.0 + i as f32),
                count: (i % 31) as u16,
            })
            .collect();
        write_background(&path, "calib.toml.background", &bg).unwrap();
        let loaded = CalibrationFile::load(&path).unwrap();
        assert_eq!(loaded, file);
        assert_eq!(loaded.sensor[0].load_background(&path).unwrap(), Some(bg));
    }

    fn refused(edit: impl Fn(&str) -> String) -> String {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("calib.toml");
        sample(SurfaceModel::BSpline(surface()), None)
            .save(&path)
            .unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let edited = edit(&text);
        assert_ne!(edited, text, "the edit changed nothing");
        std::fs::write(&path, edited).unwrap();
        let err = CalibrationFile::load(&path).unwrap_err().to_string();
        assert!(err.starts_with(&path.display().to_string()), "{err}");
        err
    }

    fn replace_line(t: &str, key: &str, line: &str) -> String {
        let start = t.find(&format!("\n{key} = ")).unwrap() + 1;
        let end = start + t[start..].find('\n').unwrap();
        format!("{}{line}{}", &t[..start], &t[end..])
    }

    #[test]
    fn a_corrupt_surface_is_refused_naming_the_field() {
        let err = refused(|t| t.replacen("-3.299999952316284", "nan", 1));
        assert!(
            err.contains("surface field `control`") && err.contains("not finite"),
            "{err}"
        );
        let err = refused(|t| {
            replace_line(
                t,
                "knots_u",
                "knots_u = [0.0, 0.0, 0.0, 0.0, 0.7, 0.5, 1.0, 1.0, 1.0]",
            )
        });
        assert!(
            err.contains("`knots_u`") && err.contains("must increase"),
            "{err}"
        );
        let err = refused(|t| {
            replace_line(
                t,
                "knots_v",
                "knots_v = [0.0, 0.0, 0.0, 0.0, nan, 1.0, 1.0, 1.0, 1.0]",
            )
        });
        assert!(
            err.contains("`knots_v`") && err.contains("not finite"),
            "{err}"
        );
        // A 17 x 17 grid is more than the core holds.
        let err = refused(|t| {
            let t = replace_line(t, "grid", "grid = [17, 17]");
            let pts = vec!["[0.0, 0.0, 0.0]"; 289].join(", ");
            let t = replace_line(&t, "control", &format!("control = [{pts}]"));
            let knots: Vec<String> = (0..21)
                .map(|i| format!("{:.1}", (i as f32 / 20.0)))
                .collect();
            let t = replace_line(&t, "knots_u", &format!("knots_u = [{}]", knots.join(", ")));
            replace_line(&t, "knots_v", &format!("knots_v = [{}]", knots.join(", ")))
        });
        assert!(
            err.contains("surface field `grid`") && err.contains("capacity"),
            "{err}"
        );
        let err = refused(|t| replace_line(t, "masked", "masked = [[0, 0, 3], [5, 4, 2]]"));
        assert!(
            err.contains("field `surface.masked`") && err.contains("run 1 [5, 4, 2]"),
            "{err}"
        );
        let err = refused(|t| replace_line(t, "tip_points", "tip_points = 0"));
        assert!(err.contains("tip_points"), "{err}");
        let err = refused(|t| replace_line(t, "release_margin_mm", "release_margin_mm = 1.0"));
        assert!(err.contains("release_margin_mm"), "{err}");
        let err = refused(|t| t.replacen("model = \"bspline\"", "model = \"background\"", 1));
        assert!(err.contains("background_file"), "{err}");
        let err = refused(|t| t.replacen("[sensor.surface]", "[sensor.surfaces]", 1));
        assert!(err.contains("surface"), "{err}");
        let err = refused(|t| replace_line(t, "fx", "fx = nan"));
        assert!(err.contains("camera") && err.contains("fx"), "{err}");
    }
}
