//! A fingertip's lowest part: read from every image pixel around its end
//! sample, and followed along the finger to where its pixels end.

use core::num::NonZeroU16;

use heapless::Vec;
use nalgebra::{Vector2, Vector3};

use crate::frame::DepthFrame;
use crate::surface::{Band, Grid, SurfaceDepth};
use crate::tuning::{
    DROP_SIGMAS, FRAGMENT_DEPTH_MM, FRAGMENT_REACH, GROW_FROM_MM, GROW_REACH_PX, GROW_SHARE,
    GROW_SWEEPS, LOW_POINTS, MAX_SLOPE, REFINE_SAMPLES,
};
use crate::zone::ZonePoint;

use super::detector::{LowPart, SurfaceDetector};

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
        let mut lowest = Lowest::default();
        let centre = g.pixel(end.col, end.level);
        let mut grown = Grown::new(centre, self.bottom_mm(end, unit));
        for_window(g, frame, centre, reach, |x, y, d, i| {
            let (Some(band), Some(s)) = (self.map.bands.get(i), self.map.depths.get(i)) else {
                return;
            };
            if !band.contains(d) {
                if grown.is_active() && below_band(band, s, d, unit) {
                    grown.mark_low(x, y);
                }
                return;
            }
            let depth_mm = f32::from(d) * unit;
            let height = (s.depth_mm - depth_mm) * s.height_per_mm;
            if !lowest.takes(height) && !grown.is_active() {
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
            grown.mark_seed(x, y);
            lowest.offer(height, point);
        });
        // The finger below the band's bottom: where the noise puts the band
        // high above the surface, a touching tip's top lies under it; the
        // pixels between `GROW_SHARE` of the bottom and the bottom that
        // touch the tip's own pixels are the rest of it.
        if grown.grow() {
            for_window(g, frame, centre, GROW_REACH_PX, |x, y, d, i| {
                let Some(s) = self.map.depths.get(i) else {
                    return;
                };
                if !grown.is_grown(x, y) {
                    return;
                }
                let depth_mm = f32::from(d) * unit;
                let height = (s.depth_mm - depth_mm) * s.height_per_mm;
                if !lowest.takes(height) {
                    return;
                }
                let cam = self
                    .calib
                    .intrinsics
                    .deproject(f32::from(x), f32::from(y), depth_mm);
                lowest.offer(height, self.calib.to_surface.apply(&cam));
            });
        }
        let lowest = lowest.points;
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

    /// Height of the band's bottom above the surface at sample `p`, mm.
    fn bottom_mm(&self, p: &ZonePoint, unit: f32) -> f32 {
        let i = usize::from(p.level) * usize::from(self.grid.cols) + usize::from(p.col);
        match (self.map.bands.get(i), self.map.depths.get(i)) {
            (Some(band), Some(s)) => band_bottom_mm(band, s, unit),
            _ => 0.0,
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

/// Height above the surface of the far end of `band` (its bottom), mm.
fn band_bottom_mm(band: &Band, s: &SurfaceDepth, unit: f32) -> f32 {
    if band.is_empty() {
        return 0.0;
    }
    let far = f32::from(band.near.saturating_add(band.span - 1)) * unit;
    (s.depth_mm - far) * s.height_per_mm
}

/// Whether raw depth `d` lies under `band` but no lower than
/// [`GROW_SHARE`] of its bottom, where that bottom is at least
/// [`GROW_FROM_MM`] above the surface: low enough to be the part of a
/// finger the band leaves out, not the surface's own noise.
fn below_band(band: &Band, s: &SurfaceDepth, d: u16, unit: f32) -> bool {
    if d == 0 || band.is_empty() || d < band.near.saturating_add(band.span) {
        return false;
    }
    let bottom = band_bottom_mm(band, s, unit);
    let height = (s.depth_mm - f32::from(d) * unit) * s.height_per_mm;
    bottom >= GROW_FROM_MM && height >= GROW_SHARE * bottom
}

/// The [`LOW_POINTS`] lowest pixels offered, as (height, point).
#[derive(Debug, Default)]
struct Lowest {
    points: Vec<(f32, Vector3<f32>), LOW_POINTS>,
    /// The highest kept (index, height): once full only a lower one
    /// enters, so the others need not be deprojected.
    highest: Option<(usize, f32)>,
}

impl Lowest {
    /// Whether a pixel this high would be kept.
    fn takes(&self, height: f32) -> bool {
        self.points.len() < LOW_POINTS || self.highest.is_some_and(|(_, h)| height < h)
    }

    fn offer(&mut self, height: f32, point: Vector3<f32>) {
        if !self.takes(height) {
            return;
        }
        if self.points.len() == LOW_POINTS {
            if let Some(slot) = self.highest.and_then(|(k, _)| self.points.get_mut(k)) {
                *slot = (height, point);
            }
        } else {
            let _ = self.points.push((height, point));
        }
        // Only a full set turns pixels away: find its highest then.
        if self.points.len() < LOW_POINTS {
            return;
        }
        self.highest = self
            .points
            .iter()
            .enumerate()
            .max_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
            .map(|(k, p)| (k, p.0));
    }
}

/// Side of the square window a finger is followed below the band in.
const GROW_SIDE: usize = 2 * GROW_REACH_PX as usize + 1;
const GROW_WORDS: usize = (GROW_SIDE * GROW_SIDE).div_ceil(64);

/// The pixels around a tip's end that follow its finger below the band:
/// its own pixels (seeds), those just under the band (low), and the low
/// ones 8-connected to the seeds through others (grown).
struct Grown {
    origin: (u16, u16),
    active: bool,
    seed: [u64; GROW_WORDS],
    low: [u64; GROW_WORDS],
    grown: [u64; GROW_WORDS],
}

impl Grown {
    /// Around pixel `centre`, where the band's bottom is `bottom_mm` up:
    /// inactive where it is low enough to show a touching tip.
    fn new((cx, cy): (u16, u16), bottom_mm: f32) -> Self {
        Self {
            origin: (
                cx.saturating_sub(GROW_REACH_PX),
                cy.saturating_sub(GROW_REACH_PX),
            ),
            active: bottom_mm >= GROW_FROM_MM,
            seed: [0; GROW_WORDS],
            low: [0; GROW_WORDS],
            grown: [0; GROW_WORDS],
        }
    }

    fn is_active(&self) -> bool {
        self.active
    }

    fn at(&self, x: u16, y: u16) -> Option<usize> {
        let dx = usize::from(x.checked_sub(self.origin.0)?);
        let dy = usize::from(y.checked_sub(self.origin.1)?);
        (dx < GROW_SIDE && dy < GROW_SIDE).then_some(dy * GROW_SIDE + dx)
    }

    fn mark_seed(&mut self, x: u16, y: u16) {
        if let Some(k) = self.at(x, y) {
            set(&mut self.seed, k);
        }
    }

    fn mark_low(&mut self, x: u16, y: u16) {
        if let Some(k) = self.at(x, y) {
            set(&mut self.low, k);
        }
    }

    fn is_grown(&self, x: u16, y: u16) -> bool {
        self.at(x, y).is_some_and(|k| get(&self.grown, k))
    }

    /// Grows the seeds into the low pixels, sweeping the window forwards
    /// and backwards up to [`GROW_SWEEPS`] times; whether any grew.
    fn grow(&mut self) -> bool {
        if !self.active {
            return false;
        }
        let mut any = false;
        for sweep in 0..GROW_SWEEPS {
            let mut changed = false;
            for n in 0..GROW_SIDE * GROW_SIDE {
                let k = if sweep % 2 == 0 {
                    n
                } else {
                    GROW_SIDE * GROW_SIDE - 1 - n
                };
                if !get(&self.low, k) || get(&self.grown, k) {
                    continue;
                }
                let (x, y) = ((k % GROW_SIDE) as i32, (k / GROW_SIDE) as i32);
                let touches = (-1..=1).any(|dy| {
                    (-1..=1).any(|dx| {
                        let (nx, ny) = (x + dx, y + dy);
                        let side = GROW_SIDE as i32;
                        (0..side).contains(&nx) && (0..side).contains(&ny) && {
                            let j = (ny * side + nx) as usize;
                            get(&self.seed, j) || get(&self.grown, j)
                        }
                    })
                });
                if touches {
                    set(&mut self.grown, k);
                    changed = true;
                }
            }
            any |= changed;
            if !changed {
                break;
            }
        }
        any
    }
}

fn set(bits: &mut [u64], k: usize) {
    if let Some(w) = bits.get_mut(k / 64) {
        *w |= 1 << (k % 64);
    }
}

fn get(bits: &[u64], k: usize) -> bool {
    bits.get(k / 64).is_some_and(|w| w & (1 << (k % 64)) != 0)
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
    use crate::surface::DepthNoise;
    use crate::surface_pipeline::fixtures::*;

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
    fn a_tip_under_a_noisy_bands_bottom_is_followed_down_its_finger() {
        // σ 5 mm: the band starts 15 mm up, above a touching tip's top.
        let mut calib = calibration();
        calib.noise = DepthNoise {
            a_mm: 5.0,
            b_per_mm: 0.0,
        };
        let m = Mapped::with(calib);
        let mut d = m.detector();
        // The finger's tip 4 mm up, rising 3.6 mm a row: rows 8-11 lie
        // under the band (4 to 14.7 mm), rows 10 and 11 above 2/3 of its
        // bottom.
        let tip_of = |d: &mut SurfaceDetector<'_, 1024, 8, 4>, px: &[u16; N]| {
            detect_frame(d, px);
            assert_eq!(d.fingertips().len(), 1);
            d.fingertips()[0]
        };
        let tip = tip_of(&mut d, &frame(4));
        assert!(tip.distance_mm < 15.0, "{tip:?}");
        // Surface readings next to the finger but below 2/3 of the bottom
        // (7 mm) do not join it: the tip's height is unchanged.
        let mut px = frame(4);
        fill(&mut px, 4..9, 20..44, 993);
        let beside = tip_of(&mut d, &px);
        assert!(
            (beside.distance_mm - tip.distance_mm).abs() < 0.5,
            "{beside:?} {tip:?}"
        );
    }
}
