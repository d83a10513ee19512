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

use core::num::NonZeroU16;

use heapless::Vec;
use nalgebra::{Vector2, Vector3};

use crate::bspline::BSplineSurface;
use crate::calib::{check_placement, CalibError};
use crate::camera::Intrinsics;
use crate::ccl::{self, Labels};
use crate::check::positive;
use crate::config::{
    MAX_BLOBS, MAX_FINGERTIPS, MAX_FIRST_PASS_ROWS, MAX_POLYGON, MAX_SURFACE_POINTS,
    MAX_TIP_POINTS, MAX_TRACKS,
};
use crate::event::TouchEvent;
use crate::frame::{DepthFrame, FrameError};
use crate::geometry::{Homography, Polygon, Region, RigidTransform};
use crate::io::FrameInfo;
use crate::pipeline::{track_frame, Pipeline};
use crate::stats::FrameStats;
use crate::surface::{
    self, BackgroundPixel, Band, BandSpec, DepthNoise, Grid, MapSetup, SurfaceDepth,
};
use crate::tracker::{Detection, Tracker, TrackerConfig};
use crate::tuning::{
    DROP_SIGMAS, FINGER_MERGE_MM, FRAGMENT_DEPTH_MM, FRAGMENT_REACH, HELD_FRAGMENT_MM,
    HELD_FRAGMENT_PIXELS, HYSTERESIS_RADIUS_MM, LOW_POINTS, MAX_SLOPE, MIN_FRAGMENT_PIXELS,
    REFINE_SAMPLES, SAME_FINGER_MM,
};
use crate::zone::ZonePoint;

/// Thresholds of the surface method, mm unless named otherwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceThresholds {
    /// The candidate band above the surface.
    pub band: BandSpec,
    /// τd: largest 3D distance between neighbouring samples of one blob.
    pub merge_distance_mm: f32,
    /// Samples a blob needs to be a hand, or a part of one (a fingertip cut
    /// off from its finger by a depth jump is 3–10 samples). A smaller blob
    /// low in the band is a fingertip only when it sits on a patch of
    /// image pixels.
    pub min_hand_points: u16,
    /// Fingers are the parts of a hand at most this far above its lowest point.
    pub finger_band_mm: f32,
    /// Samples a finger needs.
    pub min_finger_points: u16,
    /// Samples furthest along the finger that make its tip (1..=16); the
    /// pixels around them give its lowest part.
    pub tip_points: u16,
    /// τ: distance of a touching fingertip's lowest part from the surface.
    pub finger_thickness_mm: f32,
    /// z to start a contact: d* ≤ τ + this. Half of the 10 mm a hover
    /// must be to be told from a touch.
    pub touch_margin_mm: f32,
    /// z to keep a contact (≥ `touch_margin_mm`): the hysteresis.
    pub release_margin_mm: f32,
}

impl Default for SurfaceThresholds {
    fn default() -> Self {
        Self {
            band: BandSpec::default(),
            merge_distance_mm: 15.0,
            min_hand_points: 3,
            finger_band_mm: 18.0,
            min_finger_points: 2,
            tip_points: 6,
            finger_thickness_mm: 7.0,
            touch_margin_mm: 5.0,
            release_margin_mm: 7.0,
        }
    }
}

/// Marks a label that is no hand (beyond the capacity).
const NO_HAND: u16 = u16::MAX;
/// Marks a label too small to be a hand: perhaps a fingertip's sliver.
const FRAGMENT: u16 = u16::MAX - 1;
/// Samples tested at once by the band test.
const RUN: usize = 16;

/// The runs of a sampled row that hold candidates: first and last index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Span {
    first: u16,
    last: u16,
}

impl Span {
    const EMPTY: Self = Self {
        first: u16::MAX,
        last: 0,
    };
    const ALL: Self = Self {
        first: 0,
        last: u16::MAX,
    };

    fn is_empty(&self) -> bool {
        self.first > self.last
    }

    fn with(self, run: u16) -> Self {
        Self {
            first: self.first.min(run),
            last: self.last.max(run),
        }
    }

    fn union(self, o: Self) -> Self {
        Self {
            first: self.first.min(o.first),
            last: self.last.max(o.last),
        }
    }

    /// One run more on either side (a neighbour's candidate at a run's edge).
    fn widened(self) -> Self {
        if self.is_empty() {
            return self;
        }
        Self {
            first: self.first.saturating_sub(1),
            last: self.last.saturating_add(1),
        }
    }
}

/// What one row of the band test found.
#[derive(Debug, Clone, Copy, Default)]
struct RowCount {
    tested: u32,
    kept: u32,
    dropped: u32,
}

/// The lowest part of a fingertip: mean height (above the surface map) and
/// mean position (surface frame) of its lowest pixels.
#[derive(Debug, Clone, Copy)]
struct LowPart {
    height: f32,
    point: Vector3<f32>,
}

/// How the distance of a fingertip to the surface is measured.
// The B-spline is 3 KB and the background variant holds nothing; made once
// per calibration, so boxing would buy nothing (and the core has no alloc).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum SurfaceModel {
    /// The fitted B-spline: the exact closest-point distance.
    BSpline(BSplineSurface),
    /// The per-pixel background (the baseline): depth difference at the
    /// tip's sample converted to height.
    Background,
}

/// Everything one surface sensor needs at run time, besides the per-sample
/// buffers.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceCalibration<const Q: usize = MAX_POLYGON> {
    /// Camera intrinsics.
    pub intrinsics: Intrinsics,
    /// Camera frame to surface frame (a plane fitted to the empty surface is z = 0).
    pub to_surface: RigidTransform,
    /// H: surface xy (mm) to display (u, v).
    pub homography: Homography,
    /// Q: the workspace in surface xy, mm.
    pub workspace: Polygon<Q>,
    /// The surface model.
    pub model: SurfaceModel,
    /// Sensor noise σ(z), for the band.
    pub noise: DepthNoise,
    /// Image pixels between samples.
    pub stride: u16,
    /// Depth unit of the frames, mm.
    pub depth_unit_mm: f32,
    /// Thresholds.
    pub thresholds: SurfaceThresholds,
    /// Tracker settings.
    pub tracker: TrackerConfig,
}

impl<const Q: usize> SurfaceCalibration<Q> {
    /// Checks every field; the error names the first bad one.
    pub fn new_checked(self) -> Result<Self, CalibError> {
        let intrinsics = self
            .intrinsics
            .new_checked()
            .map_err(CalibError::part("intrinsics"))?;
        check_placement(&self.to_surface, &self.homography, &self.workspace)?;
        if !(self.noise.a_mm.is_finite()
            && self.noise.b_per_mm.is_finite()
            && self.noise.a_mm >= 0.0
            && self.noise.b_per_mm >= 0.0)
        {
            return Err(CalibError::Field("noise"));
        }
        if self.stride == 0 || self.stride > 8 {
            return Err(CalibError::Field("stride"));
        }
        if !positive(self.depth_unit_mm) {
            return Err(CalibError::Field("depth_unit_mm"));
        }
        let t = &self.thresholds;
        if !(t.band.low_mm.is_finite() && t.band.low_mm >= 0.0) {
            return Err(CalibError::Field("band_low_mm"));
        }
        if !(t.band.high_mm.is_finite() && t.band.high_mm > t.band.low_mm) {
            return Err(CalibError::Field("band_high_mm"));
        }
        if !(t.band.noise_sigmas.is_finite() && t.band.noise_sigmas >= 0.0) {
            return Err(CalibError::Field("noise_sigmas"));
        }
        if !positive(t.merge_distance_mm) {
            return Err(CalibError::Field("merge_distance_mm"));
        }
        if !positive(t.finger_band_mm) {
            return Err(CalibError::Field("finger_band_mm"));
        }
        if !(1..=MAX_TIP_POINTS as u16).contains(&t.tip_points) {
            return Err(CalibError::Field("tip_points"));
        }
        if !(t.finger_thickness_mm.is_finite() && t.finger_thickness_mm >= 0.0) {
            return Err(CalibError::Field("finger_thickness_mm"));
        }
        if !positive(t.touch_margin_mm) {
            return Err(CalibError::Field("touch_margin_mm"));
        }
        if !(t.release_margin_mm.is_finite() && t.release_margin_mm >= t.touch_margin_mm) {
            return Err(CalibError::Field("release_margin_mm"));
        }
        let tracker = self
            .tracker
            .new_checked()
            .map_err(CalibError::part("tracker"))?;
        Ok(Self {
            intrinsics,
            tracker,
            ..self
        })
    }

    /// The sample grid of this calibration.
    pub fn grid(&self) -> Option<Grid> {
        Grid::new(self.intrinsics.width, self.intrinsics.height, self.stride)
    }
}

/// The caller's per-sample buffers, filled from the calibration's model.
#[derive(Debug)]
pub struct SurfaceMap<'a> {
    /// Candidate bands, one per grid sample.
    pub bands: &'a [Band],
    /// Surface depths, one per grid sample.
    pub depths: &'a [SurfaceDepth],
}

/// Why a surface map could not be made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum MapError {
    /// The calibration is unusable.
    Calib(CalibError),
    /// A buffer is not one entry per grid sample.
    BufferSize,
    /// The background model is needed (the calibration's model is the
    /// background) and was not given, or the B-spline given for a
    /// background calibration.
    WrongModel,
    /// No sample sees the surface inside the workspace.
    NothingVisible,
}

impl core::fmt::Display for MapError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Calib(e) => write!(f, "{e}"),
            Self::BufferSize => write!(f, "surface map buffers are not one entry per grid sample"),
            Self::WrongModel => write!(f, "the background model is missing or not expected"),
            Self::NothingVisible => write!(f, "no sample sees the surface inside the workspace"),
        }
    }
}

impl core::error::Error for MapError {}

/// Fills the caller's buffers for `calib` (with `background` when the
/// model is the background). Returns the samples that see the surface in Q.
pub fn fill_map<const Q: usize>(
    calib: &SurfaceCalibration<Q>,
    background: Option<&[BackgroundPixel]>,
    bands: &mut [Band],
    depths: &mut [SurfaceDepth],
) -> Result<usize, MapError> {
    let calib = calib.clone().new_checked().map_err(MapError::Calib)?;
    let grid = calib
        .grid()
        .ok_or(MapError::Calib(CalibError::Field("stride")))?;
    if bands.len() != grid.len() || depths.len() != grid.len() {
        return Err(MapError::BufferSize);
    }
    let region = Region::new(calib.workspace.clone());
    let setup = MapSetup {
        intrinsics: &calib.intrinsics,
        to_surface: &calib.to_surface,
        workspace: &region,
        grid,
        band: calib.thresholds.band,
        depth_unit_mm: calib.depth_unit_mm,
    };
    let seen = match (&calib.model, background) {
        (SurfaceModel::BSpline(s), None) => {
            surface::fill_from_bspline(&setup, s, &calib.noise, bands, depths)
        }
        (SurfaceModel::Background, Some(bg)) if bg.len() == grid.len() => {
            surface::fill_from_background(&setup, bg, bands, depths)
        }
        _ => return Err(MapError::WrongModel),
    };
    if seen == 0 {
        return Err(MapError::NothingVisible);
    }
    Ok(seen)
}

/// A hand blob's summary.
#[derive(Debug, Clone, Copy)]
struct Hand {
    points: u16,
    lowest_mm: f32,
    sum_xy: Vector2<f32>,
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

/// One surface sensor: frames in, contacts out.
#[derive(Debug)]
pub struct SurfaceDetector<
    'a,
    const P: usize = MAX_SURFACE_POINTS,
    const B: usize = MAX_BLOBS,
    const Q: usize = MAX_POLYGON,
> {
    calib: SurfaceCalibration<Q>,
    sensor: u8,
    grid: Grid,
    map: SurfaceMap<'a>,
    points: Vec<ZonePoint, P>,
    heights: Vec<f32, P>,
    labels: Labels<P>,
    /// Per hand label: its hand slot (or [`NO_HAND`], [`FRAGMENT`]); its
    /// size while counting.
    slot_of: Vec<u16, P>,
    fingers: Vec<ZonePoint, P>,
    finger_hand: Vec<u16, P>,
    finger_labels: Labels<P>,
    tips: Vec<Fingertip, MAX_FINGERTIPS>,
    touching_before: Vec<Vector2<f32>, MAX_FINGERTIPS>,
    /// Per row of the first pass: which runs hold candidates.
    runs: Vec<Span, MAX_FIRST_PASS_ROWS>,
}

impl<'a, const P: usize, const B: usize, const Q: usize> SurfaceDetector<'a, P, B, Q> {
    /// A detector for sensor `sensor` with a checked calibration and its
    /// filled map ([`fill_map`]).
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
        self.fragment_tips(frame, stats);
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

    /// The sampled depths inside their bands, as points with their heights.
    ///
    /// Reading the frame is most of the per-frame cost, so it is read in two
    /// passes: every other sampled row in full, noting which runs of
    /// [`RUN`] samples hold candidates; then every sampled row in order, but
    /// only the runs of its own and its neighbours' candidates (one run
    /// either side). Every candidate 8-connected to one on a row of the
    /// first pass is found; what lies on the skipped rows alone is a thing
    /// one sample tall, too small to be a hand.
    fn candidates(&mut self, frame: &DepthFrame<'_>, stats: &mut FrameStats) {
        self.points.clear();
        self.heights.clear();
        self.runs.clear();
        let g = self.grid;
        let cols = usize::from(g.cols);
        let step = usize::from(g.stride);
        let mut tested = 0u32;
        for (r, bands) in self.map.bands.chunks_exact(cols).enumerate().step_by(2) {
            let Some(row) = frame.row((r * step) as u16) else {
                break;
            };
            let mut span = Span::EMPTY;
            for (k, (pixels, band_run)) in row.chunks(RUN * step).zip(bands.chunks(RUN)).enumerate()
            {
                if any_candidate(pixels, band_run, step) {
                    span = span.with(k as u16);
                }
            }
            tested = tested.saturating_add(g.cols.into());
            if self.runs.push(span).is_err() {
                break;
            }
        }
        let first_pass_rows = usize::from(g.rows).div_ceil(2);
        let (mut kept, mut dropped) = (0u32, 0u32);
        for r in 0..usize::from(g.rows) {
            let of = |i: usize| match self.runs.get(i) {
                Some(&span) => span,
                // Past the first pass's capacity: read the row whole.
                None if i < first_pass_rows => Span::ALL,
                None => Span::EMPTY,
            };
            let span = if r % 2 == 0 {
                of(r / 2)
            } else {
                of(r / 2).union(of(r / 2 + 1)).widened()
            };
            if span.is_empty() {
                continue;
            }
            let row = self.row_candidates(frame, r, span);
            kept += row.kept;
            dropped += row.dropped;
            if r % 2 == 1 {
                tested = tested.saturating_add(row.tested);
            }
        }
        stats.pixels_read = stats.pixels_read.saturating_add(tested);
        stats.in_range = stats.in_range.saturating_add(kept + dropped);
        stats.points_kept = stats.points_kept.saturating_add(kept);
        stats.points_dropped = stats.points_dropped.saturating_add(dropped);
    }

    /// The candidates of sampled row `r` within the runs of `span`, appended
    /// in column order.
    fn row_candidates(&mut self, frame: &DepthFrame<'_>, r: usize, span: Span) -> RowCount {
        let g = self.grid;
        let cols = usize::from(g.cols);
        let step = usize::from(g.stride);
        let y = (r * step) as u16;
        let (Some(row), Some(bands), Some(depths)) = (
            frame.row(y),
            self.map.bands.get(r * cols..(r + 1) * cols),
            self.map.depths.get(r * cols..(r + 1) * cols),
        ) else {
            return RowCount::default();
        };
        let unit = frame.depth_unit_mm();
        let mut count = RowCount::default();
        let first = usize::from(span.first);
        let runs = usize::from(span.last)
            .saturating_sub(first)
            .saturating_add(1);
        for (k, (pixels, band_run)) in row
            .chunks(RUN * step)
            .zip(bands.chunks(RUN))
            .enumerate()
            .skip(first)
            .take(runs)
        {
            count.tested += band_run.len() as u32;
            if !any_candidate(pixels, band_run, step) {
                continue;
            }
            for (j, (&d, b)) in pixels.iter().step_by(step).zip(band_run).enumerate() {
                if !b.contains(d) {
                    continue;
                }
                let c = k * RUN + j;
                let s = depths.get(c).copied().unwrap_or_default();
                let depth_mm = f32::from(d) * unit;
                let x = (c * step) as u16;
                let cam = self
                    .calib
                    .intrinsics
                    .deproject(f32::from(x), f32::from(y), depth_mm);
                let point = ZonePoint {
                    col: c as u16,
                    level: r as u16,
                    row: y,
                    depth_mm,
                    surface: self.calib.to_surface.apply(&cam),
                };
                if self.points.push(point).is_ok() {
                    let _ = self.heights.push((s.depth_mm - depth_mm) * s.height_per_mm);
                    count.kept += 1;
                } else {
                    count.dropped += 1;
                }
            }
        }
        count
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
            };
            *n = hands.len() as u16;
            if hands.push(hand).is_err() {
                *n = NO_HAND;
                stats.blobs_dropped = stats.blobs_dropped.saturating_add(1);
            }
        }
        for ((p, &h), &l) in self
            .points
            .iter()
            .zip(&self.heights)
            .zip(self.labels.as_slice())
        {
            let slot = self.slot_of.get(usize::from(l)).copied().unwrap_or(NO_HAND);
            if let Some(hand) = hands.get_mut(usize::from(slot)) {
                hand.points = hand.points.saturating_add(1);
                hand.lowest_mm = hand.lowest_mm.min(h);
                hand.sum_xy += p.surface.xy();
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
        for ((p, &h), &l) in self
            .points
            .iter()
            .zip(&self.heights)
            .zip(self.labels.as_slice())
        {
            let slot = self.slot_of.get(usize::from(l)).copied().unwrap_or(NO_HAND);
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

    /// Fingertips seen in a few pixels only: blobs too small to be a hand
    /// (a steep finger's tip cut off from its body by a depth jump, or
    /// peeping past the finger in front of it) that lie low in the band and
    /// whose samples sit on a patch of image pixels.
    fn fragment_tips(&mut self, frame: &DepthFrame<'_>, stats: &mut FrameStats) {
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

    /// Whether at least `need` image pixels around sample `p` are
    /// candidates at nearly its depth.
    fn is_patch(&self, frame: &DepthFrame<'_>, p: &ZonePoint, need: usize) -> bool {
        let unit = frame.depth_unit_mm();
        let centre = self.grid.pixel(p.col, p.level);
        let mut count = 0;
        for_window(self.grid, frame, centre, FRAGMENT_REACH, |_, _, d, i| {
            if self.map.bands.get(i).is_some_and(|b| b.contains(d))
                && (f32::from(d) * unit - p.depth_mm).abs() <= FRAGMENT_DEPTH_MM
            {
                count += 1;
            }
        });
        count >= need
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

    /// The lowest part of a fingertip, read from every image pixel around
    /// its end sample (the grid skips the thin crescent a steep finger
    /// shows of its tip): the mean of the [`LOW_POINTS`] lowest candidates
    /// within the merge distance of the tip's samples, followed `along`
    /// the finger to where they end ([`drop_to_end`]).
    fn lowest_near_tip(
        &self,
        frame: &DepthFrame<'_>,
        end: &ZonePoint,
        near: &[Vector3<f32>],
        along: Option<Vector2<f32>>,
    ) -> LowPart {
        let g = self.grid;
        let reach = REFINE_SAMPLES.saturating_mul(g.stride);
        let merge = self.calib.thresholds.merge_distance_mm;
        let merge2 = merge * merge;
        let unit = frame.depth_unit_mm();
        let mut lowest: Vec<(f32, Vector3<f32>), LOW_POINTS> = Vec::new();
        // The highest pixel kept (index, height): once the list is full only
        // a lower one enters, so the others are not deprojected.
        let mut highest = (0, f32::MIN);
        let centre = g.pixel(end.col, end.level);
        for_window(g, frame, centre, reach, |x, y, d, i| {
            let (Some(band), Some(s)) = (self.map.bands.get(i), self.map.depths.get(i)) else {
                return;
            };
            if !band.contains(d) {
                return;
            }
            let depth_mm = f32::from(d) * unit;
            let height = (s.depth_mm - depth_mm) * s.height_per_mm;
            let full = lowest.len() == LOW_POINTS;
            if full && highest.1 <= height {
                return;
            }
            let cam = self
                .calib
                .intrinsics
                .deproject(f32::from(x), f32::from(y), depth_mm);
            let point = self.calib.to_surface.apply(&cam);
            let near_tip = near.iter().any(|q| (q - point).norm_squared() < merge2);
            if !near_tip {
                return;
            }
            if full {
                if let Some(slot) = lowest.get_mut(highest.0) {
                    *slot = (height, point);
                }
                highest = lowest
                    .iter()
                    .enumerate()
                    .max_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
                    .map_or((0, f32::MIN), |(k, p)| (k, p.0));
            } else {
                if height >= highest.1 {
                    highest = (lowest.len(), height);
                }
                let _ = lowest.push((height, point));
            }
        });
        if lowest.is_empty() {
            // Cannot happen (the end sample is its own neighbour); the end
            // sample stands in.
            return LowPart {
                height: self.height_of(end),
                point: end.surface,
            };
        }
        let m = lowest.len() as f32;
        let (height, point) = lowest
            .iter()
            .fold((0.0, Vector3::zeros()), |(h, p), (hk, pk)| (h + hk, p + pk));
        let (height, point) = (height / m, point / m);
        let drop = along.map_or(0.0, |dir| drop_to_end(&lowest, height, point, dir));
        // Lowered, not moved: the contact is under the tip's sphere, behind
        // the end of the pixels seen.
        LowPart {
            height: height - drop,
            point: point - Vector3::z() * drop,
        }
    }

    /// Height of a candidate above the surface map along its ray's normal.
    fn height_of(&self, p: &ZonePoint) -> f32 {
        let i = usize::from(p.level) * usize::from(self.grid.cols) + usize::from(p.col);
        self.map
            .depths
            .get(i)
            .map_or(0.0, |s| (s.depth_mm - p.depth_mm) * s.height_per_mm)
    }
}

/// How much lower than their mean height the pixels `lowest` (height,
/// point) are where they end along `dir`: their least-squares slope of
/// height along `dir` (none when they climb towards the end, at most
/// [`MAX_SLOPE`]) times the distance from their mean to that end, less
/// [`DROP_SIGMAS`] standard errors of that product (from the fit's
/// residuals). The lowest pixels of a steep finger seen from above climb
/// its body, several mm a pixel: their mean is well above its tip.
fn drop_to_end(
    lowest: &[(f32, Vector3<f32>)],
    mean_height: f32,
    mean_point: Vector3<f32>,
    dir: Vector2<f32>,
) -> f32 {
    let mean_s = mean_point.xy().dot(&dir);
    let (mut sh, mut ss, mut end) = (0.0, 0.0, 0.0f32);
    for (h, p) in lowest {
        let s = p.xy().dot(&dir) - mean_s;
        sh += s * (h - mean_height);
        ss += s * s;
        end = end.max(s);
    }
    let ss = ss.max(1.0);
    let slope = -sh / ss;
    let residuals: f32 = lowest
        .iter()
        .map(|(h, p)| {
            let r = h - mean_height + slope * (p.xy().dot(&dir) - mean_s);
            r * r
        })
        .sum();
    let dof = (lowest.len() as f32 - 2.0).max(1.0);
    let standard_error = libm::sqrtf(residuals / dof / ss) * end;
    (slope.clamp(0.0, MAX_SLOPE) * end - DROP_SIGMAS * standard_error).max(0.0)
}

/// Calls `f(x, y, raw depth, index of the nearest sample)` for each image
/// pixel within `reach` of pixel `centre` (a square), row by row. Plain
/// loops with the sample column counted along the row rather than divided
/// out: this runs for every pixel around every fingertip.
#[inline]
fn for_window(
    grid: Grid,
    frame: &DepthFrame<'_>,
    (cx, cy): (u16, u16),
    reach: u16,
    mut f: impl FnMut(u16, u16, u16, usize),
) {
    let Some(stride) = NonZeroU16::new(grid.stride) else {
        return;
    };
    let cols = usize::from(grid.cols);
    let half = stride.get() / 2;
    let (x0, x1) = (cx.saturating_sub(reach), cx.saturating_add(reach));
    // The first pixel's sample column, and how many pixels past that
    // column's first one it is.
    let first = (
        x0.saturating_add(half) / stride,
        x0.saturating_add(half) % stride,
    );
    for y in cy.saturating_sub(reach)..=cy.saturating_add(reach) {
        let Some(row) = frame.row(y) else {
            break;
        };
        let level = y.saturating_add(half) / stride;
        if level >= grid.rows {
            break;
        }
        let base = usize::from(level) * cols;
        let (mut col, mut past) = first;
        for (x, &d) in (x0..=x1).zip(row.get(usize::from(x0)..).unwrap_or(&[])) {
            if col >= grid.cols {
                break;
            }
            f(x, y, d, base + usize::from(col));
            past = past.saturating_add(1);
            if past == stride.get() {
                past = 0;
                col = col.saturating_add(1);
            }
        }
    }
}

/// Whether any sample of a run of image pixels (every `step`-th one) is a
/// candidate. The default stride over a whole run of 16 samples is spelled
/// out with fixed sizes so the compiler vectorises it: this test is most
/// of the per-frame work.
#[inline(always)]
fn any_candidate(pixels: &[u16], bands: &[Band], step: usize) -> bool {
    if step == 2 {
        if let (Ok(p), Ok(b)) = (
            <&[u16; 32]>::try_from(pixels),
            <&[Band; 16]>::try_from(bands),
        ) {
            return p.chunks_exact(2).zip(b).fold(false, |a, (pair, band)| {
                a | pair.first().is_some_and(|&d| band.contains(d))
            });
        }
    }
    pixels
        .iter()
        .step_by(step)
        .zip(bands)
        .fold(false, |a, (&d, b)| a | b.contains(d))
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
    use nalgebra::Matrix3;

    const W: u16 = 64;
    const H: u16 = 48;
    const N: usize = W as usize * H as usize;
    /// Samples of the 2-pixel grid.
    const S: usize = (W as usize / 2) * (H as usize / 2);

    /// A camera 1 m above a flat surface (a bicubic patch at z = 0), 1.67 mm a pixel.
    fn calibration() -> SurfaceCalibration<4> {
        let knots = [0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0];
        let mut control: Vec<Vector3<f32>, 16> = Vec::new();
        for i in 0..4 {
            for j in 0..4 {
                let g = |k: i32| -100.0 + 200.0 * k as f32 / 3.0;
                control.push(Vector3::new(g(i), g(j), 0.0)).unwrap();
            }
        }
        let surface =
            BSplineSurface::new_checked((3, 3), &knots, &knots, (4, 4), &control).unwrap();
        let down = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        SurfaceCalibration {
            intrinsics: Intrinsics::pinhole(W, H, 600.0, 600.0, 31.5, 23.5),
            to_surface: RigidTransform::new_checked(down, Vector3::new(0.0, 0.0, 1000.0)).unwrap(),
            homography: Homography::new_checked(Matrix3::identity()).unwrap(),
            workspace: Polygon::new_checked(&[
                Vector2::new(-90.0, -90.0),
                Vector2::new(90.0, -90.0),
                Vector2::new(90.0, 90.0),
                Vector2::new(-90.0, 90.0),
            ])
            .unwrap(),
            model: SurfaceModel::BSpline(surface),
            noise: DepthNoise {
                a_mm: 0.2,
                b_per_mm: 0.0,
            },
            stride: 2,
            depth_unit_mm: 1.0,
            thresholds: SurfaceThresholds {
                finger_thickness_mm: 15.0,
                ..SurfaceThresholds::default()
            },
            tracker: TrackerConfig::default(),
        }
    }

    /// The empty surface at 1000 mm, a palm 75 mm up on rows 28.. and a
    /// finger on rows 8..28 whose tip is `finger_mm` up, rising to the palm.
    fn frame(finger_mm: u16) -> [u16; N] {
        let mut px = [1000u16; N];
        for y in 0..H {
            for x in 0..W {
                let i = usize::from(y) * usize::from(W) + usize::from(x);
                if (28..48).contains(&y) && (12..52).contains(&x) {
                    px[i] = 925;
                } else if (8..28).contains(&y) && (27..37).contains(&x) {
                    // Rising from the tip (row 8) to the palm's height at row 28.
                    let rise = (75 - finger_mm.min(75)) * (y - 8) / 20;
                    px[i] = 1000 - finger_mm - rise;
                }
            }
        }
        px
    }

    /// The calibration's map: bands, depths and the samples that see the surface.
    fn filled_map(calib: &SurfaceCalibration<4>) -> ([Band; S], [SurfaceDepth; S], usize) {
        let mut bands = [Band::EMPTY; S];
        let mut depths = [SurfaceDepth::default(); S];
        let seen = fill_map(calib, None, &mut bands, &mut depths).unwrap();
        (bands, depths, seen)
    }

    fn detector<'a>(
        calib: SurfaceCalibration<4>,
        bands: &'a [Band],
        depths: &'a [SurfaceDepth],
    ) -> SurfaceDetector<'a, 1024, 8, 4> {
        SurfaceDetector::new(calib, SurfaceMap { bands, depths }, 0).unwrap()
    }

    #[test]
    fn the_two_pass_band_test_finds_every_candidate_of_a_blob_two_rows_tall() {
        let calib = calibration();
        let (bands, depths, _) = filled_map(&calib);
        let mut d = detector(calib, &bands, &depths);
        // Blobs 30 mm up, starting on every row and column parity, from two
        // sampled rows tall (4 pixels) up.
        for (y0, x0, h) in [
            (3u16, 5u16, 4u16),
            (4, 6, 4),
            (5, 40, 5),
            (10, 20, 9),
            (41, 50, 6),
        ] {
            let mut px = [1000u16; N];
            for y in y0..(y0 + h).min(H) {
                for x in x0..(x0 + 12).min(W) {
                    px[usize::from(y) * usize::from(W) + usize::from(x)] = 970;
                }
            }
            let f = DepthFrame::new_checked(&px, W, H, usize::from(W), 1.0).unwrap();
            let mut stats = FrameStats::default();
            d.candidates(&f, &mut stats);
            let mut expected: Vec<(u16, u16), 1024> = Vec::new();
            for (i, b) in bands.iter().enumerate() {
                let (c, r) = ((i % (W as usize / 2)) as u16, (i / (W as usize / 2)) as u16);
                if b.contains(px[usize::from(r * 2) * usize::from(W) + usize::from(c * 2)]) {
                    expected.push((c, r)).unwrap();
                }
            }
            let found: Vec<(u16, u16), 1024> =
                d.points().iter().map(|p| (p.col, p.level)).collect();
            assert!(!expected.is_empty());
            assert_eq!(found, expected, "blob at ({x0}, {y0}), {h} rows");
        }
    }

    #[test]
    fn a_finger_on_the_surface_touches_and_one_above_it_hovers_with_hysteresis() {
        let calib = calibration();
        let (bands, depths, seen) = filled_map(&calib);
        assert!(seen > S / 2, "{seen}");
        let map = SurfaceMap {
            bands: &bands,
            depths: &depths,
        };
        let mut d: SurfaceDetector<'_, 1024, 8, 4> = SurfaceDetector::new(calib, map, 0).unwrap();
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
    fn a_touch_ends_when_its_finger_lifts_and_a_hovering_finger_starts_none() {
        let calib = calibration();
        let (bands, depths, _) = filled_map(&calib);
        let map = SurfaceMap {
            bands: &bands,
            depths: &depths,
        };
        let mut p: SurfacePipeline<'_, 1024, 8, 4, 4> =
            SurfacePipeline::new(calib, map, 0).unwrap();
        let mut index = 0;
        let mut run = |finger_mm: u16, frames: u32| {
            let px = frame(finger_mm);
            let f = DepthFrame::new_checked(&px, W, H, usize::from(W), 1.0).unwrap();
            let mut all: Vec<TouchEvent, 64> = Vec::new();
            for _ in 0..frames {
                let info = FrameInfo {
                    index,
                    t_us: u64::from(index) * 33_333,
                };
                index += 1;
                let mut events: Vec<TouchEvent, 8> = Vec::new();
                p.process(&f, info, &mut events).unwrap();
                for e in &events {
                    all.push(*e).unwrap();
                }
            }
            all
        };
        let down = run(15, 10);
        assert_eq!(down[0].phase, Phase::Start, "{down:?}");
        assert!(down.iter().skip(1).all(|e| e.phase == Phase::Move));
        // Lifted 25 mm: the touch ends on the next frame (one lost from
        // sight would coast); it does not follow the hovering finger.
        let lifted = run(40, 30);
        let end = lifted.iter().position(|e| e.phase == Phase::End);
        assert_eq!(end, Some(1), "{lifted:?}");
        assert_eq!(lifted.iter().filter(|e| e.phase == Phase::End).count(), 1);
        assert!(lifted.iter().all(|e| e.height_mm < 7.0), "{lifted:?}");
        // Hovering at the leave margin, after no touch: nothing starts.
        assert_eq!(run(21, 30), []);
    }

    #[test]
    fn a_tip_cut_off_from_its_finger_by_a_depth_jump_is_one_touching_fingertip() {
        let calib = calibration();
        let (bands, depths, _) = filled_map(&calib);
        let mut d = detector(calib, &bands, &depths);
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

    /// Detections of one frame.
    fn detect_frame(
        d: &mut SurfaceDetector<'_, 1024, 8, 4>,
        px: &[u16; N],
    ) -> (Vec<Detection, 8>, FrameStats) {
        let f = DepthFrame::new_checked(px, W, H, usize::from(W), 1.0).unwrap();
        let mut out: Vec<Detection, 8> = Vec::new();
        let mut stats = FrameStats::default();
        d.detect(&f, &mut out, &mut stats).unwrap();
        (out, stats)
    }

    /// Sets the pixels of rows `ys` and columns `xs` to `depth`.
    fn fill(
        px: &mut [u16; N],
        ys: core::ops::Range<usize>,
        xs: core::ops::Range<usize>,
        depth: u16,
    ) {
        for y in ys {
            for x in xs.clone() {
                px[y * usize::from(W) + x] = depth;
            }
        }
    }

    #[test]
    fn a_fingertip_seen_past_the_finger_in_front_in_a_few_pixels_touches() {
        let calib = calibration();
        let (bands, depths, _) = filled_map(&calib);
        let mut d = detector(calib, &bands, &depths);
        // A hand 40 mm up hides all of a touching finger but a sliver of
        // its tip, 2 x 4 pixels 10 mm up: two samples, no hand.
        let mut px = [1000u16; N];
        fill(&mut px, 10..40, 10..30, 960);
        fill(&mut px, 20..24, 30..32, 990);
        let (out, stats) = detect_frame(&mut d, &px);
        let touches: Vec<&Detection, 8> = out.iter().filter(|c| c.touching).collect();
        assert_eq!(touches.len(), 1, "{out:?} {stats:?}");
        assert!(stats.rejected_small > 0, "{stats:?}");
        // Columns 30..32 are x = -3..0 mm; rows 20..24 y = 0..6 mm.
        assert!(
            (touches[0].x_mm + 1.5).abs() < 3.0 && (touches[0].y_mm - 3.0).abs() < 3.5,
            "{out:?}"
        );
        // A flying pixel at the same place, or a pair of them, is no touch.
        let mut px = [1000u16; N];
        fill(&mut px, 10..40, 10..30, 960);
        fill(&mut px, 20..21, 30..31, 990);
        fill(&mut px, 30..32, 30..31, 990);
        let (out, _) = detect_frame(&mut d, &px);
        assert!(out.iter().all(|c| !c.touching), "{out:?}");
    }

    #[test]
    fn a_touching_tip_that_sinks_behind_the_finger_in_front_keeps_touching() {
        let calib = calibration();
        let (bands, depths, _) = filled_map(&calib);
        // The sliver of the test above, then only 2 pixels of it.
        let mut sliver = [1000u16; N];
        fill(&mut sliver, 10..40, 10..30, 960);
        fill(&mut sliver, 20..24, 30..32, 990);
        let mut thin = [1000u16; N];
        fill(&mut thin, 10..40, 10..30, 960);
        fill(&mut thin, 21..23, 30..31, 990);
        let mut d = detector(calib.clone(), &bands, &depths);
        let (out, _) = detect_frame(&mut d, &sliver);
        assert_eq!(out.iter().filter(|c| c.touching).count(), 1, "{out:?}");
        let (out, _) = detect_frame(&mut d, &thin);
        assert_eq!(out.iter().filter(|c| c.touching).count(), 1, "{out:?}");
        // Two pixels where nothing touched before are no touch.
        let mut fresh = detector(calib, &bands, &depths);
        let (out, _) = detect_frame(&mut fresh, &thin);
        assert!(out.iter().all(|c| !c.touching), "{out:?}");
    }

    #[test]
    fn a_steep_finger_touches_by_its_tip_not_by_the_mean_of_its_lowest_pixels() {
        let calib = calibration();
        let (bands, depths, _) = filled_map(&calib);
        let mut d = detector(calib, &bands, &depths);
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
    fn the_drop_to_a_tip_is_its_slope_when_its_pixels_lie_on_a_line_and_none_when_they_scatter() {
        let dir = Vector2::new(0.0, 1.0);
        // Eight pixels 2 mm apart along the finger, the last at its end.
        let at = |k: usize, h: f32| (h, Vector3::new(0.0, 2.0 * k as f32, h));
        let mean = |p: &[(f32, Vector3<f32>)]| {
            let m = p.len() as f32;
            let (h, q) = p
                .iter()
                .fold((0.0, Vector3::zeros()), |(h, q), (hk, qk)| (h + hk, q + qk));
            (h / m, q / m)
        };
        // On a line falling 3 mm a mm: 3 times the 7 mm from their mean to the end.
        let line: Vec<_, 8> = (0..8).map(|k| at(k, 40.0 - 3.0 * 2.0 * k as f32)).collect();
        let (h, q) = mean(&line);
        assert!((drop_to_end(&line, h, q, dir) - 21.0).abs() < 0.01);
        // Heights alternating ±3 mm about 20, lower on the last: a slope of
        // 0.14 by chance, well inside its standard error.
        let scatter: Vec<_, 8> = (0..8)
            .map(|k| at(k, if k % 2 == 0 { 23.0 } else { 17.0 }))
            .collect();
        let (h, q) = mean(&scatter);
        assert_eq!(drop_to_end(&scatter, h, q, dir), 0.0);
    }

    #[test]
    fn noise_specks_and_wrong_sizes_are_not_fingers() {
        let calib = calibration();
        let (bands, depths, _) = filled_map(&calib);
        let wrong = [Band::EMPTY; S - 1];
        assert_eq!(
            SurfaceDetector::<'_, 1024, 8, 4>::new(
                calib.clone(),
                SurfaceMap {
                    bands: &wrong[..],
                    depths: &depths
                },
                0
            )
            .err(),
            Some(MapError::BufferSize)
        );
        let mut d: SurfaceDetector<'_, 1024, 8, 4> = SurfaceDetector::new(
            calib,
            SurfaceMap {
                bands: &bands,
                depths: &depths,
            },
            0,
        )
        .unwrap();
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
