//! The surface method: band above the fitted surface → 3D CCL → hands →
//! fingers → fingertips → distance to the surface → contacts → tracker.
//!
//! [`SurfaceDetector`] produces the same [`Detection`]s as the lateral
//! detector, so both feed the same tracker, events and sinks.
//! [`SurfacePipeline`] is one surface sensor with its tracker.
//!
//! Per frame, only the sampled depths are compared with the precomputed
//! band ([`crate::surface`]); the exact distance to the B-spline is computed
//! for fingertips only.
//!
//! The parts, in the order a frame meets them:
//! - `calibration`: [`SurfaceCalibration`] and [`SurfaceThresholds`],
//!   checked once;
//! - `band_map`: [`fill_map`] fills the per-sample [`SurfaceMap`] once per
//!   calibration;
//! - `band_test`: per frame, the sampled depths inside their bands;
//! - `detector`: [`SurfaceDetector`], candidates to hands, fingers and
//!   [`Fingertip`]s to contacts;
//! - `span`: a sampled row's runs with candidates, between the passes;
//! - `tip`: a fingertip's lowest part, which its distance to the surface is
//!   measured from.
//!
//! [`TouchPipeline`] is defined beside the lateral pipeline
//! ([`crate::pipeline`]) and re-exported here.

use heapless::Vec;

use crate::config::{MAX_BLOBS, MAX_FINGERTIPS, MAX_POLYGON, MAX_SURFACE_POINTS, MAX_TRACKS};
use crate::event::TouchEvent;
use crate::frame::{DepthFrame, FrameError};
use crate::io::FrameInfo;
use crate::pipeline::{lifted_from_view, track_frame};
use crate::stats::FrameStats;
use crate::tracker::{Detection, Tracker};

mod band_map;
mod band_test;
mod calibration;
mod detector;
#[cfg(test)]
mod fixtures;
mod span;
mod tip;

pub use crate::pipeline::TouchPipeline;
pub use band_map::{fill_map, MapError, SurfaceMap};
pub use calibration::{SurfaceCalibration, SurfaceModel, SurfaceThresholds};
pub use detector::{Fingertip, SurfaceDetector};

/// One surface sensor and its tracker.
#[derive(Debug)]
pub struct SurfacePipeline<
    'a,
    const P: usize = MAX_SURFACE_POINTS,
    const B: usize = MAX_BLOBS,
    const T: usize = MAX_TRACKS,
    const Q: usize = MAX_POLYGON,
> {
    detector: SurfaceDetector<'a, P, B, Q>,
    tracker: Tracker<T>,
}

impl<'a, const P: usize, const B: usize, const T: usize, const Q: usize>
    SurfacePipeline<'a, P, B, T, Q>
{
    /// A pipeline for sensor `sensor` with a calibration and its filled map.
    pub fn new(
        calib: SurfaceCalibration<Q>,
        map: SurfaceMap<'a>,
        sensor: u8,
    ) -> Result<Self, MapError> {
        let tracker = Tracker::new(calib.tracker);
        Ok(Self {
            detector: SurfaceDetector::new(calib, map, sensor)?,
            tracker,
        })
    }

    /// The detection stages, for inspection of the last frame.
    pub fn detector(&self) -> &SurfaceDetector<'a, P, B, Q> {
        &self.detector
    }

    /// The tracker.
    pub fn tracker(&self) -> &Tracker<T> {
        &self.tracker
    }
}

impl<const P: usize, const B: usize, const T: usize, const Q: usize> TouchPipeline
    for SurfacePipeline<'_, P, B, T, Q>
{
    fn process<const E: usize>(
        &mut self,
        frame: &DepthFrame<'_>,
        info: FrameInfo,
        events: &mut Vec<TouchEvent, E>,
    ) -> Result<FrameStats, FrameError> {
        let mut stats = FrameStats::default();
        let mut contacts: Vec<Detection, MAX_FINGERTIPS> = Vec::new();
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

    fn source_lost<const E: usize>(
        &mut self,
        info: FrameInfo,
        events: &mut Vec<TouchEvent, E>,
    ) -> FrameStats {
        let t = self.tracker.cancel_all(info.index, info.t_us, events);
        FrameStats::default().with_tracking(&t)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::event::Phase;
    use crate::surface_pipeline::fixtures::*;

    /// A pipeline over the fixture's map and the frames it has run.
    struct Run<'a> {
        p: SurfacePipeline<'a, 1024, 8, 4, 4>,
        index: u32,
    }

    impl<'a> Run<'a> {
        fn new(m: &'a Mapped) -> Self {
            Self {
                p: SurfacePipeline::new(m.calib.clone(), m.map(), 0).unwrap(),
                index: 0,
            }
        }

        /// `frames` frames of `px`: their events.
        fn frames(&mut self, px: &[u16; N], frames: u32) -> Vec<TouchEvent, 64> {
            let f = DepthFrame::new_checked(px, W, H, usize::from(W), 1.0).unwrap();
            let mut all: Vec<TouchEvent, 64> = Vec::new();
            for _ in 0..frames {
                let info = FrameInfo {
                    index: self.index,
                    t_us: u64::from(self.index) * 33_333,
                };
                self.index += 1;
                let mut events: Vec<TouchEvent, 8> = Vec::new();
                self.p.process(&f, info, &mut events).unwrap();
                for e in &events {
                    all.push(*e).unwrap();
                }
            }
            all
        }

        fn phases(&mut self, px: &[u16; N], frames: u32) -> Vec<Phase, 64> {
            self.frames(px, frames).iter().map(|e| e.phase).collect()
        }
    }

    #[test]
    fn a_touch_ends_when_its_finger_lifts_and_a_hovering_finger_starts_none() {
        let m = Mapped::new();
        let mut run = Run::new(&m);
        let down = run.frames(&frame(15), 10);
        assert_eq!(down[0].phase, Phase::Start, "{down:?}");
        assert!(down.iter().skip(1).all(|e| e.phase == Phase::Move));
        // Lifted 25 mm: the touch ends on the next frame (one lost from
        // sight would coast); it does not follow the hovering finger.
        let lifted = run.frames(&frame(40), 30);
        let end = lifted.iter().position(|e| e.phase == Phase::End);
        assert_eq!(end, Some(1), "{lifted:?}");
        assert_eq!(lifted.iter().filter(|e| e.phase == Phase::End).count(), 1);
        assert!(lifted.iter().all(|e| e.height_mm < 7.0), "{lifted:?}");
        // Hovering at the leave margin, after no touch: nothing starts.
        assert_eq!(run.frames(&frame(21), 30), []);
    }

    /// A touch whose place shows the surface again (the hand moved away
    /// faster than it was seen lifting) ends on the next frame; one whose
    /// place and hand read nothing (dropout) coasts.
    #[test]
    fn a_touch_whose_place_shows_the_surface_ends_and_one_lost_to_dropout_coasts() {
        let m = Mapped::new();
        let mut run = Run::new(&m);
        let down = frame(15);
        assert_eq!(run.phases(&down, 10)[0], Phase::Start);
        let mut dropout = down;
        for (i, d) in dropout.iter_mut().enumerate() {
            let (x, y) = (i % usize::from(W), i / usize::from(W));
            if (8..48).contains(&y) && (12..52).contains(&x) {
                *d = 0;
            }
        }
        assert_eq!(run.phases(&dropout, 3)[..], [Phase::Move; 3]);
        assert_eq!(run.phases(&down, 1)[..], [Phase::Move]);
        assert_eq!(run.phases(&[1000; N], 3)[..], [Phase::Move, Phase::End]);
    }
}
