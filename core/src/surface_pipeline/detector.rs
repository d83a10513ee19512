//! The surface detector: candidates in the band (`band_test`) → hands →
//! fingers → fingertips, each measured by its lowest part (`tip`) →
//! contacts.

use heapless::Vec;
use nalgebra::{Vector2, Vector3};

use crate::calib::CalibError;
use crate::ccl::{self, Labels};
use crate::config::{
    MAX_BLOBS, MAX_FINGERTIPS, MAX_FIRST_PASS_ROWS, MAX_POLYGON, MAX_SURFACE_POINTS, MAX_TIP_POINTS,
};
use crate::frame::{DepthFrame, FrameError};
use crate::pipeline::{SpotView, SpotViewer};
use crate::stats::FrameStats;
use crate::surface::Grid;
use crate::tracker::Detection;
use crate::tuning::{
    FINGER_MERGE_MM, FRAGMENT_HAND_MM, HELD_FRAGMENT_MM, HELD_FRAGMENT_PIXELS,
    HYSTERESIS_RADIUS_MM, LIFT_MIN_BEHIND, LIFT_PROBE_RADIUS_SAMPLES, MIN_FRAGMENT_PIXELS,
    SAME_FINGER_MM,
};
use crate::zone::ZonePoint;

use super::band_map::{MapError, SurfaceMap};
use super::calibration::{SurfaceCalibration, SurfaceModel};
use super::span::Span;

/// Marks a label that is no hand (beyond the capacity).
const NO_HAND: u16 = u16::MAX;
/// Marks a label too small to be a hand: perhaps a fingertip's sliver.
const FRAGMENT: u16 = u16::MAX - 1;

/// A hand blob's summary.
#[derive(Debug, Clone, Copy)]
struct Hand {
    points: u16,
    lowest_mm: f32,
    sum_xy: Vector2<f32>,
    /// Bounding box of the samples (surface xy, mm): lets a speck far from
    /// every hand be told so without a scan of the hands' samples.
    min_xy: Vector2<f32>,
    max_xy: Vector2<f32>,
}

impl Hand {
    /// Whether `xy` is within `reach` mm of the bounding box.
    fn box_within(&self, xy: Vector2<f32>, reach: f32) -> bool {
        let below = self.min_xy - xy;
        let above = xy - self.max_xy;
        let dx = below.x.max(above.x).max(0.0);
        let dy = below.y.max(above.y).max(0.0);
        dx * dx + dy * dy < reach * reach
    }
}

/// One fingertip of the last frame, for inspection and pictures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fingertip {
    /// Averaged tip, surface frame, mm.
    pub tip: Vector3<f32>,
    /// Contact point: the surface point nearest the tip's lowest part (xy), mm.
    pub contact: Vector2<f32>,
    /// Image position of the tip sample nearest the end, pixels.
    pub pixel: (u16, u16),
    /// d*: the tip's distance to the surface, mm.
    pub distance_mm: f32,
    /// Whether it was called a contact.
    pub touching: bool,
}

/// The lowest part of a fingertip: mean height (above the surface map) and
/// mean position (surface frame) of its lowest pixels.
#[derive(Debug, Clone, Copy)]
pub(super) struct LowPart {
    pub(super) height: f32,
    pub(super) point: Vector3<f32>,
}

/// One surface sensor: frames in, contacts out.
#[derive(Debug)]
pub struct SurfaceDetector<
    'a,
    const P: usize = MAX_SURFACE_POINTS,
    const B: usize = MAX_BLOBS,
    const Q: usize = MAX_POLYGON,
> {
    pub(super) calib: SurfaceCalibration<Q>,
    pub(super) sensor: u8,
    pub(super) grid: Grid,
    pub(super) map: SurfaceMap<'a>,
    pub(super) points: Vec<ZonePoint, P>,
    pub(super) heights: Vec<f32, P>,
    pub(super) labels: Labels<P>,
    /// Per hand label: its hand slot (or [`NO_HAND`], [`FRAGMENT`]); its
    /// size while counting.
    pub(super) slot_of: Vec<u16, P>,
    pub(super) fingers: Vec<ZonePoint, P>,
    pub(super) finger_hand: Vec<u16, P>,
    pub(super) finger_labels: Labels<P>,
    pub(super) tips: Vec<Fingertip, MAX_FINGERTIPS>,
    pub(super) touching_before: Vec<Vector2<f32>, MAX_FINGERTIPS>,
    /// Per row of the first pass: which runs hold candidates.
    pub(super) runs: Vec<Span, MAX_FIRST_PASS_ROWS>,
}

impl<'a, const P: usize, const B: usize, const Q: usize> SurfaceDetector<'a, P, B, Q> {
    /// A detector for sensor `sensor` with a checked calibration and its
    /// filled map ([`fill_map`](super::fill_map)).
    pub fn new(
        calib: SurfaceCalibration<Q>,
        map: SurfaceMap<'a>,
        sensor: u8,
    ) -> Result<Self, MapError> {
        let calib = calib
            .new_checked()
            .inspect_err(|e| warn!("calibration refused: {:?}", e))
            .map_err(MapError::Calib)?;
        let grid = calib
            .grid()
            .ok_or(MapError::Calib(CalibError::Field("stride")))?;
        if map.bands.len() != grid.len() || map.depths.len() != grid.len() {
            return Err(MapError::BufferSize);
        }
        Ok(Self {
            calib,
            sensor,
            grid,
            map,
            points: Vec::new(),
            heights: Vec::new(),
            labels: Labels::new(),
            slot_of: Vec::new(),
            fingers: Vec::new(),
            finger_hand: Vec::new(),
            finger_labels: Labels::new(),
            tips: Vec::new(),
            touching_before: Vec::new(),
            runs: Vec::new(),
        })
    }

    /// The calibration in use.
    pub fn calibration(&self) -> &SurfaceCalibration<Q> {
        &self.calib
    }

    /// The last frame's candidate samples (`col`, `level` are grid coordinates).
    pub fn points(&self) -> &[ZonePoint] {
        &self.points
    }

    /// The last frame's hand labels, one per candidate.
    pub fn labels(&self) -> &[u16] {
        self.labels.as_slice()
    }

    /// The last frame's fingertips.
    pub fn fingertips(&self) -> &[Fingertip] {
        &self.tips
    }

    /// Finds this frame's contacts and appends them to `contacts`: the
    /// touching fingertips, those within the release height (they keep a
    /// touch down but cannot start one, as in the lateral pipeline), and
    /// those above it as lifted (they end the touch they lift from).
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
        self.candidates(frame, stats);
        let t = self.calib.thresholds;
        ccl::label(&self.points, t.merge_distance_mm, &mut self.labels);
        let hands = self.hands(stats);
        self.finger_parts(&hands);
        ccl::label(&self.fingers, FINGER_MERGE_MM, &mut self.finger_labels);
        self.find_tips(frame, &hands, stats);
        self.fragment_tips(frame, &hands, stats);
        self.touching_before.clear();
        let release = t.finger_thickness_mm + t.release_margin_mm;
        for tip in &self.tips {
            if tip.touching {
                let _ = self.touching_before.push(tip.contact);
            }
            let lifted = !tip.touching && tip.distance_mm > release;
            let Some(uv) = self.calib.homography.apply(&tip.contact) else {
                continue;
            };
            let detection = Detection {
                u: uv.x,
                v: uv.y,
                x_mm: tip.contact.x,
                y_mm: tip.contact.y,
                height_mm: (tip.distance_mm - t.finger_thickness_mm).max(0.0),
                touching: tip.touching,
                lifted,
                sensor: self.sensor,
            };
            if contacts.push(detection).is_err() {
                stats.blobs_dropped = stats.blobs_dropped.saturating_add(1);
            } else if tip.touching {
                stats.contacts = stats.contacts.saturating_add(1);
            } else if lifted {
                stats.rejected_hovering = stats.rejected_hovering.saturating_add(1);
            } else {
                stats.near = stats.near.saturating_add(1);
            }
        }
        Ok(())
    }

    /// The hands: labels with at least `min_hand_points` samples (up to `B`
    /// of them, in label order), with their size, lowest height and
    /// centroid. `slot_of` maps each label to its hand or [`NO_HAND`].
    fn hands(&mut self, stats: &mut FrameStats) -> Vec<Hand, B> {
        let count = usize::from(self.labels.count());
        self.slot_of.clear();
        for _ in 0..count {
            if self.slot_of.push(0).is_err() {
                break;
            }
        }
        for &l in self.labels.as_slice() {
            if let Some(n) = self.slot_of.get_mut(usize::from(l)) {
                *n = n.saturating_add(1);
            }
        }
        let min = self.calib.thresholds.min_hand_points;
        let mut hands: Vec<Hand, B> = Vec::new();
        for n in self.slot_of.iter_mut() {
            if *n < min {
                *n = FRAGMENT;
                stats.rejected_small = stats.rejected_small.saturating_add(1);
                continue;
            }
            let hand = Hand {
                points: 0,
                lowest_mm: f32::MAX,
                sum_xy: Vector2::zeros(),
                min_xy: Vector2::repeat(f32::MAX),
                max_xy: Vector2::repeat(f32::MIN),
            };
            *n = hands.len() as u16;
            if hands.push(hand).is_err() {
                *n = NO_HAND;
                stats.blobs_dropped = stats.blobs_dropped.saturating_add(1);
            }
        }
        for (p, h, slot) in with_slots(
            &self.points,
            &self.heights,
            self.labels.as_slice(),
            &self.slot_of,
        ) {
            if let Some(hand) = hands.get_mut(usize::from(slot)) {
                hand.points = hand.points.saturating_add(1);
                hand.lowest_mm = hand.lowest_mm.min(h);
                hand.sum_xy += p.surface.xy();
                hand.min_xy = hand.min_xy.inf(&p.surface.xy());
                hand.max_xy = hand.max_xy.sup(&p.surface.xy());
            }
        }
        stats.blobs_found = stats.blobs_found.saturating_add(self.labels.count());
        hands
    }

    /// The samples of each hand near its lowest point: its fingers.
    fn finger_parts(&mut self, hands: &[Hand]) {
        self.fingers.clear();
        self.finger_hand.clear();
        let band = self.calib.thresholds.finger_band_mm;
        for (p, h, slot) in with_slots(
            &self.points,
            &self.heights,
            self.labels.as_slice(),
            &self.slot_of,
        ) {
            let Some(hand) = hands.get(usize::from(slot)) else {
                continue;
            };
            if h <= hand.lowest_mm + band {
                if self.fingers.push(*p).is_err() {
                    break;
                }
                let _ = self.finger_hand.push(slot);
            }
        }
    }

    /// Each finger's tip: the extreme sample away from its hand's centre,
    /// averaged with the next few, its distance to the surface and the
    /// contact decision.
    fn find_tips(&mut self, frame: &DepthFrame<'_>, hands: &[Hand], stats: &mut FrameStats) {
        self.tips.clear();
        let t = self.calib.thresholds;
        let n = usize::from(self.finger_labels.count()).min(MAX_FINGERTIPS);
        // Per finger: points, hand, centroid.
        let mut fingers: [(u16, u16, Vector2<f32>); MAX_FINGERTIPS] =
            [(0, 0, Vector2::zeros()); MAX_FINGERTIPS];
        for ((p, &hand), &l) in self
            .fingers
            .iter()
            .zip(&self.finger_hand)
            .zip(self.finger_labels.as_slice())
        {
            if let Some(f) = fingers.get_mut(usize::from(l)) {
                f.0 = f.0.saturating_add(1);
                f.1 = hand;
                f.2 += p.surface.xy();
            }
        }
        for (k, &(count, hand, sum)) in fingers.iter().enumerate().take(n) {
            if count < t.min_finger_points {
                stats.rejected_narrow = stats.rejected_narrow.saturating_add(1);
                continue;
            }
            let Some(h) = hands.get(usize::from(hand)) else {
                continue;
            };
            let centre = sum / f32::from(count);
            let hand_centre = h.sum_xy / f32::from(h.points.max(1));
            let away = centre - hand_centre;
            let dir = if away.norm() > 1.0 {
                away.normalize()
            } else {
                // A hand that is all finger: away from the camera's foot.
                let foot = self.calib.to_surface.translation.xy();
                let a = centre - foot;
                if a.norm() > 1.0 {
                    a.normalize()
                } else {
                    Vector2::new(0.0, 1.0)
                }
            };
            // The `tip_points` samples furthest along `dir`.
            let mut best: Vec<(f32, usize), MAX_TIP_POINTS> = Vec::new();
            let keep = usize::from(t.tip_points);
            for (i, p) in self
                .fingers
                .iter()
                .zip(self.finger_labels.as_slice())
                .enumerate()
                .filter(|(_, (_, &l))| usize::from(l) == k)
                .map(|(i, (p, _))| (i, p))
            {
                let s = p.surface.xy().dot(&dir);
                if best.len() < keep {
                    let _ = best.push((s, i));
                } else if let Some(worst) = best
                    .iter_mut()
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .filter(|w| w.0 < s)
                {
                    *worst = (s, i);
                }
            }
            let Some(&(_, end)) = best.iter().max_by(|a, b| a.0.total_cmp(&b.0)) else {
                continue;
            };
            let mut tip = Vector3::zeros();
            for &(_, i) in &best {
                if let Some(p) = self.fingers.get(i) {
                    tip += p.surface;
                }
            }
            tip /= best.len().max(1) as f32;
            let Some(end_point) = self.fingers.get(end).copied() else {
                continue;
            };
            let near: Vec<Vector3<f32>, MAX_TIP_POINTS> = best
                .iter()
                .filter_map(|&(_, i)| self.fingers.get(i).map(|p| p.surface))
                .collect();
            let low = self.lowest_near_tip(frame, &end_point, &near, Some(dir));
            self.add_tip(tip, &end_point, &low, stats);
        }
    }

    /// What the camera sees where a touch was, at its contact (x, y): the
    /// surface itself (below the band) in [`LIFT_MIN_BEHIND`] of the grid
    /// samples within [`LIFT_PROBE_RADIUS_SAMPLES`] of the spot and nothing
    /// as low as a touching tip there is [`SpotView::Background`]: the
    /// finger left, sideways or up out of the band faster than it was seen
    /// going. Anything else (a tip there, the hand over it, no readings) is
    /// [`SpotView::Unclear`]: the touch coasts.
    pub fn view_at(&self, frame: &DepthFrame<'_>, x_mm: f32, y_mm: f32) -> SpotView {
        let xy = Vector2::new(x_mm, y_mm);
        let z = match &self.calib.model {
            SurfaceModel::BSpline(s) => {
                let uv = s.guess(&xy);
                s.point(uv.x, uv.y).z
            }
            SurfaceModel::Background => 0.0,
        };
        let t = &self.calib.to_surface;
        let camera = t.rotation.transpose() * (Vector3::new(x_mm, y_mm, z) - t.translation);
        let Some((u, v)) = self.calib.intrinsics.project(&camera) else {
            return SpotView::Unclear;
        };
        let thresholds = &self.calib.thresholds;
        let release = thresholds.finger_thickness_mm + thresholds.release_margin_mm;
        let stride = f32::from(self.grid.stride.max(1));
        let (col, row) = (
            libm::roundf(u / stride) as i32,
            libm::roundf(v / stride) as i32,
        );
        let (mut clear, mut low) = (0u16, 0u16);
        let r = LIFT_PROBE_RADIUS_SAMPLES;
        for dr in -r..=r {
            for dc in -r..=r {
                let (Ok(c), Ok(rw)) = (u16::try_from(col + dc), u16::try_from(row + dr)) else {
                    continue;
                };
                if c >= self.grid.cols || rw >= self.grid.rows {
                    continue;
                }
                let i = usize::from(rw) * usize::from(self.grid.cols) + usize::from(c);
                let (Some(band), Some(surface)) = (self.map.bands.get(i), self.map.depths.get(i))
                else {
                    continue;
                };
                let (x, y) = self.grid.pixel(c, rw);
                let raw = frame.raw(x, y);
                if raw == 0 || band.span == 0 {
                    continue;
                }
                if raw >= band.near.saturating_add(band.span) {
                    clear += 1;
                } else if band.contains(raw) {
                    let depth = frame.depth_mm(x, y).unwrap_or(0.0);
                    let height = (surface.depth_mm - depth) * surface.height_per_mm;
                    if height <= release {
                        low += 1;
                    }
                }
            }
        }
        if low == 0 && clear >= LIFT_MIN_BEHIND {
            SpotView::Background
        } else {
            SpotView::Unclear
        }
    }

    /// Whether a sample of a hand lies within [`FRAGMENT_HAND_MM`] of `p`.
    /// Only the samples of hands whose box is that near are looked at, so
    /// a frame of noise specks far from every hand costs no scans.
    fn near_hand(&self, p: &ZonePoint, hands: &[Hand]) -> bool {
        let xy = p.surface.xy();
        let near = |slot: u16| {
            hands
                .get(usize::from(slot))
                .is_some_and(|h| h.box_within(xy, FRAGMENT_HAND_MM))
        };
        if !(0..hands.len() as u16).any(near) {
            return false;
        }
        let reach2 = FRAGMENT_HAND_MM * FRAGMENT_HAND_MM;
        self.points
            .iter()
            .zip(self.labels.as_slice())
            .any(|(q, &l)| {
                self.slot_of.get(usize::from(l)).is_some_and(|&s| near(s))
                    && (q.surface.xy() - xy).norm_squared() < reach2
            })
    }

    /// Fingertips seen in a few pixels only: blobs too small to be a hand
    /// (a steep finger's tip cut off from its body by a depth jump, or
    /// peeping past the finger in front of it) that lie low in the band and
    /// whose samples sit on a patch of image pixels.
    fn fragment_tips(&mut self, frame: &DepthFrame<'_>, hands: &[Hand], stats: &mut FrameStats) {
        let band = self.calib.thresholds.finger_band_mm;
        let mut done: Vec<u16, MAX_FINGERTIPS> = Vec::new();
        for i in 0..self.points.len() {
            let (Some(&p), Some(&h), Some(&l)) = (
                self.points.get(i),
                self.heights.get(i),
                self.labels.as_slice().get(i),
            ) else {
                break;
            };
            let small = self.slot_of.get(usize::from(l)) == Some(&FRAGMENT);
            if !small || h > band || done.contains(&l) {
                continue;
            }
            let held = self
                .touching_before
                .iter()
                .any(|c| (c - p.surface.xy()).norm() < HELD_FRAGMENT_MM);
            if !held && !self.near_hand(&p, hands) {
                continue;
            }
            let need = if held {
                HELD_FRAGMENT_PIXELS
            } else {
                MIN_FRAGMENT_PIXELS
            };
            if !self.is_patch(frame, &p, need) {
                continue;
            }
            if done.push(l).is_err() {
                break;
            }
            // The fragment's samples (fewer than a hand's), its end the lowest.
            let mut near: Vec<Vector3<f32>, MAX_TIP_POINTS> = Vec::new();
            let mut end = (p, h);
            for ((q, &hq), _) in self
                .points
                .iter()
                .zip(&self.heights)
                .zip(self.labels.as_slice())
                .filter(|(_, &lq)| lq == l)
            {
                let _ = near.push(q.surface);
                if hq < end.1 {
                    end = (*q, hq);
                }
            }
            let tip = near.iter().sum::<Vector3<f32>>() / near.len().max(1) as f32;
            let low = self.lowest_near_tip(frame, &end.0, &near, None);
            self.add_tip(tip, &end.0, &low, stats);
        }
    }

    /// Adds the fingertip whose samples average `tip`, with its end sample
    /// and lowest part: its distance to the surface, its contact point and
    /// the decision with hysteresis. Two parts of one finger (a tip cut off
    /// from its body by a depth jump) give one fingertip: the lower one.
    fn add_tip(
        &mut self,
        tip: Vector3<f32>,
        end: &ZonePoint,
        low: &LowPart,
        stats: &mut FrameStats,
    ) {
        let t = self.calib.thresholds;
        let (distance, contact) = match &self.calib.model {
            SurfaceModel::BSpline(s) => {
                let c = s.closest(&low.point, s.guess(&low.point.xy()));
                (c.distance, c.point.xy())
            }
            SurfaceModel::Background => (low.height, low.point.xy()),
        };
        let was = self
            .touching_before
            .iter()
            .any(|c| (c - contact).norm() < HYSTERESIS_RADIUS_MM);
        let margin = if was {
            t.release_margin_mm
        } else {
            t.touch_margin_mm
        };
        let tip = Fingertip {
            tip,
            contact,
            pixel: self.grid.pixel(end.col, end.level),
            distance_mm: distance,
            touching: distance <= t.finger_thickness_mm + margin,
        };
        if let Some(same) = self
            .tips
            .iter_mut()
            .find(|o| (o.contact - tip.contact).norm() < SAME_FINGER_MM)
        {
            if tip.distance_mm < same.distance_mm {
                *same = tip;
            }
        } else if self.tips.push(tip).is_err() {
            stats.blobs_dropped = stats.blobs_dropped.saturating_add(1);
        }
    }
}

/// Each candidate with its height and its label's hand slot (or
/// [`NO_HAND`], [`FRAGMENT`]), in candidate order.
fn with_slots<'s>(
    points: &'s [ZonePoint],
    heights: &'s [f32],
    labels: &'s [u16],
    slot_of: &'s [u16],
) -> impl Iterator<Item = (&'s ZonePoint, f32, u16)> + 's {
    points.iter().zip(heights).zip(labels).map(|((p, &h), &l)| {
        let slot = slot_of.get(usize::from(l)).copied().unwrap_or(NO_HAND);
        (p, h, slot)
    })
}

impl<const P: usize, const B: usize, const Q: usize> SpotViewer for SurfaceDetector<'_, P, B, Q> {
    fn sensor(&self) -> u8 {
        self.sensor
    }

    fn seen_within_mm(&self) -> f32 {
        HYSTERESIS_RADIUS_MM
    }

    fn view_at(&self, frame: &DepthFrame<'_>, x_mm: f32, y_mm: f32) -> SpotView {
        SurfaceDetector::view_at(self, frame, x_mm, y_mm)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::surface::Band;
    use crate::surface_pipeline::fixtures::*;

    #[test]
    fn a_finger_on_the_surface_touches_and_one_above_it_hovers_with_hysteresis() {
        let m = Mapped::new();
        assert!(m.seen > S / 2, "{}", m.seen);
        let mut d = m.detector();
        let mut run = |finger_mm: u16| {
            let px = frame(finger_mm);
            let f = DepthFrame::new_checked(&px, W, H, usize::from(W), 1.0).unwrap();
            let mut out: Vec<Detection, 8> = Vec::new();
            let mut stats = FrameStats::default();
            d.detect(&f, &mut out, &mut stats).unwrap();
            assert_eq!(d.fingertips().len(), 1, "{finger_mm} mm: {stats:?}");
            (out.first().copied(), d.fingertips()[0])
        };
        let (touch, tip) = run(15);
        let touch = touch.unwrap();
        assert!(touch.touching && touch.height_mm < 1.5, "{touch:?} {tip:?}");
        assert!((tip.distance_mm - 15.0).abs() < 1.5, "{tip:?}");
        // The contact is under the finger's lowest part, its far end (row 8:
        // y = +26 mm on the surface).
        assert!(
            touch.x_mm.abs() < 3.0 && (touch.y_mm - 26.0).abs() < 1.5,
            "{touch:?}"
        );
        // 6 mm above τ: between the enter (τ + 5) and leave (τ + 7) margins,
        // so it stays down after a touch ...
        let (held, _) = run(21);
        assert!(held.is_some_and(|h| h.touching), "{held:?}");
        // ... but does not start one. A hover above the leave margin is
        // lifted.
        let (hover, tip) = run(40);
        assert!(
            hover.is_some_and(|h| h.lifted && !h.touching && (h.height_mm - 25.0).abs() < 1.5),
            "{hover:?}"
        );
        assert!((tip.distance_mm - 40.0).abs() < 1.5, "{tip:?}");
        let (start, _) = run(21);
        assert!(start.is_some_and(|s| !s.touching && !s.lifted), "{start:?}");
    }

    #[test]
    fn a_tip_cut_off_from_its_finger_by_a_depth_jump_is_one_touching_fingertip() {
        let m = Mapped::new();
        let mut d = m.detector();
        // The finger of `frame(15)`, but rows 12.. are 20 mm higher: the
        // tip (rows 8..12) is a blob of its own, too small to be a hand,
        // 7 mm from the end of the rest of the finger.
        let mut px = frame(15);
        for y in 12..28usize {
            for x in 27..37usize {
                px[y * usize::from(W) + x] -= 20;
            }
        }
        let f = DepthFrame::new_checked(&px, W, H, usize::from(W), 1.0).unwrap();
        let mut out: Vec<Detection, 8> = Vec::new();
        let mut stats = FrameStats::default();
        d.detect(&f, &mut out, &mut stats).unwrap();
        // One touch, at the tip; the raised rest of the hand hovers.
        let touches: Vec<&Detection, 8> = out.iter().filter(|c| c.touching).collect();
        assert_eq!(touches.len(), 1, "{out:?} {:?}", d.fingertips());
        assert!((touches[0].y_mm - 26.0).abs() < 2.0, "{out:?}");
        assert!(
            out.iter().all(|c| c.touching || c.height_mm > 40.0),
            "{out:?}"
        );
    }

    #[test]
    fn a_fingertip_seen_past_the_finger_in_front_in_a_few_pixels_touches() {
        let m = Mapped::new();
        let mut d = m.detector();
        // A hand 40 mm up hides all of a touching finger but a sliver of
        // its tip, 2 x 4 pixels 10 mm up: two samples, no hand.
        let (out, stats) = detect_frame(&mut d, &hand_and(&[(20..24, 30..32, 990)]));
        let touches: Vec<&Detection, 8> = out.iter().filter(|c| c.touching).collect();
        assert_eq!(touches.len(), 1, "{out:?} {stats:?}");
        assert!(stats.rejected_small > 0, "{stats:?}");
        // Columns 30..32 are x = -3..0 mm; rows 20..24 y = 0..6 mm.
        assert!(
            (touches[0].x_mm + 1.5).abs() < 3.0 && (touches[0].y_mm - 3.0).abs() < 3.5,
            "{out:?}"
        );
        // A flying pixel at the same place, or a pair of them, is no touch.
        let px = hand_and(&[(20..21, 30..31, 990), (30..32, 30..31, 990)]);
        let (out, _) = detect_frame(&mut d, &px);
        assert!(out.iter().all(|c| !c.touching), "{out:?}");
    }

    #[test]
    fn a_speck_away_from_every_hand_is_no_fingertip() {
        let m = Mapped::new();
        let mut d = m.detector();
        // The sliver of the test above, 42 mm past the hand's edge: a speck
        // of depth noise, not a tip peeping past a finger.
        let (out, stats) = detect_frame(&mut d, &hand_and(&[(20..24, 55..57, 990)]));
        assert!(out.iter().all(|c| !c.touching), "{out:?} {stats:?}");
        // Nor alone on the empty surface.
        let mut alone = [1000u16; N];
        fill(&mut alone, 20..24, 55..57, 990);
        let (out, _) = detect_frame(&mut d, &alone);
        assert!(out.is_empty(), "{out:?}");
    }

    #[test]
    fn a_touching_tip_that_sinks_behind_the_finger_in_front_keeps_touching() {
        let m = Mapped::new();
        // The sliver of the test above, then only 2 pixels of it.
        let sliver = hand_and(&[(20..24, 30..32, 990)]);
        let thin = hand_and(&[(21..23, 30..31, 990)]);
        let mut d = m.detector();
        let (out, _) = detect_frame(&mut d, &sliver);
        assert_eq!(out.iter().filter(|c| c.touching).count(), 1, "{out:?}");
        let (out, _) = detect_frame(&mut d, &thin);
        assert_eq!(out.iter().filter(|c| c.touching).count(), 1, "{out:?}");
        // Two pixels where nothing touched before are no touch.
        let mut fresh = m.detector();
        let (out, _) = detect_frame(&mut fresh, &thin);
        assert!(out.iter().all(|c| !c.touching), "{out:?}");
    }

    #[test]
    fn a_steep_finger_touches_by_its_tip_not_by_the_mean_of_its_lowest_pixels() {
        let m = Mapped::new();
        let mut d = m.detector();
        // The palm of `frame`, and a finger 4 pixels wide whose tip (row 8)
        // is `tip_mm` up, climbing 6 mm a pixel (a finger at 75° seen from
        // above): its 16 lowest pixels average 9 mm above its tip.
        let steep = |tip_mm: u16| {
            let mut px = [1000u16; N];
            fill(&mut px, 28..48, 12..52, 925);
            for y in 8..28u16 {
                let height = (tip_mm + 6 * (y - 8)).min(75);
                fill(
                    &mut px,
                    usize::from(y)..usize::from(y) + 1,
                    30..34,
                    1000 - height,
                );
            }
            px
        };
        let (out, stats) = detect_frame(&mut d, &steep(15));
        assert_eq!(out.len(), 1, "{out:?} {stats:?}");
        assert!(out[0].touching && out[0].height_mm < 2.0, "{out:?}");
        // Its contact is near its tip (row 8: y = +26 mm), under its
        // lowest pixels.
        assert!((out[0].y_mm - 24.0).abs() < 2.0, "{out:?}");
        // 12 mm higher, it hovers (and was touching: the release margin).
        let (out, _) = detect_frame(&mut d, &steep(27));
        assert!(out.iter().all(|c| !c.touching), "{out:?}");
        let tip = d.fingertips()[0];
        assert!(!tip.touching && tip.distance_mm > 25.0, "{tip:?}");
    }

    #[test]
    fn noise_specks_and_wrong_sizes_are_not_fingers() {
        let m = Mapped::new();
        let wrong = [Band::EMPTY; S - 1];
        assert_eq!(
            SurfaceDetector::<'_, 1024, 8, 4>::new(
                m.calib.clone(),
                SurfaceMap {
                    bands: &wrong[..],
                    depths: &m.depths
                },
                0
            )
            .err(),
            Some(MapError::BufferSize)
        );
        let mut d = m.detector();
        let mut px = [1000u16; N];
        // Specks 20 mm up, alone or in pairs, each 3 samples from the next:
        // smaller than the smallest hand (a tip cut off from its finger).
        for k in 0..10usize {
            let (x, y) = (4 + 6 * (k % 5), 4 + 12 * (k / 5));
            px[y * usize::from(W) + x] = 980;
            if k % 2 == 0 {
                px[y * usize::from(W) + x + 2] = 980;
            }
        }
        let f = DepthFrame::new_checked(&px, W, H, usize::from(W), 1.0).unwrap();
        let mut out: Vec<Detection, 8> = Vec::new();
        let mut stats = FrameStats::default();
        d.detect(&f, &mut out, &mut stats).unwrap();
        assert!(
            out.is_empty() && stats.rejected_small > 0,
            "{out:?} {stats:?}"
        );
        let small = [0u16; 16];
        let f = DepthFrame::new_checked(&small, 4, 4, 4, 1.0).unwrap();
        assert_eq!(
            d.detect(&f, &mut out, &mut stats),
            Err(FrameError::WrongSize)
        );
    }
}
