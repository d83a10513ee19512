//! From components to fingertip contacts: the width filter [τs, τb]
//! (TR-459 §3.2.2), the touch test on the blob's lowest point, and the
//! contact point on P.
//!
//! The width is measured across the line of sight, on the surface plane: the
//! paper projects on one axis perpendicular to the camera's principal axis;
//! taking the line of sight to each blob keeps the width right at the edges
//! of a 58° field of view too.

use heapless::Vec;
use nalgebra::Vector2;

use crate::ccl::Labels;
use crate::zone::ZonePoint;

/// Thresholds of the blob stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlobThresholds {
    /// τs: narrowest fingertip, mm.
    pub min_width_mm: f32,
    /// τb: widest fingertip, mm (palms and objects are wider).
    pub max_width_mm: f32,
    /// Fewest points a fingertip may have.
    pub min_points: u16,
    /// A blob touches when its lowest point is at most this high above P, mm.
    pub touch_height_mm: f32,
    /// A touch that is down stays down while its blob's lowest point is at
    /// most this high, mm (≥ `touch_height_mm`): hysteresis, so that depth
    /// noise on a resting finger does not break the touch.
    pub release_height_mm: f32,
    /// The contact point is the centroid of the points at most this far
    /// above the blob's lowest point, mm (the fingertip, not the finger).
    pub tip_band_mm: f32,
}

impl Default for BlobThresholds {
    fn default() -> Self {
        Self {
            min_width_mm: 8.0,
            max_width_mm: 45.0,
            min_points: 4,
            touch_height_mm: 2.0,
            release_height_mm: 4.0,
            tip_band_mm: 10.0,
        }
    }
}

/// What became of a blob.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Verdict {
    /// A fingertip touching the surface.
    Contact,
    /// Narrower than τs (noise).
    Narrow,
    /// Wider than τb (a palm, an object).
    Wide,
    /// Too few points.
    Small,
    /// A fingertip above the touch height but within the release height:
    /// it can keep a touch down, not start one.
    Near,
    /// A fingertip above the release height.
    Hovering,
}

/// One component, measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blob {
    /// Label of the component in [`Labels`].
    pub label: u16,
    /// Number of points.
    pub points: u16,
    /// Extent across the line of sight, on the surface plane, mm.
    pub width_mm: f32,
    /// Estimated lowest point above P, mm (the fingertip's height).
    pub bottom_mm: f32,
    /// Contact point on P, surface frame, mm.
    pub contact: Vector2<f32>,
    /// Mean depth, mm.
    pub depth_mm: f32,
    /// The decision.
    pub verdict: Verdict,
}

#[derive(Clone, Copy)]
struct Sums {
    count: u16,
    xy: Vector2<f32>,
    depth: f32,
    bottom: f32,
    lowest_z: f32,
    tip_xy: Vector2<f32>,
    tip_count: u16,
    lo: f32,
    hi: f32,
}

const ZERO: Sums = Sums {
    count: 0,
    xy: Vector2::new(0.0, 0.0),
    depth: 0.0,
    bottom: f32::INFINITY,
    lowest_z: f32::INFINITY,
    tip_xy: Vector2::new(0.0, 0.0),
    tip_count: 0,
    lo: f32::INFINITY,
    hi: f32::NEG_INFINITY,
};

/// Measures every component of `points` and decides on each. Components past
/// the capacity of `out` are not measured; their number is returned.
///
/// `camera_xy` is the camera centre projected on P, `row_height_mm_per_mm`
/// how much higher above P the next image row up lies per mm of depth (the
/// lowest point is taken half a row below the lowest pixel, where the
/// silhouette lies on average).
pub fn analyse<const P: usize, const B: usize>(
    points: &[ZonePoint],
    labels: &Labels<P>,
    camera_xy: Vector2<f32>,
    row_height_mm_per_mm: f32,
    thresholds: &BlobThresholds,
    out: &mut Vec<Blob, B>,
) -> u16 {
    out.clear();
    let mut sums = [ZERO; B];
    let kept = |label: u16| usize::from(label) < B;

    // Pass 1: size, centroid, depth and lowest point.
    for (p, &label) in points.iter().zip(labels.as_slice()) {
        if let Some(s) = sums.get_mut(usize::from(label)) {
            s.count = s.count.saturating_add(1);
            s.xy += p.surface.xy();
            s.depth += p.depth_mm;
            let bottom = p.surface.z - 0.5 * row_height_mm_per_mm * p.depth_mm;
            s.bottom = s.bottom.min(bottom);
            s.lowest_z = s.lowest_z.min(p.surface.z);
        }
    }
    // Pass 2: the tip's centroid and the extent across the line of sight.
    let across: [Vector2<f32>; B] = core::array::from_fn(|i| {
        let s = sums.get(i).copied().unwrap_or(ZERO);
        let centroid = s.xy / f32::from(s.count.max(1));
        let sight = centroid - camera_xy;
        let n = sight.norm();
        if n > 0.0 {
            Vector2::new(-sight.y / n, sight.x / n)
        } else {
            Vector2::new(1.0, 0.0)
        }
    });
    for (p, &label) in points.iter().zip(labels.as_slice()) {
        let (Some(s), Some(dir)) = (
            sums.get_mut(usize::from(label)),
            across.get(usize::from(label)),
        ) else {
            continue;
        };
        let offset = p.surface.xy().dot(dir);
        s.lo = s.lo.min(offset);
        s.hi = s.hi.max(offset);
        // Measured from the lowest point itself, so the tip is never empty.
        if p.surface.z - s.lowest_z <= thresholds.tip_band_mm {
            s.tip_xy += p.surface.xy();
            s.tip_count = s.tip_count.saturating_add(1);
        }
    }

    let found = labels.count();
    for (label, s) in (0..found).filter(|&l| kept(l)).zip(sums.iter()) {
        let width_mm = s.hi - s.lo;
        let verdict = if s.count < thresholds.min_points {
            Verdict::Small
        } else if width_mm < thresholds.min_width_mm {
            Verdict::Narrow
        } else if width_mm > thresholds.max_width_mm {
            Verdict::Wide
        } else if s.bottom > thresholds.release_height_mm {
            Verdict::Hovering
        } else if s.bottom > thresholds.touch_height_mm {
            Verdict::Near
        } else {
            Verdict::Contact
        };
        let blob = Blob {
            label,
            points: s.count,
            width_mm,
            bottom_mm: s.bottom,
            contact: s.tip_xy / f32::from(s.tip_count.max(1)),
            depth_mm: s.depth / f32::from(s.count.max(1)),
            verdict,
        };
        let _ = out.push(blob);
    }
    found.saturating_sub(B as u16)
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::ccl;
    use nalgebra::Vector3;

    /// Enough for the largest test zone: 30 columns of 4 levels.
    type Points = Vec<ZonePoint, 128>;

    /// A block of points `cols` wide and `levels` high, 1 m out along +y,
    /// 2 mm apart across and in height, its lowest row at `z0`.
    fn block(cols: u16, levels: u16, z0: f32) -> Points {
        let mut pts = Points::new();
        for level in 0..levels {
            for col in 0..cols {
                let surface =
                    Vector3::new(f32::from(col) * 2.0, 1000.0, z0 + f32::from(level) * 2.0);
                pts.push(ZonePoint {
                    col,
                    level,
                    row: 100 - level,
                    depth_mm: 1000.0,
                    surface,
                })
                .unwrap();
            }
        }
        pts
    }

    fn analysed(pts: &[ZonePoint], thresholds: &BlobThresholds) -> Blob {
        let mut labels = Labels::<256>::new();
        ccl::label(pts, 15.0, &mut labels);
        let mut out: Vec<Blob, 4> = Vec::new();
        assert_eq!(
            analyse(pts, &labels, Vector2::zeros(), 0.0, thresholds, &mut out),
            0
        );
        assert_eq!(out.len(), 1);
        out[0]
    }

    #[test]
    fn width_is_measured_across_the_line_of_sight() {
        // Eight columns 2 mm apart: 14 mm across the line of sight from the origin.
        let b = analysed(&block(8, 4, 0.0), &BlobThresholds::default());
        assert!((b.width_mm - 14.0).abs() < 0.1, "{b:?}");
        assert_eq!(b.verdict, Verdict::Contact);
        assert_eq!(b.points, 32);
        // The contact is the tip's centroid: the points within the tip band of the lowest.
        assert!((b.contact.x - 7.0).abs() < 1e-3 && (b.contact.y - 1000.0).abs() < 1e-3);
    }

    #[test]
    fn verdicts_follow_the_thresholds() {
        let t = BlobThresholds::default();
        assert_eq!(analysed(&block(3, 4, 0.0), &t).verdict, Verdict::Narrow);
        assert_eq!(analysed(&block(30, 4, 0.0), &t).verdict, Verdict::Wide);
        assert_eq!(analysed(&block(8, 4, 3.0), &t).verdict, Verdict::Near);
        assert_eq!(analysed(&block(8, 4, 6.0), &t).verdict, Verdict::Hovering);
        assert_eq!(analysed(&block(2, 1, 0.0), &t).verdict, Verdict::Small);
    }

    #[test]
    fn the_tip_is_never_empty_even_when_half_a_row_exceeds_the_tip_band() {
        // A row 40 mm high at this depth (a very coarse camera) and a 1 mm tip band:
        // the lowest point still belongs to the tip, so the contact is not (0, 0).
        let pts = block(8, 2, 0.0);
        let mut labels = Labels::<64>::new();
        ccl::label(&pts, 15.0, &mut labels);
        let mut out: Vec<Blob, 4> = Vec::new();
        let t = BlobThresholds {
            tip_band_mm: 1.0,
            touch_height_mm: f32::MAX,
            release_height_mm: f32::MAX,
            ..BlobThresholds::default()
        };
        analyse(&pts, &labels, Vector2::zeros(), 0.04, &t, &mut out);
        assert!((out[0].contact.y - 1000.0).abs() < 1e-3, "{:?}", out[0]);
    }

    #[test]
    fn blobs_past_capacity_are_counted_not_measured() {
        let mut pts = block(8, 2, 0.0);
        for p in block(8, 2, 0.0) {
            pts.push(ZonePoint {
                col: p.col + 20,
                surface: p.surface + Vector3::new(500.0, 0.0, 0.0),
                ..p
            })
            .unwrap();
        }
        // (level, col) is unique per point, so an unstable sort is exact.
        pts.sort_unstable_by_key(|p| (p.level, p.col));
        let mut labels = Labels::<64>::new();
        ccl::label(&pts, 15.0, &mut labels);
        let mut out: Vec<Blob, 1> = Vec::new();
        assert_eq!(
            analyse(
                &pts,
                &labels,
                Vector2::zeros(),
                0.0,
                &BlobThresholds::default(),
                &mut out
            ),
            1
        );
        assert_eq!(out.len(), 1);
    }
}
