//! The band test: which sampled depths of a frame lie in their bands above
//! the surface, read in two passes so that most of the frame is skipped.

use crate::frame::DepthFrame;
use crate::stats::FrameStats;
use crate::surface::Band;
use crate::zone::ZonePoint;

use super::detector::SurfaceDetector;
use super::span::Span;

/// Samples tested at once by the band test. Kept here rather than in
/// [`crate::tuning`]: [`any_candidate`]'s fixed sizes (32 pixels, 16
/// bands) are written for it.
const RUN: usize = 16;

/// What one row of the band test found.
#[derive(Debug, Clone, Copy, Default)]
struct RowCount {
    tested: u32,
    kept: u32,
    dropped: u32,
}

impl<const P: usize, const B: usize, const Q: usize> SurfaceDetector<'_, P, B, Q> {
    /// The sampled depths inside their bands, as points with their heights.
    ///
    /// Reading the frame is most of the per-frame cost, so it is read in two
    /// passes: every other sampled row in full, noting which runs of
    /// [`RUN`] samples hold candidates; then every sampled row in order, but
    /// only the runs of its own and its neighbours' candidates (one run
    /// either side). Every candidate 8-connected to one on a row of the
    /// first pass is found; what lies on the skipped rows alone is a thing
    /// one sample tall, too small to be a hand.
    pub(super) fn candidates(&mut self, frame: &DepthFrame<'_>, stats: &mut FrameStats) {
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

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::surface_pipeline::fixtures::*;
    use heapless::Vec;

    #[test]
    fn the_two_pass_band_test_finds_every_candidate_of_a_blob_two_rows_tall() {
        let m = Mapped::new();
        let mut d = m.detector();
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
            for (i, b) in m.bands.iter().enumerate() {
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
}
