//! The calibration file: one versioned TOML document holding, per sensor,
//! everything `omnisurf run` needs (docs/formats.md, "Calibration file").
//!
//! Loading checks every field twice: serde names a missing or mistyped key,
//! and the core's `new_checked` names a value out of range. Either way the
//! error names the file.

use std::path::Path;

use nalgebra::{Matrix3, Vector2, Vector3};
use omnisurf_core::blob::BlobThresholds;
use omnisurf_core::calib::{LateralCalibration, MaskedPlace};
use omnisurf_core::camera::{Distortion, Intrinsics};
use omnisurf_core::geometry::{GeometryError, Homography, Polygon, RigidTransform};
use omnisurf_core::tracker::TrackerConfig;
use omnisurf_core::zone::ZoneSpec;
use serde::{Deserialize, Serialize};

mod error;
mod surface;

pub use error::{
    BackgroundError, BackgroundFileError, CalibFileError, CalibFileErrorKind, SensorError,
    SensorErrorKind,
};
pub use surface::{write_background, Figures, ModelKind, SurfaceSection};

/// The version this program writes and reads.
pub const VERSION: u32 = 1;

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    /// Format version.
    pub version: u32,
    /// One entry per sensor.
    pub sensor: Vec<SensorCalibration>,
}

/// One sensor's calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorCalibration {
    /// Sensor number, as in events.
    pub id: u8,
    /// Detection method.
    pub mode: Mode,
    /// Depth unit of the frames this was made from, mm.
    pub depth_unit_mm: f32,
    /// Camera intrinsics.
    pub camera: CameraSection,
    /// Zone Z (lateral sensors).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zone: Option<ZoneSection>,
    /// Plane P in the camera frame (n · p + offset = 0), for reference.
    pub plane: PlaneSection,
    /// {R, t}.
    pub to_surface: TransformSection,
    /// H and its fit.
    pub homography: HomographySection,
    /// Q.
    pub workspace: WorkspaceSection,
    /// Blob thresholds (lateral sensors).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thresholds: Option<ThresholdSection>,
    /// Tracker settings.
    pub tracker: TrackerSection,
    /// The fitted surface and the surface method's thresholds (surface sensors).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<SurfaceSection>,
}

/// Detection method of a sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// TR-459: camera along the surface.
    Lateral,
    /// Omni-surface: camera looking at an arbitrary surface.
    Surface,
}

/// `[sensor.camera]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct CameraSection {
    pub width: u16,
    pub height: u16,
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distortion: Option<[f32; 5]>,
}

/// `[sensor.zone]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ZoneSection {
    pub line: [[f32; 2]; 2],
    pub rows: u16,
    pub min_depth_mm: f32,
    pub max_depth_mm: f32,
    pub band_low_mm: f32,
    pub band_high_mm: f32,
    /// Places on P where nothing is a touch, `[x, y, radius]` mm: things
    /// lying in the zone at calibration.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub masked: Vec<[f32; 3]>,
}

/// `[sensor.plane]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct PlaneSection {
    pub normal: [f32; 3],
    pub offset_mm: f32,
    pub inliers: u32,
}

/// `[sensor.to_surface]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct TransformSection {
    pub rotation: [[f32; 3]; 3],
    pub translation: [f32; 3],
}

/// `[sensor.homography]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct HomographySection {
    pub matrix: [[f32; 3]; 3],
    pub rms_px: f32,
    pub targets: u32,
}

/// `[sensor.workspace]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct WorkspaceSection {
    pub polygon_mm: Vec<[f32; 2]>,
}

/// `[sensor.thresholds]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ThresholdSection {
    pub merge_distance_mm: f32,
    pub min_width_mm: f32,
    pub max_width_mm: f32,
    pub min_points: u16,
    pub touch_height_mm: f32,
    pub release_height_mm: f32,
    pub tip_band_mm: f32,
}

/// `[sensor.tracker]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct TrackerSection {
    pub gate_px: f32,
    pub dwell_frames: u8,
    pub coast_frames: u8,
    pub process_noise: f32,
    pub measurement_noise: f32,
}

fn rows3(m: &Matrix3<f32>) -> [[f32; 3]; 3] {
    [0, 1, 2].map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)]])
}

fn matrix3(rows: &[[f32; 3]; 3]) -> Matrix3<f32> {
    Matrix3::from_fn(|r, c| rows[r][c])
}

impl CameraSection {
    /// The section of `i`.
    pub fn of(i: &Intrinsics) -> Self {
        Self {
            width: i.width,
            height: i.height,
            fx: i.fx,
            fy: i.fy,
            cx: i.cx,
            cy: i.cy,
            distortion: i.distortion.map(|d| [d.k1, d.k2, d.p1, d.p2, d.k3]),
        }
    }

    /// The intrinsics, not yet checked.
    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics {
            distortion: self.distortion.map(|[k1, k2, p1, p2, k3]| Distortion {
                k1,
                k2,
                p1,
                p2,
                k3,
            }),
            ..Intrinsics::pinhole(self.width, self.height, self.fx, self.fy, self.cx, self.cy)
        }
    }
}

impl TrackerSection {
    /// The section of `k`.
    pub fn of(k: &TrackerConfig) -> Self {
        Self {
            gate_px: k.gate,
            dwell_frames: k.dwell_frames,
            coast_frames: k.coast_frames,
            process_noise: k.process_noise,
            measurement_noise: k.measurement_noise,
        }
    }

    /// The tracker settings.
    pub fn config(&self) -> TrackerConfig {
        TrackerConfig {
            gate: self.gate_px,
            dwell_frames: self.dwell_frames,
            coast_frames: self.coast_frames,
            process_noise: self.process_noise,
            measurement_noise: self.measurement_noise,
        }
    }
}

/// Where a sensor sits, as the core holds it: {R, t}, H and Q.
pub(crate) struct Placement {
    pub to_surface: RigidTransform,
    pub homography: Homography,
    pub workspace: Polygon,
}

impl TransformSection {
    /// The section of `t`.
    pub fn of(t: &RigidTransform) -> Self {
        Self {
            rotation: rows3(&t.rotation),
            translation: t.translation.into(),
        }
    }
}

impl HomographySection {
    /// The section of `h`, with its fit to `targets` touches.
    pub fn of(h: &Homography, rms_px: f32, targets: u32) -> Self {
        Self {
            matrix: rows3(h.matrix()),
            rms_px,
            targets,
        }
    }
}

impl WorkspaceSection {
    /// The section of `q`.
    pub fn of(q: &Polygon) -> Self {
        Self {
            polygon_mm: q.vertices().iter().map(|v| [v.x, v.y]).collect(),
        }
    }
}

impl SensorCalibration {
    /// The sensor's camera, checked.
    pub(crate) fn checked_intrinsics(&self) -> Result<Intrinsics, SensorError> {
        self.camera
            .intrinsics()
            .new_checked()
            .map_err(|e| self.error(SensorErrorKind::Camera(e)))
    }

    /// The error of this sensor.
    pub(crate) fn error(&self, kind: SensorErrorKind) -> SensorError {
        SensorError::new(self.id, kind)
    }

    /// For `map_err`: field `field`'s transform, homography or polygon
    /// was refused.
    fn geometry(&self, field: &'static str) -> impl FnOnce(GeometryError) -> SensorError + '_ {
        move |error| self.error(SensorErrorKind::Geometry { field, error })
    }

    /// {R, t}, H and Q, checked; the error names the field.
    pub(crate) fn placement(&self) -> Result<Placement, SensorError> {
        let to_surface = RigidTransform::new_checked(
            matrix3(&self.to_surface.rotation),
            Vector3::from(self.to_surface.translation),
        )
        .map_err(self.geometry("to_surface"))?;
        let homography = Homography::new_checked(matrix3(&self.homography.matrix))
            .map_err(self.geometry("homography.matrix"))?;
        let vertices: Vec<Vector2<f32>> = self
            .workspace
            .polygon_mm
            .iter()
            .map(|&[x, y]| Vector2::new(x, y))
            .collect();
        let workspace =
            Polygon::new_checked(&vertices).map_err(self.geometry("workspace.polygon_mm"))?;
        Ok(Placement {
            to_surface,
            homography,
            workspace,
        })
    }

    /// The core's runtime calibration of a lateral sensor, checked; the
    /// error names the field.
    pub fn to_lateral_core(&self) -> Result<LateralCalibration, SensorError> {
        if self.mode != Mode::Lateral {
            return Err(self.error(SensorErrorKind::NotMode("lateral")));
        }
        let missing = |field: &'static str| {
            self.error(SensorErrorKind::MissingField {
                field,
                needed_by: "a lateral sensor",
            })
        };
        let z = self.zone.as_ref().ok_or_else(|| missing("zone"))?;
        let t = self
            .thresholds
            .as_ref()
            .ok_or_else(|| missing("thresholds"))?;
        let intrinsics = self.checked_intrinsics()?;
        let zone = ZoneSpec {
            line: [(z.line[0][0], z.line[0][1]), (z.line[1][0], z.line[1][1])],
            rows: z.rows,
            min_depth_mm: z.min_depth_mm,
            max_depth_mm: z.max_depth_mm,
            band_low_mm: z.band_low_mm,
            band_high_mm: z.band_high_mm,
        };
        let Placement {
            to_surface,
            homography,
            workspace,
        } = self.placement()?;
        let mut masked = heapless::Vec::new();
        for &[x_mm, y_mm, radius_mm] in &z.masked {
            masked
                .push(MaskedPlace {
                    x_mm,
                    y_mm,
                    radius_mm,
                })
                .map_err(|_| {
                    self.error(SensorErrorKind::TooManyMasked {
                        found: z.masked.len(),
                    })
                })?;
        }
        let calib = LateralCalibration {
            intrinsics,
            zone,
            to_surface,
            homography,
            workspace,
            merge_distance_mm: t.merge_distance_mm,
            blobs: BlobThresholds {
                min_width_mm: t.min_width_mm,
                max_width_mm: t.max_width_mm,
                min_points: t.min_points,
                touch_height_mm: t.touch_height_mm,
                release_height_mm: t.release_height_mm,
                tip_band_mm: t.tip_band_mm,
            },
            tracker: self.tracker.config(),
            masked,
        };
        calib
            .clone()
            .new_checked()
            .map_err(|e| self.error(SensorErrorKind::Lateral(e)))?;
        Ok(calib)
    }

    /// Sections for a core calibration (plane and fit figures given apart).
    pub fn from_core(
        id: u8,
        depth_unit_mm: f32,
        calib: &LateralCalibration,
        plane: PlaneSection,
        rms_px: f32,
        targets: u32,
    ) -> Self {
        let z = &calib.zone;
        let b = &calib.blobs;
        Self {
            id,
            mode: Mode::Lateral,
            depth_unit_mm,
            camera: CameraSection::of(&calib.intrinsics),
            zone: Some(ZoneSection {
                line: [[z.line[0].0, z.line[0].1], [z.line[1].0, z.line[1].1]],
                rows: z.rows,
                min_depth_mm: z.min_depth_mm,
                max_depth_mm: z.max_depth_mm,
                band_low_mm: z.band_low_mm,
                band_high_mm: z.band_high_mm,
                masked: calib
                    .masked
                    .iter()
                    .map(|m| [m.x_mm, m.y_mm, m.radius_mm])
                    .collect(),
            }),
            plane,
            to_surface: TransformSection::of(&calib.to_surface),
            homography: HomographySection::of(&calib.homography, rms_px, targets),
            workspace: WorkspaceSection::of(&calib.workspace),
            thresholds: Some(ThresholdSection {
                merge_distance_mm: calib.merge_distance_mm,
                min_width_mm: b.min_width_mm,
                max_width_mm: b.max_width_mm,
                min_points: b.min_points,
                touch_height_mm: b.touch_height_mm,
                release_height_mm: b.release_height_mm,
                tip_band_mm: b.tip_band_mm,
            }),
            tracker: TrackerSection::of(&calib.tracker),
            surface: None,
        }
    }
}

impl CalibrationFile {
    /// A file of the one sensor `sensor`.
    pub fn of_sensor(sensor: SensorCalibration) -> Self {
        Self {
            version: VERSION,
            sensor: vec![sensor],
        }
    }

    /// Reads and checks a calibration file.
    pub fn load(path: &Path) -> Result<Self, CalibFileError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| CalibFileError::new(path, CalibFileErrorKind::Read(e)))?;
        Self::from_str(&text).map_err(|kind| CalibFileError::new(path, kind))
    }

    /// Parses and checks a calibration file's text: every field what `run`
    /// accepts (a surface sensor's background sidecar is read by
    /// [`SensorCalibration::load_background`]).
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(text: &str) -> Result<Self, CalibFileErrorKind> {
        let file: Self = toml::from_str(text)
            .map_err(|e| CalibFileErrorKind::Toml(e.to_string().trim_end().replace('\n', " ")))?;
        if file.version != VERSION {
            return Err(CalibFileErrorKind::Version {
                found: file.version,
            });
        }
        if file.sensor.is_empty() {
            return Err(CalibFileErrorKind::NoSensor);
        }
        for s in &file.sensor {
            match s.mode {
                Mode::Lateral => s.to_lateral_core().map(drop),
                Mode::Surface => s.to_surface_core().map(drop),
            }?;
        }
        Ok(file)
    }

    /// Writes the file (whole, or not at all: through a temporary file),
    /// after reading its text back as `load` will: a file `run` would
    /// refuse is never written.
    pub fn save(&self, path: &Path) -> Result<(), CalibFileError> {
        let err = |kind| CalibFileError::new(path, kind);
        let text = toml::to_string(self).map_err(|e| err(CalibFileErrorKind::Serialize(e)))?;
        Self::from_str(&text).map_err(|e| err(CalibFileErrorKind::WouldNotLoad(Box::new(e))))?;
        let tmp = path.with_extension("toml.tmp");
        std::fs::write(&tmp, text).map_err(|e| err(CalibFileErrorKind::Write(e)))?;
        std::fs::rename(&tmp, path).map_err(|e| err(CalibFileErrorKind::Write(e)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> CalibrationFile {
        let level = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0);
        let square = [
            Vector2::new(-500.0, 0.0),
            Vector2::new(500.0, 0.0),
            Vector2::new(500.0, 3000.0),
            Vector2::new(-500.0, 3000.0),
        ];
        let calib = LateralCalibration {
            intrinsics: Intrinsics::pinhole(640, 480, 570.3, 570.3, 319.5, 239.5),
            zone: ZoneSpec {
                line: [(0.0, 280.9), (639.0, 274.2)],
                rows: 43,
                min_depth_mm: 600.0,
                max_depth_mm: 1900.0,
                band_low_mm: -10.0,
                band_high_mm: 25.0,
            },
            to_surface: RigidTransform::new_checked(level, Vector3::new(0.0, 0.0, 70.125)).unwrap(),
            homography: Homography::new_checked(Matrix3::new(
                0.87, 0.001, 384.1, -0.002, 0.869, -597.3, 1e-6, 2e-7, 1.0,
            ))
            .unwrap(),
            workspace: Polygon::new_checked(&square).unwrap(),
            merge_distance_mm: 15.0,
            blobs: BlobThresholds::default(),
            tracker: TrackerConfig::default(),
            masked: heapless::Vec::from_slice(&[MaskedPlace {
                x_mm: -300.0,
                y_mm: 1200.0,
                radius_mm: 25.0,
            }])
            .unwrap(),
        };
        let plane = PlaneSection {
            normal: [0.0, -1.0, 0.0],
            offset_mm: 70.1,
            inliers: 999,
        };
        CalibrationFile {
            version: VERSION,
            sensor: vec![SensorCalibration::from_core(
                0, 1.0, &calib, plane, 0.37, 13,
            )],
        }
    }

    #[test]
    fn save_then_load_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("calib.toml");
        let file = sample();
        file.save(&path).unwrap();
        let loaded = CalibrationFile::load(&path).unwrap();
        assert_eq!(loaded, file);
        assert_eq!(
            loaded.sensor[0].to_lateral_core().unwrap(),
            file.sensor[0].to_lateral_core().unwrap()
        );
    }

    fn refused(edit: impl Fn(&str) -> String) -> String {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("calib.toml");
        sample().save(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, edit(&text)).unwrap();
        let err = CalibrationFile::load(&path).unwrap_err().to_string();
        assert!(err.starts_with(&path.display().to_string()), "{err}");
        err
    }

    #[test]
    fn corrupt_files_are_refused_naming_the_field() {
        let err = refused(|t| t.replacen("fx = 570.2999877929688\n", "", 1));
        assert!(err.contains("missing field `fx`"), "{err}");
        let err = refused(|t| t.replacen("fx = 570.2999877929688", "fx = -1.0", 1));
        assert!(err.contains("camera") && err.contains("focal"), "{err}");
        let err = refused(|t| t.replacen("384.1000061035156", "nan", 1));
        assert!(
            err.contains("homography.matrix") && err.contains("not finite"),
            "{err}"
        );
        let err = refused(|t| t.replacen("version = 1", "version = 9", 1));
        assert!(err.contains("field `version`"), "{err}");
        let err = refused(|t| t.replacen("merge_distance_mm = 15.0", "merge_distance_mm = 0.0", 1));
        assert!(err.contains("merge_distance_mm"), "{err}");
        let err = refused(|t| t[..t.len() / 2].to_string());
        assert!(!err.is_empty());
        // A workspace polygon that crosses itself.
        let err = refused(|t| {
            let start = t.find("polygon_mm = [").unwrap();
            let end = start + t[start..].find('\n').unwrap() + 1;
            format!(
                "{}polygon_mm = [[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]]\n{}",
                &t[..start],
                &t[end..]
            )
        });
        assert!(
            err.contains("workspace.polygon_mm") && err.contains("cross"),
            "{err}"
        );
        // A singular homography.
        let err = refused(|t| {
            let start = t.find("matrix = [").unwrap();
            let end = start + t[start..].find('\n').unwrap() + 1;
            format!(
                "{}matrix = [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]]\n{}",
                &t[..start],
                &t[end..]
            )
        });
        assert!(
            err.contains("homography") && err.contains("singular"),
            "{err}"
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(128))]
        /// Whatever `save` writes, `load` reads: a calibration with a
        /// self-crossing workspace, a singular H, an empty zone or a
        /// non-finite number is refused before anything is written.
        #[test]
        fn whatever_is_saved_loads(
            polygon in proptest::collection::vec((-3000.0..3000.0f32, -3000.0..3000.0f32), 0..9),
            h in proptest::array::uniform9(-2.0..2.0f32),
            singular in proptest::bool::ANY,
            rows in 0u16..600,
            depths in (-100.0..3000.0f32, -100.0..3000.0f32),
            nan_at in 0usize..12,
        ) {
            let mut file = sample();
            let s = &mut file.sensor[0];
            s.workspace.polygon_mm = polygon.iter().map(|&(x, y)| [x, y]).collect();
            let mut m = [[h[0], h[1], h[2]], [h[3], h[4], h[5]], [h[6], h[7], h[8]]];
            if singular {
                m[2] = m[1];
            }
            if let Some(v) = m.iter_mut().flatten().nth(nan_at) {
                *v = f32::NAN;
            }
            s.homography.matrix = m;
            if let Some(z) = s.zone.as_mut() {
                z.rows = rows;
                (z.min_depth_mm, z.max_depth_mm) = depths;
            }
            let dir = tempfile::tempdir().map_err(|e| proptest::test_runner::TestCaseError::fail(e.to_string()))?;
            let path = dir.path().join("c.toml");
            match file.save(&path) {
                Ok(()) => {
                    proptest::prop_assert!(CalibrationFile::load(&path).is_ok());
                }
                Err(e) => {
                    proptest::prop_assert!(!path.exists(), "refused but written: {}", e);
                    proptest::prop_assert!(e.to_string().contains("would not load"), "{}", e);
                }
            }
        }
    }
}
