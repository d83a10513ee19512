//! The lateral pipeline: zone → 3D CCL → blobs → contacts → tracker → events.
//!
//! [`LateralDetector`] is one sensor's part (frame to contacts); several
//! sensors can share one [`Tracker`]. [`Pipeline`] is the common case of one
//! sensor and one tracker.

use heapless::Vec;
use nalgebra::{Vector2, Vector3};

use crate::blob::{self, Blob, Verdict};
use crate::calib::{CalibError, LateralCalibration};
use crate::ccl::{self, Labels};
use crate::config::{MAX_BLOBS, MAX_POINTS, MAX_POLYGON, MAX_TRACKS};
use crate::event::TouchEvent;
use crate::frame::{DepthFrame, FrameError};
use crate::geometry::Region;
use crate::io::FrameInfo;
use crate::stats::FrameStats;
use crate::tracker::{Detection, Tracker};
use crate::tuning::{
    LIFT_FINGER_DEPTH_MM, LIFT_LOOK_UP_STEP_MM, LIFT_LOOK_UP_TO_MM, LIFT_MIN_BEHIND,
    LIFT_PATH_STEPS, LIFT_PATH_STEP_MM, LIFT_PROBE_HEIGHTS_MM, LIFT_PROBE_RADIUS_PX,
};
use crate::zone::{self, SurfaceGeometry, Zone, ZonePoint};

/// One lateral sensor: frames in, contacts out.
#[derive(Debug, Clone)]
pub struct LateralDetector<
    const P: usize = MAX_POINTS,
    const B: usize = MAX_BLOBS,
    const Q: usize = MAX_POLYGON,
> {
    calib: LateralCalibration<Q>,
    sensor: u8,
    zone: Zone,
    workspace: Region<Q>,
    camera_xy: Vector2<f32>,
    row_height: f32,
    points: Vec<ZonePoint, P>,
    labels: Labels<P>,
    blobs: Vec<Blob, B>,
}

impl<const P: usize, const B: usize, const Q: usize> LateralDetector<P, B, Q> {
    /// A detector for sensor number `sensor` with a checked calibration.
    pub fn new(calib: LateralCalibration<Q>, sensor: u8) -> Result<Self, CalibError> {
        let (calib, zone) = calib
            .new_checked()
            .inspect_err(|e| warn!("calibration refused: {:?}", e))?;
        let camera_xy = calib.to_surface.camera_position().xy();
        // Height above P gained per image row up, per mm of depth.
        let row_height = libm::fabsf(calib.to_surface.rotation.m32) / calib.intrinsics.fy;
        let workspace = Region::new(calib.workspace.clone());
        Ok(Self {
            calib,
            sensor,
            zone,
            workspace,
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

    /// The sensor number its detections carry.
    pub fn sensor(&self) -> u8 {
        self.sensor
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
            warn!(
                "frame refused: {}x{}, calibrated for {}x{}",
                frame.width(),
                frame.height(),
                self.calib.intrinsics.width,
                self.calib.intrinsics.height
            );
            return Err(FrameError::WrongSize);
        }
        let geometry = SurfaceGeometry {
            intrinsics: &self.calib.intrinsics,
            to_surface: &self.calib.to_surface,
            workspace: &self.workspace,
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
                Verdict::Contact | Verdict::Near | Verdict::Hovering
                    if self
                        .calib
                        .masked
                        .iter()
                        .any(|m| m.contains(b.contact.x, b.contact.y)) =>
                {
                    &mut stats.masked
                }
                Verdict::Contact | Verdict::Near | Verdict::Hovering => {
                    let Some(uv) = self.calib.homography.apply(&b.contact) else {
                        continue;
                    };
                    let detection = Detection {
                        u: uv.x,
                        v: uv.y,
                        x_mm: b.contact.x,
                        y_mm: b.contact.y,
                        height_mm: b.bottom_mm.max(0.0),
                        touching: b.verdict == Verdict::Contact,
                        // Above the release height: it ends the touch it
                        // rose from, as the surface method's do.
                        lifted: b.verdict == Verdict::Hovering,
                        sensor: self.sensor,
                    };
                    if contacts.push(detection).is_err() {
                        stats.blobs_dropped = stats.blobs_dropped.saturating_add(1);
                        continue;
                    }
                    match b.verdict {
                        Verdict::Contact => &mut stats.contacts,
                        Verdict::Near => &mut stats.near,
                        _ => &mut stats.rejected_hovering,
                    }
                }
                Verdict::Narrow => &mut stats.rejected_narrow,
                Verdict::Wide => &mut stats.rejected_wide,
                Verdict::Small => &mut stats.rejected_small,
            };
            *counter = counter.saturating_add(1);
        }
        Ok(())
    }

    /// What the camera sees where a touch was, at (x, y) on P (mm): a
    /// finger that left the zone upwards, or quicker than the zone could
    /// follow, leaves the background in view there; one hidden behind
    /// another finger, or lost to dropout, does not. Where the fingertip's
    /// place reads nothing at all, the probe looks on up the same spot
    /// until it meets something: the background past the place (the
    /// finger left), the finger or hand above it, or something in front;
    /// reading nothing up to [`LIFT_LOOK_UP_TO_MM`] coasts. (Taking no
    /// reading at all for a lift, tried, split touches where the surface
    /// returns nothing at grazing angles.)
    pub fn view_at(&self, frame: &DepthFrame<'_>, x_mm: f32, y_mm: f32) -> SpotView {
        let mut spot = Probe::default();
        for &h in &LIFT_PROBE_HEIGHTS_MM {
            spot.add(self.probe(frame, x_mm, y_mm, h));
        }
        let mut h = LIFT_PROBE_HEIGHTS_MM.iter().copied().fold(0.0, f32::max);
        loop {
            if spot.nearer > 0 {
                return SpotView::Hidden;
            }
            if spot.at > 0 {
                return SpotView::Unclear;
            }
            if spot.behind >= LIFT_MIN_BEHIND {
                return SpotView::Background;
            }
            h += LIFT_LOOK_UP_STEP_MM;
            if h > LIFT_LOOK_UP_TO_MM {
                return SpotView::Unclear;
            }
            spot.add(self.probe(frame, x_mm, y_mm, h));
        }
    }

    /// The readings within [`LIFT_PROBE_RADIUS_PX`] of the image of (x, y,
    /// h), sorted by depth against the probe's: more than
    /// [`LIFT_FINGER_DEPTH_MM`] behind it, within it, or more than it nearer.
    fn probe(&self, frame: &DepthFrame<'_>, x_mm: f32, y_mm: f32, h: f32) -> Probe {
        let t = &self.calib.to_surface;
        let mut p = Probe::default();
        let camera = t.rotation.transpose() * (Vector3::new(x_mm, y_mm, h) - t.translation);
        let Some((u, v)) = self.calib.intrinsics.project(&camera) else {
            return p;
        };
        if !(u.is_finite() && v.is_finite()) {
            return p;
        }
        // Saturating: a place far out of view projects to any size.
        let (u, v) = (libm::roundf(u) as i32, libm::roundf(v) as i32);
        for dv in -LIFT_PROBE_RADIUS_PX..=LIFT_PROBE_RADIUS_PX {
            for du in -LIFT_PROBE_RADIUS_PX..=LIFT_PROBE_RADIUS_PX {
                let (Ok(x), Ok(y)) = (
                    u16::try_from(u.saturating_add(du)),
                    u16::try_from(v.saturating_add(dv)),
                ) else {
                    continue;
                };
                let Some(z) = frame.depth_mm(x, y) else {
                    continue;
                };
                let counter = if z > camera.z + LIFT_FINGER_DEPTH_MM {
                    &mut p.behind
                } else if z < camera.z - LIFT_FINGER_DEPTH_MM {
                    &mut p.nearer
                } else {
                    &mut p.at
                };
                *counter = counter.saturating_add(1);
            }
        }
        p
    }
}

/// Readings about a probed spot ([`LateralDetector::view_at`]).
#[derive(Debug, Clone, Copy, Default)]
struct Probe {
    behind: u16,
    at: u16,
    nearer: u16,
}

impl Probe {
    fn add(&mut self, other: Probe) {
        self.behind = self.behind.saturating_add(other.behind);
        self.at = self.at.saturating_add(other.at);
        self.nearer = self.nearer.saturating_add(other.nearer);
    }
}

/// What [`LateralDetector::view_at`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpotView {
    /// The background: nothing is there any more.
    Background,
    /// Something nearer the camera is in front.
    Hidden,
    /// Readings missing, or something at the spot the zone did not see.
    Unclear,
}

/// A detector that can tell what its camera sees where a touch was: a
/// touch no detection is near either left (its place is clear) or is
/// hidden or lost to dropout (it coasts).
pub trait SpotViewer {
    /// The sensor's number.
    fn sensor(&self) -> u8;
    /// How near a detection must be to a touch's place to be its finger
    /// seen, mm.
    fn seen_within_mm(&self) -> f32;
    /// What the camera sees at (x, y), surface frame, mm.
    fn view_at(&self, frame: &DepthFrame<'_>, x_mm: f32, y_mm: f32) -> SpotView;
}

impl<const P: usize, const B: usize, const Q: usize> SpotViewer for LateralDetector<P, B, Q> {
    fn sensor(&self) -> u8 {
        self.sensor
    }

    fn seen_within_mm(&self) -> f32 {
        self.calib.merge_distance_mm * 2.0
    }

    fn view_at(&self, frame: &DepthFrame<'_>, x_mm: f32, y_mm: f32) -> SpotView {
        LateralDetector::view_at(self, frame, x_mm, y_mm)
    }
}

/// Appends lifted detections for the touches that are down but that no
/// detection of this time step (`contacts`: with several sensors, every
/// sensor's) is near, where this sensor sees their place clear
/// ([`SpotView::Background`]): the finger left (a finger hidden or lost
/// to dropout coasts instead). A moving touch's place is the way from its
/// last detection to where its pace takes it by this frame, every
/// [`LIFT_PATH_STEP_MM`] of it clear: a finger missed for a frame while it
/// swipes is still on that way, and its touch coasts. A touch one sensor
/// still sees is not lifted by another that sees past it.
pub fn lifted_from_view<V: SpotViewer + ?Sized, const T: usize, const D: usize>(
    detector: &V,
    tracker: &Tracker<T>,
    frame: &DepthFrame<'_>,
    contacts: &mut Vec<Detection, D>,
) {
    let near = detector.seen_within_mm();
    let mut lifted: Vec<Detection, T> = Vec::new();
    for (d, moving) in tracker.down() {
        let from = Vector2::new(d.x_mm, d.y_mm);
        let moving = if moving.x.is_finite() && moving.y.is_finite() {
            moving
        } else {
            Vector2::zeros()
        };
        let seen = contacts
            .iter()
            .any(|c| distance_to_way(Vector2::new(c.x_mm, c.y_mm), from, moving) <= near);
        if seen {
            // Seen on its way: the tracker pairs it; no probe needed.
            continue;
        }
        let length = moving.norm();
        let steps = if length.is_finite() {
            libm::ceilf(length / LIFT_PATH_STEP_MM).clamp(0.0, f32::from(LIFT_PATH_STEPS)) as u8
        } else {
            LIFT_PATH_STEPS
        };
        let clear = (0..=steps).all(|k| {
            let at = from + moving * (f32::from(k) / f32::from(steps.max(1)));
            detector.view_at(frame, at.x, at.y) == SpotView::Background
        });
        if clear {
            let _ = lifted.push(Detection {
                touching: false,
                lifted: true,
                sensor: detector.sensor(),
                ..*d
            });
        }
    }
    for d in lifted {
        // Full: the touch coasts as before, nothing is lost.
        let _ = contacts.push(d);
    }
}

/// Distance from `p` to the way from `from` along `moving`, mm.
fn distance_to_way(p: Vector2<f32>, from: Vector2<f32>, moving: Vector2<f32>) -> f32 {
    let length2 = moving.norm_squared();
    let t = if length2 > 0.0 {
        ((p - from).dot(&moving) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (from + moving * t)).norm()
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
}

impl<const P: usize, const B: usize, const T: usize, const Q: usize> Pipeline<P, B, T, Q> {
    /// A pipeline for sensor number `sensor` with a checked calibration.
    pub fn new(calib: LateralCalibration<Q>, sensor: u8) -> Result<Self, CalibError> {
        let tracker = Tracker::new(calib.tracker);
        Ok(Self {
            detector: LateralDetector::new(calib, sensor)?,
            tracker,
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
        lifted_from_view(&self.detector, &self.tracker, frame, &mut contacts);
        Ok(track_frame(
            &mut self.tracker,
            &contacts,
            info,
            stats,
            events,
        ))
    }

    /// The source was lost: every touch that is down is cancelled.
    pub fn source_lost<const E: usize>(
        &mut self,
        info: FrameInfo,
        events: &mut Vec<TouchEvent, E>,
    ) -> FrameStats {
        let t = self.tracker.cancel_all(info.index, info.t_us, events);
        FrameStats::default().with_tracking(&t)
    }
}

/// One frame's contacts through the tracker: its events appended to
/// `events`, its counts added to the detector's `stats`, and what was
/// dropped logged. Both methods' pipelines end a frame with it.
pub(crate) fn track_frame<const T: usize, const E: usize>(
    tracker: &mut Tracker<T>,
    contacts: &[Detection],
    info: FrameInfo,
    stats: FrameStats,
    events: &mut Vec<TouchEvent, E>,
) -> FrameStats {
    let t = tracker.update(contacts, info.index, info.t_us, events);
    let stats = stats.with_tracking(&t);
    trace!(
        "frame {}: {} points, {} blobs, {} contacts, {} near, {} tracks, {} down",
        info.index,
        stats.points_kept,
        stats.blobs_found,
        stats.contacts,
        stats.near,
        stats.tracks,
        stats.touches_down
    );
    if stats.points_dropped > 0
        || stats.blobs_dropped > 0
        || stats.tracks_refused > 0
        || stats.events_dropped > 0
    {
        debug!("frame {}: dropped something: {:?}", info.index, stats);
    }
    stats
}

/// A detector and a tracker: frames in, touch events out.
pub trait TouchPipeline {
    /// Runs one frame; a frame of the wrong size is refused.
    fn process<const E: usize>(
        &mut self,
        frame: &DepthFrame<'_>,
        info: FrameInfo,
        events: &mut Vec<TouchEvent, E>,
    ) -> Result<FrameStats, FrameError>;

    /// The source was lost: every touch that is down is cancelled.
    fn source_lost<const E: usize>(
        &mut self,
        info: FrameInfo,
        events: &mut Vec<TouchEvent, E>,
    ) -> FrameStats;
}

impl<const P: usize, const B: usize, const T: usize, const Q: usize> TouchPipeline
    for Pipeline<P, B, T, Q>
{
    fn process<const E: usize>(
        &mut self,
        frame: &DepthFrame<'_>,
        info: FrameInfo,
        events: &mut Vec<TouchEvent, E>,
    ) -> Result<FrameStats, FrameError> {
        Pipeline::process(self, frame, info, events)
    }

    fn source_lost<const E: usize>(
        &mut self,
        info: FrameInfo,
        events: &mut Vec<TouchEvent, E>,
    ) -> FrameStats {
        Pipeline::source_lost(self, info, events)
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::blob::BlobThresholds;
    use crate::camera::Intrinsics;
    use crate::event::Phase;
    use crate::geometry::{Homography, Polygon, RigidTransform};
    use crate::tracker::TrackerConfig;
    use crate::zone::ZoneSpec;
    use nalgebra::{Matrix3, Vector3};

    const W: u16 = 64;
    const H: u16 = 48;
    /// Pixels of a `W` × `H` frame (6 KiB of `u16`s: fine on the stack).
    const PIXELS: usize = W as usize * H as usize;

    /// A level camera 2.5 mm above the surface line seen on row 25 at 1 m.
    fn calibration() -> LateralCalibration {
        let level = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0);
        let square = [
            Vector2::new(-500.0, 0.0),
            Vector2::new(500.0, 0.0),
            Vector2::new(500.0, 3000.0),
            Vector2::new(-500.0, 3000.0),
        ];
        LateralCalibration {
            intrinsics: Intrinsics::pinhole(W, H, 600.0, 600.0, 31.5, 23.5),
            zone: ZoneSpec {
                line: [(0.0, 25.0), (63.0, 25.0)],
                rows: 6,
                min_depth_mm: 500.0,
                max_depth_mm: 2000.0,
                band_low_mm: -10.0,
                band_high_mm: 25.0,
            },
            to_surface: RigidTransform::new_checked(level, Vector3::new(0.0, 0.0, 2.5)).unwrap(),
            homography: Homography::new_checked(Matrix3::identity()).unwrap(),
            workspace: Polygon::new_checked(&square).unwrap(),
            merge_distance_mm: 15.0,
            blobs: BlobThresholds::default(),
            tracker: TrackerConfig::default(),
            masked: Vec::new(),
        }
    }

    /// A frame with a block of `depth` at columns `cols`, on rows 20..=25.
    fn frame_with(blocks: &[(core::ops::Range<u16>, u16)]) -> [u16; PIXELS] {
        let mut px = [0u16; PIXELS];
        for (cols, depth) in blocks {
            for row in 20..=25u16 {
                for col in cols.clone() {
                    px[usize::from(row) * usize::from(W) + usize::from(col)] = *depth;
                }
            }
        }
        px
    }

    fn run(p: &mut Pipeline, px: &[u16], index: u32) -> (FrameStats, Vec<TouchEvent, 16>) {
        let frame = DepthFrame::new_checked(px, W, H, usize::from(W), 1.0).unwrap();
        let mut events: Vec<TouchEvent, 16> = Vec::new();
        let stats = p
            .process(
                &frame,
                FrameInfo {
                    index,
                    t_us: u64::from(index) * 33_333,
                },
                &mut events,
            )
            .unwrap();
        (stats, events)
    }

    #[test]
    fn a_touching_fingertip_starts_after_the_dwell_and_ends_when_it_is_gone() {
        let mut p: Pipeline = Pipeline::new(calibration(), 0).unwrap();
        let finger = frame_with(&[(28..36, 1000)]);
        let empty = frame_with(&[]);
        let mut phases: Vec<Phase, 16> = Vec::new();
        let dwell = u32::from(crate::config::DWELL_FRAMES);
        for i in 0..dwell {
            let (stats, events) = run(&mut p, &finger, i);
            assert_eq!(stats.contacts, 1, "frame {i}: {stats:?}");
            phases.extend(events.iter().map(|e| e.phase));
        }
        assert_eq!(phases, [Phase::Start]);
        let (_, events) = run(&mut p, &finger, dwell);
        let e = events[0];
        assert_eq!(e.phase, Phase::Move);
        // Identity H: display coordinates are surface mm; the finger is centred on x = 0, 1 m out.
        assert!(e.u.abs() < 3.0 && (e.v - 1000.0).abs() < 3.0, "{e:?}");
        let mut ends = 0;
        for i in dwell + 1..dwell + 8 {
            let (_, events) = run(&mut p, &empty, i);
            ends += events.iter().filter(|e| e.phase == Phase::End).count();
        }
        assert_eq!(ends, 1);
    }

    /// A thing that lay in the zone at calibration is masked there: it is
    /// counted, never a touch; a finger beside it still is.
    #[test]
    fn a_masked_place_is_no_touch() {
        let mut calib = calibration();
        calib
            .masked
            .push(crate::calib::MaskedPlace {
                x_mm: 0.0,
                y_mm: 1000.0,
                radius_mm: 20.0,
            })
            .unwrap();
        let mut p: Pipeline = Pipeline::new(calib, 0).unwrap();
        let (stats, _) = run(&mut p, &frame_with(&[(28..36, 1000)]), 0);
        assert_eq!((stats.masked, stats.contacts), (1, 0), "{stats:?}");
        let (stats, _) = run(&mut p, &frame_with(&[(28..36, 1000), (50..58, 1000)]), 1);
        assert_eq!((stats.masked, stats.contacts), (1, 1), "{stats:?}");
        let mut bad = calibration();
        bad.masked
            .push(crate::calib::MaskedPlace {
                x_mm: f32::NAN,
                y_mm: 0.0,
                radius_mm: 20.0,
            })
            .unwrap();
        assert_eq!(
            Pipeline::<MAX_POINTS>::new(bad, 0).err(),
            Some(CalibError::Field("masked"))
        );
    }

    #[test]
    fn paper_fig4_two_fingers_adjacent_in_the_image_far_apart_in_depth() {
        let mut p: Pipeline = Pipeline::new(calibration(), 0).unwrap();
        let (stats, _) = run(&mut p, &frame_with(&[(20..30, 1000), (30..38, 1300)]), 0);
        assert_eq!(stats.blobs_found, 2);
        assert_eq!(stats.contacts, 2);
    }

    #[test]
    fn hovering_wide_and_narrow_blobs_are_rejected_and_counted() {
        let mut p: Pipeline = Pipeline::new(calibration(), 0).unwrap();
        let (stats, _) = run(&mut p, &frame_with(&[(2..60, 1000)]), 0);
        assert_eq!((stats.rejected_wide, stats.contacts), (1, 0));
        let (stats, _) = run(&mut p, &frame_with(&[(30..32, 1000)]), 1);
        assert_eq!((stats.rejected_narrow, stats.contacts), (1, 0));
        // Hovering: the same finger, but its lowest rows missing (about 5 mm up).
        let mut px = frame_with(&[(28..36, 1000)]);
        for row in 22..=25usize {
            for col in 28..36usize {
                px[row * usize::from(W) + col] = 0;
            }
        }
        let (stats, _) = run(&mut p, &px, 2);
        assert_eq!((stats.rejected_hovering, stats.contacts), (1, 0));
    }

    #[test]
    fn a_frame_of_the_wrong_size_is_refused_and_losing_the_source_cancels() {
        let mut p: Pipeline = Pipeline::new(calibration(), 0).unwrap();
        let small = [0u16; 16];
        let frame = DepthFrame::new_checked(&small, 4, 4, 4, 1.0).unwrap();
        let mut events: Vec<TouchEvent, 16> = Vec::new();
        assert_eq!(
            p.process(&frame, FrameInfo { index: 0, t_us: 0 }, &mut events)
                .err(),
            Some(FrameError::WrongSize)
        );
        let finger = frame_with(&[(28..36, 1000)]);
        for i in 0..5 {
            run(&mut p, &finger, i);
        }
        let stats = p.source_lost(
            FrameInfo {
                index: 5,
                t_us: 200_000,
            },
            &mut events,
        );
        assert_eq!(
            events.iter().filter(|e| e.phase == Phase::Cancel).count(),
            1
        );
        assert_eq!(stats.touches_down, 0);
    }

    /// A scene whose surface returns nothing at its grazing angle: past a
    /// lifted finger only the background above the camera's height shows.
    /// The touch ends on the second frame (the tracker's one frame to come
    /// back); a frame that reads nothing at all, or the finger hovering
    /// just above its place, coasts; a finger missed for a frame while it
    /// moves on is still on its way and coasts too.
    #[test]
    fn a_lift_in_a_scene_that_reads_nothing_at_the_surface_ends_the_touch() {
        let dwell = u32::from(crate::config::DWELL_FRAMES);
        let touch = |p: &mut Pipeline| {
            for i in 0..=dwell {
                run(p, &frame_with(&[(28..36, 1000)]), i);
            }
        };
        let ends = |p: &mut Pipeline, frames: &[[u16; PIXELS]]| -> Vec<u32, 8> {
            let mut at = Vec::new();
            for (k, px) in frames.iter().enumerate() {
                let index = dwell + 1 + k as u32;
                let (_, events) = run(p, px, index);
                if events.iter().any(|e| e.phase == Phase::End) {
                    at.push(k as u32).unwrap();
                }
            }
            at
        };
        // Rows 0..=17 (about 12 mm and up at 1 m) show a wall at 3 m.
        let mut lifted = [0u16; PIXELS];
        lifted[..18 * usize::from(W)].fill(3000);
        let nothing = [0u16; PIXELS];
        let mut hovering = lifted;
        for row in 10..=17usize {
            lifted[row * usize::from(W)..][28..36].fill(3000);
            hovering[row * usize::from(W)..][28..36].fill(1000);
        }
        let mut p: Pipeline = Pipeline::new(calibration(), 0).unwrap();
        touch(&mut p);
        assert_eq!(ends(&mut p, &[lifted, lifted]), [1]);
        assert_eq!(
            dwell, 3,
            "the moving finger below starts on its third frame"
        );
        let mut p: Pipeline = Pipeline::new(calibration(), 0).unwrap();
        touch(&mut p);
        assert_eq!(ends(&mut p, &[nothing, nothing, hovering, hovering]), []);
        // Moving right 15 mm a frame (9 columns at 1 m), missed by the zone
        // for two frames (there above it): its last place is clear by then,
        // its way is not.
        let mut p: Pipeline = Pipeline::new(calibration(), 0).unwrap();
        let mut moving = [[0u16; PIXELS]; 6];
        for (k, px) in moving.iter_mut().enumerate() {
            let c = 8 + 9 * k;
            if k == 3 || k == 4 {
                *px = lifted;
                for row in 10..=17usize {
                    px[row * usize::from(W)..][c..c + 8].fill(1000);
                }
            } else {
                *px = frame_with(&[(c as u16..c as u16 + 8, 1000)]);
            }
        }
        for (i, px) in moving[..3].iter().enumerate() {
            run(&mut p, px, i as u32);
        }
        assert_eq!(ends(&mut p, &moving[3..]), []);
    }

    #[test]
    fn pipeline_state_size() {
        let bytes = core::mem::size_of::<Pipeline>();
        assert!(
            bytes < 96 * 1024,
            "default pipeline state grew to {bytes} bytes"
        );
        // README "Memory" quotes this size; fail, as the board budgets do, on
        // 10 % growth past the quoted figure, so that the README stays true.
        const README_BYTES: usize = 62_160;
        assert!(
            bytes <= README_BYTES + README_BYTES / 10,
            "size_of::<Pipeline>() = {bytes} bytes, over 10 % past the {README_BYTES} in README"
        );
    }
}
