//! Lateral calibration (TR-459 §3.1): plane P by RANSAC over the lowest
//! points of the fingertips traced over the surface, {R, t} from P, H by
//! normalised DLT from the target touches, Q as the hull of every contact.
//!
//! Two passes over the recording: the first, with a rough "camera is level"
//! frame, finds the fingertips and the plane; the second, in the fitted
//! surface frame, measures the targets and the workspace.

use nalgebra::{Vector2, Vector3};
use omnisurf_core::blob::{BlobThresholds, Verdict};
use omnisurf_core::calib::{LateralCalibration, MaskedPlace};
use omnisurf_core::config::MAX_MASKED_PLACES;
use omnisurf_core::frame::DepthFrame;
use omnisurf_core::geometry::{Homography, Polygon, RigidTransform};
use omnisurf_core::nalgebra::Matrix3;
use omnisurf_core::pipeline::LateralDetector;
use omnisurf_core::stats::FrameStats;
use omnisurf_core::tracker::{Detection, TrackerConfig};
use omnisurf_core::zone::ZoneSpec;
use omnisurf_replay::Target;

use crate::error::{fail, CalibrateError};
use crate::fit::median;

use crate::calib_file::{CalibrationFile, PlaneSection, SensorCalibration};
use crate::fit::{self, RansacOptions};
use crate::targets::{fit_targets, places_seen_in, workspace_polygon, Hold, TargetTouch};
use omnisurf_frames::Frames;

/// What the operator chooses; everything else is measured.
#[derive(Debug, Clone, PartialEq)]
pub struct LateralOptions {
    /// Two image points on L.
    pub horizon: [(f32, f32); 2],
    /// τh.
    pub zone_rows: u16,
    /// τa, τc, mm.
    pub depth_range_mm: (f32, f32),
    /// Height band of zone points above P, mm.
    pub band_mm: (f32, f32),
    /// τd, mm.
    pub merge_distance_mm: f32,
    /// Blob thresholds.
    pub blobs: BlobThresholds,
    /// Tracker settings.
    pub tracker: TrackerConfig,
    /// Q given by the operator, in display coordinates; else the hull of the contacts.
    pub workspace_uv: Option<Vec<(f32, f32)>>,
    /// How far the hull is grown beyond the contacts, mm.
    pub workspace_margin_mm: f32,
}

impl Default for LateralOptions {
    fn default() -> Self {
        Self {
            horizon: [(0.0, 0.0), (1.0, 0.0)],
            zone_rows: 24,
            depth_range_mm: (500.0, 2000.0),
            band_mm: (-10.0, 25.0),
            merge_distance_mm: 15.0,
            blobs: BlobThresholds::default(),
            tracker: TrackerConfig::default(),
            workspace_uv: None,
            workspace_margin_mm: 30.0,
        }
    }
}

/// What the calibration measured, for the operator.
#[derive(Debug, Clone, PartialEq)]
pub struct LateralReport {
    /// Fingertip bottoms gathered for the plane.
    pub plane_samples: usize,
    /// Of which RANSAC inliers.
    pub plane_inliers: usize,
    /// Shift of P along its normal that put the touches at height 0, mm.
    pub height_offset_mm: f32,
    /// Targets seen and used for H.
    pub targets_used: usize,
    /// Targets in the file.
    pub targets_given: usize,
    /// RMS error of H over the targets, display pixels.
    pub homography_rms_px: f32,
    /// Contacts behind the workspace hull.
    pub workspace_contacts: usize,
    /// Vertices of Q.
    pub workspace_vertices: usize,
    /// What was seen of each target's touch.
    pub touches: Vec<TargetTouch>,
}

/// Radius of a masked place around a thing lying in the zone, mm: the
/// places its blob was seen at lie within 15 mm of it; 10 more for its
/// edge.
const MASKED_RADIUS_MM: f32 = 25.0;

/// Index of the frame's target, if it lies in one's frame range.
fn target_of(targets: &[Target], frame: u32) -> Option<usize> {
    targets
        .iter()
        .position(|t| frame >= t.frame_start && frame <= t.frame_end)
}

/// Finds P, {R, t}, H and Q from a calibration recording.
pub fn calibrate_lateral(
    frames: &mut dyn Frames,
    targets: &[Target],
    options: &LateralOptions,
) -> Result<(LateralCalibration, PlaneSection, LateralReport), CalibrateError> {
    let camera = frames.camera().clone();
    let intrinsics = camera.intrinsics;
    let unbounded = 1.0e7;
    let everywhere = [
        Vector2::new(-unbounded, -unbounded),
        Vector2::new(unbounded, -unbounded),
        Vector2::new(unbounded, unbounded),
        Vector2::new(-unbounded, unbounded),
    ];
    let any_height = BlobThresholds {
        touch_height_mm: f32::MAX,
        release_height_mm: f32::MAX,
        ..options.blobs
    };
    let unit = Homography::new_checked(Matrix3::identity()).map_err(fail("setup"))?;
    let workspace = Polygon::new_checked(&everywhere).map_err(fail("setup"))?;
    let zone = |band: (f32, f32)| ZoneSpec {
        line: options.horizon,
        rows: options.zone_rows,
        min_depth_mm: options.depth_range_mm.0,
        max_depth_mm: options.depth_range_mm.1,
        band_low_mm: band.0,
        band_high_mm: band.1,
    };
    // A lateral camera is roughly level: camera x, z span the surface and -y points up.
    let level = RigidTransform::new_checked(
        Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0),
        Vector3::zeros(),
    )
    .map_err(fail("setup"))?;
    let rough = LateralCalibration {
        intrinsics,
        zone: zone((-unbounded, unbounded)),
        to_surface: level,
        homography: unit,
        workspace: workspace.clone(),
        merge_distance_mm: options.merge_distance_mm,
        blobs: any_height,
        tracker: options.tracker,
        masked: heapless::Vec::new(),
    };

    // Pass 1: the lowest point of the fingertip touching the surface, half a
    // row lower, is a sample of P. Of the blobs in a frame only the lowest one
    // (in the rough frame) counts: the hand's other fingers and the thumb are
    // finger-sized blobs too, but they are higher up. Blobs wider than a
    // fingertip count too: a thick zone joins the fingertip to its hand. A
    // thing lying on the surface in the zone is lower than any finger, and
    // stays: it is left out (`things_that_stay`).
    let mut detector: Box<LateralDetector> =
        Box::new(LateralDetector::new(rough.clone(), 0).map_err(fail("zone"))?);
    // Each frame's blob bottoms: (height in the rough frame, camera point).
    let mut per_frame: Vec<Vec<(f32, Vector3<f64>)>> = Vec::new();
    for_each_frame(frames, &mut detector, |det, _frame| {
        let fingertip = |label: u16| {
            det.points()
                .iter()
                .zip(det.labels())
                .filter(move |(_, &l)| l == label)
                .map(|(p, _)| p)
        };
        let lowest_of_each = det
            .blobs()
            .iter()
            .filter(|b| matches!(b.verdict, Verdict::Contact | Verdict::Wide))
            .filter_map(|b| fingertip(b.label).min_by(|p, q| p.surface.z.total_cmp(&q.surface.z)))
            .map(|p| {
                let q = intrinsics.deproject(f32::from(p.col), f32::from(p.row) + 0.5, p.depth_mm);
                (p.surface.z, q.cast::<f64>())
            });
        per_frame.push(lowest_of_each.collect());
    });
    let points: Vec<Vec<Vector3<f64>>> = per_frame
        .iter()
        .map(|tips| tips.iter().map(|(_, q)| *q).collect())
        .collect();
    let staying = things_that_stay(&points);
    let samples: Vec<Vector3<f64>> = per_frame
        .iter()
        .filter_map(|tips| {
            tips.iter()
                .filter(|(_, q)| staying.iter().all(|s| (q - s).norm() > SAME_THING_MM))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|(_, q)| *q)
        })
        .collect();
    let ransac = RansacOptions {
        threshold_mm: 4.0,
        iterations: 500,
        min_inlier_fraction: 0.3,
        seed: 0x0C0FFEE,
    };
    if samples.len() < 3 {
        return Err(fail("plane fit")(format!(
            "a fingertip was seen in the zone ({} rows above L from ({:.0}, {:.0}) to ({:.0}, {:.0}), \
             depths {:.0}-{:.0} mm) in {} frames, at least 3 are needed: give --horizon on the \
             image line where the touches nearest the camera appear, or check --depth-range",
            options.zone_rows,
            options.horizon[0].0,
            options.horizon[0].1,
            options.horizon[1].0,
            options.horizon[1].1,
            options.depth_range_mm.0,
            options.depth_range_mm.1,
            samples.len()
        )));
    }
    let (plane, inliers) = fit::fit_plane_ransac(&samples, &ransac).map_err(|e| {
        let (lo, hi) = samples.iter().fold(
            (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN)),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        );
        fail("plane fit")(format!(
            "{e}: the {} fingertips seen in the zone span {:.0} x {:.0} mm across and along \
             the view; touch the targets over the whole area, or check --horizon and \
             --depth-range",
            samples.len(),
            hi.x - lo.x,
            hi.z - lo.z
        ))
    })?;
    let mut to_surface = fit::surface_frame(&plane).map_err(fail("surface frame"))?;

    // Pass 2: in the surface frame, the targets' contact points and every contact.
    let measure = |to_surface: RigidTransform| LateralCalibration {
        to_surface,
        zone: zone(options.band_mm),
        ..rough.clone()
    };
    let mut detector: Box<LateralDetector> =
        Box::new(LateralDetector::new(measure(to_surface), 0).map_err(fail("zone"))?);
    let mut per_target: Vec<Hold> = vec![Vec::new(); targets.len()];
    let mut contacts: Vec<Vector2<f64>> = Vec::new();
    for_each_frame(frames, &mut detector, |det, frame| {
        let touching = det.blobs().iter().filter(|b| b.verdict == Verdict::Contact);
        // The fingertip touching the target is the lowest one in view.
        if let Some(b) = touching
            .clone()
            .min_by(|a, b| a.bottom_mm.total_cmp(&b.bottom_mm))
        {
            contacts.push(b.contact.cast::<f64>());
        }
        // Every frame of a hold but its first and last (the finger settling
        // or leaving); which contact is the touch, its place tells.
        if let Some(t) = target_of(targets, frame) {
            if frame > targets[t].frame_start && frame < targets[t].frame_end {
                per_target[t].push(touching.map(|b| (b.contact, b.bottom_mm)).collect());
            }
        }
    });
    let fitted = fit_targets(targets, &per_target, Vec::new())?;
    let kept: Vec<&TargetTouch> = fitted.kept().collect();

    // The touches define height zero: shift P by their median bottom height.
    let mut bottoms: Vec<f32> = kept.iter().map(|t| t.value_mm).collect();
    let height_offset_mm = median(&mut bottoms).unwrap_or(0.0);
    to_surface.translation.z -= height_offset_mm;
    let homography =
        Homography::new_checked(fitted.homography.cast::<f32>()).map_err(fail("homography"))?;
    let targets_used = kept.len();

    let workspace = workspace_polygon(
        &homography,
        options.workspace_uv.as_deref(),
        &contacts,
        options.workspace_margin_mm,
    )?;

    let calib = LateralCalibration {
        intrinsics,
        zone: zone(options.band_mm),
        to_surface,
        homography,
        workspace,
        merge_distance_mm: options.merge_distance_mm,
        blobs: options.blobs,
        tracker: options.tracker,
        masked: fitted
            .fixed
            .iter()
            .take(MAX_MASKED_PLACES)
            .map(|p| MaskedPlace {
                x_mm: p.x,
                y_mm: p.y,
                radius_mm: MASKED_RADIUS_MM,
            })
            .collect(),
    };
    calib.clone().new_checked().map_err(fail("check"))?;
    let plane_section = PlaneSection {
        normal: [
            plane.normal.x as f32,
            plane.normal.y as f32,
            plane.normal.z as f32,
        ],
        offset_mm: plane.offset as f32,
        inliers: inliers as u32,
    };
    let report = LateralReport {
        plane_samples: samples.len(),
        plane_inliers: inliers,
        height_offset_mm,
        targets_used,
        targets_given: targets.len(),
        homography_rms_px: fitted.rms as f32,
        workspace_contacts: contacts.len(),
        workspace_vertices: calib.workspace.vertices().len(),
        touches: fitted.touches,
    };
    Ok((calib, plane_section, report))
}

/// Points within this distance of each other (mm) are one place of a thing
/// that stays.
const SAME_THING_MM: f64 = 15.0;

/// Places where a fingertip-like blob is seen in more than half of the
/// frames read (`per_frame`, each frame's blob bottoms, camera frame): a
/// thing lying on the surface (a box, a cable) or its edge, not a finger,
/// which moves on and holds each target for a small share of the session.
fn things_that_stay(per_frame: &[Vec<Vector3<f64>>]) -> Vec<Vector3<f64>> {
    places_seen_in(per_frame, SAME_THING_MM, per_frame.len() / 2 + 1)
}

impl CalibrationFile {
    /// The file of one lateral sensor (id 0) with its figures from
    /// `report`: what `omnisurf calibrate`, the console's guided
    /// calibration and the demo write from the same fit.
    pub fn of_lateral(
        calib: &LateralCalibration,
        plane: PlaneSection,
        report: &LateralReport,
        depth_unit_mm: f32,
    ) -> Self {
        let sensor = SensorCalibration::from_core(
            0,
            depth_unit_mm,
            calib,
            plane,
            report.homography_rms_px,
            report.targets_used as u32,
        );
        Self::of_sensor(sensor)
    }
}

/// Runs the detector over every frame and hands it to `visit` after each.
fn for_each_frame(
    frames: &mut dyn Frames,
    detector: &mut LateralDetector,
    mut visit: impl FnMut(&LateralDetector, u32),
) {
    let camera = frames.camera().clone();
    let mut buf = Vec::new();
    for i in 0..frames.len() {
        // A frame that cannot be read is left out; the calibration is made from the rest.
        let Ok(info) = frames.read(i, &mut buf) else {
            continue;
        };
        let Ok(frame) = DepthFrame::new_checked(
            &buf,
            camera.intrinsics.width,
            camera.intrinsics.height,
            usize::from(camera.intrinsics.width),
            camera.depth_unit_mm,
        ) else {
            continue;
        };
        let mut contacts: heapless::Vec<Detection, 32> = heapless::Vec::new();
        let mut stats = FrameStats::default();
        if detector.detect(&frame, &mut contacts, &mut stats).is_ok() {
            visit(detector, info.index);
        }
    }
}

/// A proposed zone: L and τh, read off a calibration recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HorizonProposal {
    /// Two image points on L.
    pub line: [(f32, f32); 2],
    /// τh: rows above L that reach the farthest fingertip bottoms.
    pub rows: u16,
    /// Fingertip bottoms the proposal rests on.
    pub samples: usize,
}

/// Vertical run of in-range pixels that marks a fingertip, not a stray reading.
const TIP_RUN: usize = 4;
/// Column bins across the image for the lower envelope.
const ENVELOPE_BINS: usize = 16;
/// Rows of finger kept above the farthest fingertip bottom.
const FINGER_ROWS: f32 = 6.0;

/// Proposes L when the operator gives none: in a calibration recording the
/// fingertip touches everywhere, so the lowest image rows that fingertips
/// reach, across the image, lie on the line where touches nearest the camera
/// appear. L is fitted to the lower envelope of each frame's lowest fingertip
/// pixel (depth in range, with `TIP_RUN` in-range pixels above it, none of
/// them in range in most frames, and one in the frames before and after),
/// and τh reaches the highest of those bottoms plus a few rows of finger.
pub fn propose_horizon(
    frames: &mut dyn Frames,
    depth_range_mm: (f32, f32),
) -> Result<HorizonProposal, CalibrateError> {
    let camera = frames.camera().clone();
    let (w, h) = (
        usize::from(camera.intrinsics.width),
        usize::from(camera.intrinsics.height),
    );
    let unit = camera.depth_unit_mm;
    let in_range = |d: u16| {
        let mm = f32::from(d) * unit;
        d != 0 && mm >= depth_range_mm.0 && mm <= depth_range_mm.1
    };
    // Pixels in range in most frames are things that stay (an object on
    // the table, its edge, a wall in range), not fingers, which move on.
    let mut in_range_frames = vec![0u32; w * h];
    let mut read = 0u32;
    let mut buf = Vec::new();
    for i in 0..frames.len() {
        if frames.read(i, &mut buf).is_err() || buf.len() < w * h {
            continue;
        }
        read += 1;
        for (n, &d) in in_range_frames.iter_mut().zip(&buf) {
            *n += u32::from(in_range(d));
        }
    }
    let moving: Vec<bool> = in_range_frames.iter().map(|&n| 2 * n <= read).collect();
    // Each frame's fingertip pixels: the bottom of a vertical run of
    // `TIP_RUN` in-range pixels of what moves.
    let tips_of = |buf: &[u16]| -> Vec<bool> {
        let mut run = vec![0u8; w];
        let mut tips = vec![false; w * h];
        for (row, tips_row) in tips.chunks_exact_mut(w).enumerate() {
            for (col, (r, tip)) in run.iter_mut().zip(tips_row.iter_mut()).enumerate() {
                let i = row * w + col;
                let ok = moving.get(i).copied().unwrap_or(false)
                    && buf.get(i).copied().is_some_and(in_range);
                *r = if ok { r.saturating_add(1) } else { 0 };
                *tip = usize::from(*r) >= TIP_RUN;
            }
        }
        tips
    };
    // A frame's bottom is its lowest fingertip pixel that is one in the
    // frames before and after it too (within a pixel): a finger stays, where
    // the speckle of a surface seen at a grazing angle, in range now and then
    // and lower in the image than any fingertip, does not.
    let near = |tips: &[bool], row: usize, col: usize| {
        (row.saturating_sub(1)..=(row + 1).min(h - 1)).any(|r| {
            (col.saturating_sub(1)..=(col + 1).min(w - 1))
                .any(|c| tips.get(r * w + c).copied().unwrap_or(false))
        })
    };
    let mut bottoms: Vec<(f32, f32)> = Vec::new();
    let mut window: [Option<Vec<bool>>; 3] = [None, None, None];
    for i in 0..=frames.len() {
        let next = (i < frames.len())
            .then(|| frames.read(i, &mut buf).ok())
            .flatten()
            .filter(|_| buf.len() >= w * h)
            .map(|_| tips_of(&buf));
        window.rotate_left(1);
        window[2] = next;
        let [Some(before), Some(now), Some(after)] = &window else {
            continue;
        };
        let lowest = (0..h).rev().find_map(|row| {
            (0..w)
                .find(|&col| now[row * w + col] && near(before, row, col) && near(after, row, col))
                .map(|col| (col as f32, row as f32))
        });
        bottoms.extend(lowest);
    }
    let fail = fail("horizon proposal");
    if bottoms.len() < 2 * ENVELOPE_BINS {
        return Err(fail(format!(
            "only {} fingertip bottoms found in the depth range; give --horizon",
            bottoms.len()
        )));
    }
    // Lower envelope: the lowest bottom in each column bin.
    let bin_width = w as f32 / ENVELOPE_BINS as f32;
    let mut envelope: Vec<Option<(f32, f32)>> = vec![None; ENVELOPE_BINS];
    for &(col, row) in &bottoms {
        let bin = ((col / bin_width) as usize).min(ENVELOPE_BINS - 1);
        if envelope[bin].is_none_or(|(_, r)| row > r) {
            envelope[bin] = Some((col, row));
        }
    }
    let points: Vec<(f32, f32)> = envelope.into_iter().flatten().collect();
    if points.len() < 2 {
        return Err(fail(
            "fingertips were seen in fewer than two parts of the image; give --horizon".into(),
        ));
    }
    // Slope by least squares on the envelope, then lowered so every bottom lies on or above L.
    let n = points.len() as f32;
    let (mx, my) = (
        points.iter().map(|p| p.0).sum::<f32>() / n,
        points.iter().map(|p| p.1).sum::<f32>() / n,
    );
    let sxx: f32 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let slope = if sxx > 0.0 {
        points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f32>() / sxx
    } else {
        0.0
    };
    let line_at = |col: f32, offset: f32| my + slope * (col - mx) + offset;
    let offset = bottoms
        .iter()
        .map(|&(c, r)| r - line_at(c, 0.0))
        .fold(f32::MIN, f32::max);
    // Most bottoms are touches; the highest few are fingers on their way down
    // or up, so the zone reaches the 95th percentile of their heights above L.
    let mut above: Vec<f32> = bottoms
        .iter()
        .map(|&(c, r)| line_at(c, offset) - r)
        .collect();
    above.sort_by(f32::total_cmp);
    let reach = above.get(above.len() * 95 / 100).copied().unwrap_or(0.0);
    let last = (w - 1) as f32;
    Ok(HorizonProposal {
        line: [(0.0, line_at(0.0, offset)), (last, line_at(last, offset))],
        rows: (reach + FINGER_ROWS).ceil().clamp(1.0, h as f32) as u16,
        samples: bottoms.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thing_seen_in_most_frames_stays_and_a_finger_that_moves_on_does_not() {
        let thing = Vector3::new(-510.0, 27.0, 960.0);
        // 40 frames: the thing (its bottom read a few mm apart) in all, a
        // finger holding each of four places for 10 frames.
        let per_frame: Vec<Vec<Vector3<f64>>> = (0..40)
            .map(|i| {
                let jitter = Vector3::new(f64::from(i % 3), 0.0, f64::from(i % 5));
                let finger = Vector3::new(100.0 * f64::from(i / 10), 30.0, 800.0);
                vec![thing + jitter, finger]
            })
            .collect();
        let staying = things_that_stay(&per_frame);
        assert_eq!(staying.len(), 1, "{staying:?}");
        assert!((staying[0] - thing).norm() < SAME_THING_MM);
        // Without the thing, nothing stays.
        let fingers: Vec<Vec<Vector3<f64>>> = per_frame.iter().map(|f| vec![f[1]]).collect();
        assert!(things_that_stay(&fingers).is_empty());
    }
}
