//! A fingertip's lowest part: read from every image pixel around its end
//! sample, and followed along the finger to where its pixels end.

use core::num::NonZeroU16;

use heapless::Vec;
use nalgebra::{Vector2, Vector3};

use crate::frame::DepthFrame;
use crate::surface::Grid;
use crate::tuning::{
    DROP_SIGMAS, FRAGMENT_DEPTH_MM, FRAGMENT_REACH, LOW_POINTS, MAX_SLOPE, REFINE_SAMPLES,
};
use crate::zone::ZonePoint;

use super::detector::SurfaceDetector;

/// The lowest part of a fingertip: mean height (above the surface map) and
/// mean position (surface frame) of its lowest pixels.
#[derive(Debug, Clone, Copy)]
pub(super) struct LowPart {
    pub(super) height: f32,
    pub(super) point: Vector3<f32>,
}

impl<const P: usize, const B: usize, const Q: usize> SurfaceDetector<'_, P, B, Q> {
    /// Whether at least `need` image pixels around sample `p` are
    /// candidates at nearly its depth.
    pub(super) fn is_patch(&self, frame: &DepthFrame<'_>, p: &ZonePoint, need: usize) -> bool {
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

    /// The lowest part of a fingertip, read from every image pixel around
    /// its end sample (the grid skips the thin crescent a steep finger
    /// shows of its tip): the mean of the [`LOW_POINTS`] lowest candidates
    /// within the merge distance of the tip's samples, followed `along`
    /// the finger to where they end ([`drop_to_end`]).
    pub(super) fn lowest_near_tip(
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

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;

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
}
