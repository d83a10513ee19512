//! One surface seen by one or more sensors: a detector per sensor (lateral
//! or surface method), the multi-sensor merge (`core::fusion`, TR-459 Sec.
//! 3.3) and one tracker, so a finger keeps its touch id when it moves from
//! one sensor's area into the next. With one sensor the merge is skipped and
//! this is the core's `Pipeline` (or `SurfacePipeline`), step for step.

use std::path::PathBuf;

use omnisurf_calib::calib_file::{CalibFileError, CalibrationFile, Mode, SensorError};
use omnisurf_calib::calibrate_surface::{self, MapBuffers, SurfaceLoadError};
use omnisurf_core::calib::{CalibError, LateralCalibration};
use omnisurf_core::config::{MAX_BLOBS, MAX_SENSORS};
use omnisurf_core::event::TouchEvent;
use omnisurf_core::frame::{DepthFrame, FrameError};
use omnisurf_core::fusion::{Fusion, FusionConfig, FusionError, FusionStats, SensorGeometry};
use omnisurf_core::io::FrameInfo;
use omnisurf_core::pipeline::{lifted_from_view, LateralDetector, SpotViewer};
use omnisurf_core::stats::FrameStats;
use omnisurf_core::surface_pipeline::{MapError, SurfaceCalibration, SurfaceDetector, SurfaceMap};
use omnisurf_core::tracker::{Detection, Tracker};

/// Events of one time step.
pub type Events = heapless::Vec<TouchEvent, { omnisurf_core::config::MAX_EVENTS }>;

/// Every sensor's detections of one step, before the merge.
type StepDetections = heapless::Vec<Detection, { MAX_BLOBS * MAX_SENSORS }>;

/// One sensor's calibration, by method. A surface sensor's map (per-sample
/// band and surface depth) is borrowed from the caller, who keeps it.
#[allow(clippy::large_enum_variant)] // a handful, made once per run
pub enum Calibration<'a> {
    /// TR-459: the camera looks along the surface.
    Lateral(LateralCalibration),
    /// Omni-surface: the camera looks at the surface.
    Surface(SurfaceCalibration, SurfaceMap<'a>),
}

impl From<LateralCalibration> for Calibration<'_> {
    fn from(c: LateralCalibration) -> Self {
        Self::Lateral(c)
    }
}

/// One sensor's detection stages.
#[derive(Debug)]
pub enum Detector<'a> {
    /// The lateral method.
    Lateral(Box<LateralDetector>),
    /// The surface method.
    Surface(Box<SurfaceDetector<'a>>),
}

impl Detector<'_> {
    fn detect(
        &mut self,
        frame: &DepthFrame<'_>,
        out: &mut heapless::Vec<Detection, MAX_BLOBS>,
        stats: &mut FrameStats,
    ) -> Result<(), FrameError> {
        match self {
            Self::Lateral(d) => d.detect(frame, out, stats),
            Self::Surface(d) => d.detect(frame, out, stats),
        }
    }

    /// The lifted detections for the touches no detection in `out` is
    /// near whose place this sensor sees clear.
    fn lifted(&self, tracker: &Tracker, frame: &DepthFrame<'_>, out: &mut StepDetections) {
        lifted_from_view(self.viewer(), tracker, frame, out);
    }

    fn viewer(&self) -> &dyn SpotViewer {
        match self {
            Self::Lateral(d) => d.as_ref(),
            Self::Surface(d) => d.as_ref(),
        }
    }

    /// The lateral detector, if this is one (for pictures of its last frame).
    pub fn lateral(&self) -> Option<&LateralDetector> {
        match self {
            Self::Lateral(d) => Some(d),
            Self::Surface(_) => None,
        }
    }
}

/// Why [`Sensors::new`] refused its calibrations.
#[derive(Debug)]
#[non_exhaustive]
pub enum SensorsError {
    /// A sensor's place on the surface cannot be used for the merge.
    Geometry(FusionError),
    /// A lateral sensor's calibration is refused; displays as
    /// `sensor <n>: <error>`.
    Lateral {
        /// The sensor.
        sensor: u8,
        /// Why.
        error: CalibError,
    },
    /// A surface sensor's calibration or map is refused; displays as
    /// `sensor <n>: <error>`.
    Surface {
        /// The sensor.
        sensor: u8,
        /// Why.
        error: MapError,
    },
    /// No calibration was given.
    NoSensor,
    /// The merge's settings, or the sensors together, are refused (two
    /// with one number, say).
    Fusion(FusionError),
}

impl std::fmt::Display for SensorsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Geometry(e) | Self::Fusion(e) => write!(f, "{e}"),
            Self::Lateral { sensor, error } => write!(f, "sensor {sensor}: {error}"),
            Self::Surface { sensor, error } => write!(f, "sensor {sensor}: {error}"),
            Self::NoSensor => f.write_str("no sensor calibrated"),
        }
    }
}

impl std::error::Error for SensorsError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Geometry(e) | Self::Fusion(e) => Some(e),
            Self::Lateral { error, .. } => Some(error),
            Self::Surface { error, .. } => Some(error),
            Self::NoSensor => None,
        }
    }
}

/// The detectors, the merge and the tracker of one surface.
#[derive(Debug)]
pub struct Sensors<'a> {
    detectors: Vec<Detector<'a>>,
    numbers: Vec<u8>,
    fusion: Option<Fusion>,
    tracker: Tracker,
    /// The last step's detections before the merge (a sensor node sends
    /// them).
    found: StepDetections,
}

/// What one step did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepStats {
    /// The sensors' frame statistics, summed.
    pub frames: FrameStats,
    /// The merge's.
    pub fusion: FusionStats,
    /// Frames the detectors refused (source index, why); the step went on
    /// without them.
    pub refused: Vec<(usize, FrameError)>,
}

impl<'a> Sensors<'a> {
    /// Sensors from their calibrations (sensor number, calibration), in the
    /// order their sources are given; the tracker settings are the first's.
    pub fn new(
        calibrations: Vec<(u8, Calibration<'a>)>,
        fusion: FusionConfig,
    ) -> Result<Self, SensorsError> {
        let mut geometry = Vec::new();
        let mut detectors = Vec::new();
        let mut numbers = Vec::new();
        let mut tracker = None;
        for (sensor, calib) in calibrations {
            let (to_surface, homography, workspace) = match &calib {
                Calibration::Lateral(c) => (c.to_surface, c.homography, c.workspace.clone()),
                Calibration::Surface(c, _) => (c.to_surface, c.homography, c.workspace.clone()),
            };
            geometry.push(
                SensorGeometry::new_checked(
                    sensor,
                    to_surface.camera_position().xy(),
                    homography,
                    &workspace,
                )
                .map_err(SensorsError::Geometry)?,
            );
            detectors.push(match calib {
                Calibration::Lateral(c) => {
                    tracker.get_or_insert(c.tracker);
                    Detector::Lateral(Box::new(
                        LateralDetector::new(c, sensor)
                            .map_err(|error| SensorsError::Lateral { sensor, error })?,
                    ))
                }
                Calibration::Surface(c, map) => {
                    tracker.get_or_insert(c.tracker);
                    Detector::Surface(Box::new(
                        SurfaceDetector::new(c, map, sensor)
                            .map_err(|error| SensorsError::Surface { sensor, error })?,
                    ))
                }
            });
            numbers.push(sensor);
        }
        let tracker = tracker.ok_or(SensorsError::NoSensor)?;
        let fusion = match geometry.len() {
            0 | 1 => None,
            _ => Some(Fusion::new_checked(&geometry, fusion).map_err(SensorsError::Fusion)?),
        };
        Ok(Self {
            detectors,
            numbers,
            fusion,
            tracker: Tracker::new(tracker),
            found: StepDetections::new(),
        })
    }

    /// One sensor on its own.
    pub fn single(
        calibration: impl Into<Calibration<'a>>,
        sensor: u8,
    ) -> Result<Self, SensorsError> {
        Self::new(vec![(sensor, calibration.into())], FusionConfig::default())
    }

    /// Number of sensors.
    pub fn len(&self) -> usize {
        self.detectors.len()
    }

    /// Whether there are none (never, once made).
    pub fn is_empty(&self) -> bool {
        self.detectors.is_empty()
    }

    /// Detector `k` (in source order), for inspection of its last frame.
    pub fn detector(&self, k: usize) -> Option<&Detector<'a>> {
        self.detectors.get(k)
    }

    /// The number of the sensor of source `k`.
    pub fn sensor(&self, k: usize) -> Option<u8> {
        self.numbers.get(k).copied()
    }

    /// The merge, if there are several sensors.
    pub fn fusion(&self) -> Option<&Fusion> {
        self.fusion.as_ref()
    }

    /// The tracker.
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// One time step: the frames of the sensors that delivered one (by index
    /// in source order), stamped `info`. A frame of the wrong size is
    /// refused and skipped (its sensor contributes nothing this step); if
    /// every frame is refused, the tracker does not advance and the first
    /// refusal is the error.
    pub fn step(
        &mut self,
        frames: &[(usize, DepthFrame<'_>)],
        info: FrameInfo,
        events: &mut Events,
    ) -> Result<StepStats, (usize, FrameError)> {
        let mut stats = StepStats::default();
        let mut found = StepDetections::new();
        for (k, frame) in frames {
            let Some(detector) = self.detectors.get_mut(*k) else {
                continue;
            };
            let mut mine: heapless::Vec<Detection, MAX_BLOBS> = heapless::Vec::new();
            let mut frame_stats = FrameStats::default();
            if let Err(e) = detector.detect(frame, &mut mine, &mut frame_stats) {
                stats.refused.push((*k, e));
                continue;
            }
            add(&mut stats.frames, &frame_stats);
            for d in mine {
                let _ = found.push(d); // MAX_BLOBS per sensor, MAX_SENSORS sensors
            }
        }
        // A touch is lifted only where no sensor still sees it: judged
        // against every sensor's detections, not the lifting sensor's own.
        for (k, frame) in frames {
            if stats.refused.iter().any(|(r, _)| r == k) {
                continue;
            }
            if let Some(detector) = self.detectors.get(*k) {
                detector.lifted(&self.tracker, frame, &mut found);
            }
        }
        if stats.refused.len() == frames.len() {
            if let Some(&first) = stats.refused.first() {
                return Err(first);
            }
        }
        self.found.clone_from(&found);
        self.track(found, info, events, &mut stats);
        Ok(stats)
    }

    /// The last step's detections before the merge, lifted ones included:
    /// what a sensor node publishes.
    pub fn step_detections(&self) -> &[Detection] {
        &self.found
    }

    /// One time step from remote sensors' detections (by index in source
    /// order), as their nodes' [`Sensors::step_detections`] gave them. A
    /// lateral sensor's lifted detection is taken only where no detection
    /// of the step is near, as [`lifted_from_view`] judges it in one
    /// process.
    pub fn step_remote(
        &mut self,
        detections: &[(usize, &[Detection])],
        info: FrameInfo,
        events: &mut Events,
    ) -> StepStats {
        let mut stats = StepStats::default();
        let mut found = StepDetections::new();
        for (_, mine) in detections {
            for d in mine.iter().filter(|d| !d.lifted) {
                let _ = found.push(*d);
            }
        }
        for (k, mine) in detections {
            // A surface sensor's lifted tips are seen, not inferred.
            let near = match self.detectors.get(*k) {
                Some(Detector::Lateral(d)) => Some(d.seen_within_mm()),
                Some(Detector::Surface(_)) => None,
                None => continue,
            };
            for d in mine.iter().filter(|d| d.lifted) {
                let seen = near.is_some_and(|near| {
                    found.iter().any(|c| {
                        let (dx, dy) = (c.x_mm - d.x_mm, c.y_mm - d.y_mm);
                        dx * dx + dy * dy <= near * near
                    })
                });
                if !seen {
                    let _ = found.push(*d);
                }
            }
        }
        self.track(found, info, events, &mut stats);
        stats
    }

    /// The merge and the tracker, for one step's detections.
    fn track(
        &mut self,
        mut found: StepDetections,
        info: FrameInfo,
        events: &mut Events,
        stats: &mut StepStats,
    ) {
        let detections: &[Detection] = match &self.fusion {
            None => &found,
            Some(fusion) => {
                let mut merged = StepDetections::new();
                stats.fusion = fusion.fuse(&found, &mut merged);
                found = merged;
                &found
            }
        };
        let t = self
            .tracker
            .update(detections, info.index, info.t_us, events);
        stats.frames = stats.frames.with_tracking(&t);
    }

    /// Sensor `k` (source order) was lost: the touches it saw last are
    /// cancelled; with one sensor, all of them.
    pub fn sensor_lost(&mut self, k: usize, info: FrameInfo, events: &mut Events) -> u16 {
        let Some(sensor) = self.sensor(k) else {
            return self.tracker.touches_down() as u16;
        };
        let t = if self.detectors.len() == 1 {
            self.tracker.cancel_all(info.index, info.t_us, events)
        } else {
            self.tracker
                .cancel_sensor(sensor, info.index, info.t_us, events)
        };
        t.touches_down
    }

    /// Every source has ended: every touch still down is cancelled.
    pub fn all_lost(&mut self, info: FrameInfo, events: &mut Events) -> u16 {
        self.tracker
            .cancel_all(info.index, info.t_us, events)
            .touches_down
    }
}

fn add(sum: &mut FrameStats, s: &FrameStats) {
    sum.points_kept = sum.points_kept.saturating_add(s.points_kept);
    sum.points_dropped = sum.points_dropped.saturating_add(s.points_dropped);
    sum.blobs_found = sum.blobs_found.saturating_add(s.blobs_found);
    sum.blobs_dropped = sum.blobs_dropped.saturating_add(s.blobs_dropped);
    sum.contacts = sum.contacts.saturating_add(s.contacts);
    sum.near = sum.near.saturating_add(s.near);
    sum.events_dropped = sum.events_dropped.saturating_add(s.events_dropped);
}
/// A sensor's calibration as loaded from its file, owning what its
/// detector borrows (a surface sensor's filled map).
#[allow(clippy::large_enum_variant)] // one per sensor, made once
pub enum Loaded {
    /// A lateral sensor.
    Lateral(LateralCalibration),
    /// A surface sensor and its map.
    Surface(SurfaceCalibration, MapBuffers),
}

impl Loaded {
    /// The calibration its sensor is made from.
    pub fn calibration(&self) -> Calibration<'_> {
        match self {
            Self::Lateral(c) => Calibration::Lateral(c.clone()),
            Self::Surface(c, maps) => Calibration::Surface(c.clone(), maps.map()),
        }
    }
}

/// A calibration file that [`load_calibrations`] cannot use.
#[derive(Debug)]
#[non_exhaustive]
pub enum LoadError {
    /// The file cannot be read, or is refused as a whole.
    File(CalibFileError),
    /// A lateral sensor's entry is refused; displays as `<path>: <error>`.
    Sensor {
        /// The file.
        path: PathBuf,
        /// The sensor's error.
        error: SensorError,
    },
    /// A surface sensor's calibration or background is refused (the error
    /// names the file).
    Surface(SurfaceLoadError),
}

impl std::fmt::Display for LoadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::File(e) => write!(f, "{e}"),
            Self::Sensor { path, error } => write!(f, "{}: {error}", path.display()),
            Self::Surface(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for LoadError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::File(e) => Some(e),
            Self::Sensor { error, .. } => Some(error),
            Self::Surface(e) => Some(e),
        }
    }
}

/// Every sensor of every file, in order, with its id; the error names the
/// file and field.
pub fn load_calibrations(paths: &[PathBuf]) -> Result<Vec<(u8, Loaded)>, LoadError> {
    let mut loaded = Vec::new();
    for path in paths {
        let file = CalibrationFile::load(path).map_err(LoadError::File)?;
        for sensor in &file.sensor {
            loaded.push(match sensor.mode {
                Mode::Surface => {
                    let (core, maps) = calibrate_surface::load_surface(sensor, path)
                        .map_err(LoadError::Surface)?;
                    (sensor.id, Loaded::Surface(core, maps))
                }
                Mode::Lateral => (
                    sensor.id,
                    Loaded::Lateral(sensor.to_lateral_core().map_err(|error| {
                        LoadError::Sensor {
                            path: path.clone(),
                            error,
                        }
                    })?),
                ),
            });
        }
    }
    Ok(loaded)
}
