//! The lateral pipeline: zone → 3D CCL → blobs → contacts → tracker → events.
//!
//! [`LateralDetector`] is one sensor's part (frame to contacts); several
//! sensors can share one [`Tracker`]. [`Pipeline`] is the common case of one
//! sensor and one tracker.

use heapless::Vec;
use nalgebra::Vector2;

use crate::blob::{self, Blob, Verdict};
use crate::calib::{CalibError, LateralCalibration};
use crate::ccl::{self, Labels};
use crate::config::{MAX_BLOBS, MAX_POINTS, MAX_POLYGON, MAX_TRACKS};
use crate::event::TouchEvent;
use crate::frame::{DepthFrame, FrameError};
use crate::io::FrameInfo;
use crate::stats::FrameStats;
use crate::tracker::{Detection, Tracker};
use crate::zone::{self, SurfaceGeometry, Zone, ZonePoint};

/// One lateral sensor: frames in, contacts out.
#[derive(Debug, Clone)]
pub struct LateralDetector<
    const P: usize = MAX_POINTS,
    const B: usize = MAX_BLOBS,
    const Q: usize = MAX_POLYGON,
> {
    calib: LateralCalibration<Q>,
    zone: Zone,
    camera_xy: Vector2<f32>,
    row_height: f32,
    points: Vec<ZonePoint, P>,
    labels: Labels<P>,
    blobs: Vec<Blob, B>,
}

impl<const P: usize, const B: usize, const Q: usize> LateralDetector<P, B, Q> {
    /// A detector for a checked calibration.
    pub fn new(calib: LateralCalibration<Q>) -> Result<Self, CalibError> {
        let (calib, zone) = calib.new_checked()?;
        let camera_xy = calib.to_surface.camera_position().xy();
        // Height above P gained per image row up, per mm of depth.
        let row_height = libm::fabsf(calib.to_surface.rotation.m32) / calib.intrinsics.fy;
        Ok(Self {
            calib,
            zone,
            camera_xy,
            row_height,
            points: Vec::new(),
            labels: Labels::new(),
            blobs: Vec::new(),
        })
    }

    /// The calibration in use.
    pub fn calibration(&self) -> &LateralCalibration<Q> {
        &self.calib
    }

    /// The zone in use.
    pub fn zone(&self) -> &Zone {
        &self.zone
    }

    /// The last frame's zone points.
    pub fn points(&self) -> &[ZonePoint] {
        &self.points
    }

    /// The last frame's component labels, one per point.
    pub fn labels(&self) -> &[u16] {
        self.labels.as_slice()
    }

    /// The last frame's blobs with their verdicts.
    pub fn blobs(&self) -> &[Blob] {
        &self.blobs
    }

    /// Finds this frame's contacts and appends them to `contacts`.
    pub fn detect<const D: usize>(
        &mut self,
        frame: &DepthFrame<'_>,
        contacts: &mut Vec<Detection, D>,
        stats: &mut FrameStats,
    ) -> Result<(), FrameError> {
        if frame.width() != self.calib.intrinsics.width
            || frame.height() != self.calib.intrinsics.height
        {
            return Err(FrameError::WrongSize);
        }
        let geometry = SurfaceGeometry {
            intrinsics: &self.calib.intrinsics,
            to_surface: &self.calib.to_surface,
            workspace: &self.calib.workspace,
        };
        zone::extract(frame, &self.zone, &geometry, &mut self.points, stats);
        ccl::label(&self.points, self.calib.merge_distance_mm, &mut self.labels);
        let dropped = blob::analyse(
            &self.points,
            &self.labels,
            self.camera_xy,
            self.row_height,
            &self.calib.blobs,
            &mut self.blobs,
        );
        stats.blobs_found = stats.blobs_found.saturating_add(self.labels.count());
        stats.blobs_dropped = stats.blobs_dropped.saturating_add(dropped);
        for b in &self.blobs {
            let counter = match b.verdict {
                Verdict::Contact => {
                    let Some(uv) = self.calib.homography.apply(&b.contact) else {
                        continue;
                    };
                    let detection = Detection {
                        u: uv.x,
                        v: uv.y,
                        x_mm: b.contact.x,
                        y_mm: b.contact.y,
                        height_mm: b.bottom_mm.max(0.0),
                    };
                    if contacts.push(detection).is_err() {
                        stats.blobs_dropped = stats.blobs_dropped.saturating_add(1);
                    } else {
                        stats.contacts = stats.contacts.saturating_add(1);
                    }
                    continue;
                }
                Verdict::Narrow => &mut stats.rejected_narrow,
                Verdict::Wide => &mut stats.rejected_wide,
                Verdict::Small => &mut stats.rejected_small,
                Verdict::Hovering => &mut stats.rejected_hovering,
            };
            *counter = counter.saturating_add(1);
        }
        Ok(())
    }
}

/// One sensor and its tracker: frames in, touch events out.
#[derive(Debug, Clone)]
pub struct Pipeline<
    const P: usize = MAX_POINTS,
    const B: usize = MAX_BLOBS,
    const T: usize = MAX_TRACKS,
    const Q: usize = MAX_POLYGON,
> {
    detector: LateralDetector<P, B, Q>,
    tracker: Tracker<T>,
    sensor: u8,
}

impl<const P: usize, const B: usize, const T: usize, const Q: usize> Pipeline<P, B, T, Q> {
    /// A pipeline for sensor number `sensor` with a checked calibration.
    pub fn new(calib: LateralCalibration<Q>, sensor: u8) -> Result<Self, CalibError> {
        let tracker = Tracker::new(calib.tracker);
        Ok(Self {
            detector: LateralDetector::new(calib)?,
            tracker,
            sensor,
        })
    }

    /// The detection stages, for inspection of the last frame.
    pub fn detector(&self) -> &LateralDetector<P, B, Q> {
        &self.detector
    }

    /// The tracker.
    pub fn tracker(&self) -> &Tracker<T> {
        &self.tracker
    }

    /// Runs one frame. A frame of the wrong size is refused (and should be
    /// counted as dropped by the caller); the tracker does not advance.
    pub fn process<const E: usize>(
        &mut self,
        frame: &DepthFrame<'_>,
        info: FrameInfo,
        events: &mut Vec<TouchEvent, E>,
    ) -> Result<FrameStats, FrameError> {
        let mut stats = FrameStats::default();
        let mut contacts: Vec<Detection, B> = Vec::new();
        self.detector.detect(frame, &mut contacts, &mut stats)?;
        let t = self
            .tracker
            .update(&contacts, info.index, info.t_us, self.sensor, events);
        stats.tracks = t.tracks;
        stats.touches_down = t.touches_down;
        stats.tracks_refused = t.tracks_refused;
        stats.events_dropped = t.events_dropped;
        Ok(stats)
    }

    /// The source was lost: every touch that is down is cancelled.
    pub fn source_lost<const E: usize>(
        &mut self,
        info: FrameInfo,
        events: &mut Vec<TouchEvent, E>,
    ) -> FrameStats {
        let t = self
            .tracker
            .cancel_all(info.index, info.t_us, self.sensor, events);
        FrameStats {
            tracks: t.tracks,
            touches_down: t.touches_down,
            events_dropped: t.events_dropped,
            ..FrameStats::default()
        }
    }
}
