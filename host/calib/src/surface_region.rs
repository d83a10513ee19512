//! The region of the surface in the camera's view: what a surface
//! calibration fits, as opposed to everything the camera sees.
//!
//! A camera over a table also sees the floor past its edges, a wall, and
//! things lying on it. Fitting one smooth surface through all of that fails
//! (the fit cannot reach E) or, worse, bends the surface towards the floor.
//! The empty surface's depth samples are split where depth jumps (an edge of
//! the table, of a box), and the piece kept is the one the user's hand was
//! over while touching the targets: the surface is where the touches were.

use omnisurf_core::camera::Intrinsics;
use omnisurf_core::surface::{BackgroundPixel, DepthNoise};

use omnisurf_picture::Canvas;

/// Pixels between the samples of the region's grid.
pub const REGION_STEP: u16 = 4;

/// A neighbouring sample further in depth than this fraction of its depth
/// (plus a few σ) is across an edge. Steep views need it large: a surface
/// seen 70° from its normal changes depth by 2.7 % of the distance between
/// samples 4 pixels apart; a table's edge over a floor is a jump of tens of
/// percent.
const JUMP_FRACTION: f32 = 0.04;
/// σ of the depth noise allowed on top of [`JUMP_FRACTION`].
const JUMP_SIGMAS: f32 = 4.0;
/// A hand sample is this much nearer than the empty surface, at least.
const HAND_MIN_MM: f32 = 30.0;
/// ... and at most this much: the hand touching, not the arm reaching over
/// the floor past the table's edge.
const HAND_MAX_MM: f32 = 200.0;
/// ... and at least this many σ nearer.
const HAND_SIGMAS: f32 = 8.0;

/// The samples of the surface, on a grid of every [`REGION_STEP`]th pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceRegion {
    /// Grid columns.
    pub cols: usize,
    /// Grid rows.
    pub rows: usize,
    /// One per grid sample, row-major: the sample is on the surface.
    pub inside: Vec<bool>,
    /// Grid samples that read the empty surface.
    pub valid: usize,
    /// Pieces the valid samples fell into.
    pub pieces: usize,
    /// Hand samples over the piece kept / over all pieces.
    pub hand_votes: (usize, usize),
}

impl SurfaceRegion {
    /// Samples in the region.
    pub fn len(&self) -> usize {
        self.inside.iter().filter(|&&b| b).count()
    }

    /// True when no sample is in the region.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether image pixel (x, y) is on a grid sample inside the region.
    pub fn contains_pixel(&self, x: u16, y: u16) -> bool {
        let (c, r) = (usize::from(x / REGION_STEP), usize::from(y / REGION_STEP));
        c < self.cols && r < self.rows && self.inside[r * self.cols + c]
    }
}

impl SurfaceRegion {
    /// The empty surface as grey (near bright), the region tinted green and
    /// what was left out red, at full resolution.
    pub fn picture(&self, k: &Intrinsics, per_pixel: &[BackgroundPixel], min_count: u16) -> Canvas {
        let (w, h) = (u32::from(k.width), u32::from(k.height));
        let read = |b: &BackgroundPixel| b.count >= min_count && b.mean_mm > 0.0;
        let (lo, hi) = per_pixel
            .iter()
            .filter(|b| read(b))
            .fold((f32::MAX, f32::MIN), |(lo, hi), b| {
                (lo.min(b.mean_mm), hi.max(b.mean_mm))
            });
        let mut c = Canvas::new(w, h, [0, 0, 40]);
        for (i, b) in per_pixel.iter().enumerate().take((w * h) as usize) {
            if !read(b) {
                continue;
            }
            let (x, y) = (i as u32 % w, i as u32 / w);
            let t = ((b.mean_mm - lo) / (hi - lo).max(1.0)).clamp(0.0, 1.0);
            let g = 220.0 - 160.0 * t;
            let inside = self.contains_pixel(x as u16, y as u16);
            let tint = if inside {
                [0.6, 1.0, 0.6]
            } else {
                [1.0, 0.45, 0.45]
            };
            c.put(
                i64::from(x),
                i64::from(y),
                [
                    (g * tint[0]) as u8,
                    (g * tint[1]) as u8,
                    (g * tint[2]) as u8,
                ],
            );
        }
        c
    }
}

/// The grid samples of `per_pixel` (full resolution, `min_count` readings
/// at least to count as read), split at depth jumps; the piece kept is the
/// one under most of the hand seen in `hand_frames` (depths, same size;
/// samples 30-200 mm nearer than the empty view: the hand, not the arm
/// over the floor), else the largest.
pub fn find_region(
    k: &Intrinsics,
    per_pixel: &[BackgroundPixel],
    min_count: u16,
    noise: &DepthNoise,
    depth_unit_mm: f32,
    hand_frames: &[&[u16]],
) -> SurfaceRegion {
    let (w, h) = (usize::from(k.width), usize::from(k.height));
    let step = usize::from(REGION_STEP);
    let (cols, rows) = (w.div_ceil(step), h.div_ceil(step));
    let depth = |c: usize, r: usize| -> Option<f32> {
        let b = per_pixel.get(r * step * w + c * step)?;
        (b.count >= min_count && b.mean_mm > 0.0).then_some(b.mean_mm)
    };
    let mut pieces = UnionFind::new(cols * rows);
    let mut valid = 0;
    for r in 0..rows {
        for c in 0..cols {
            let Some(z) = depth(c, r) else { continue };
            valid += 1;
            let limit = JUMP_FRACTION * z + JUMP_SIGMAS * noise.sigma_mm(z);
            for (cn, rn) in [(c + 1, r), (c, r + 1)] {
                if cn < cols && rn < rows {
                    if let Some(zn) = depth(cn, rn) {
                        if (zn - z).abs() <= limit {
                            pieces.join(r * cols + c, rn * cols + cn);
                        }
                    }
                }
            }
        }
    }
    // Votes: hand samples over each piece.
    let mut votes = vec![0usize; cols * rows];
    let mut sizes = vec![0usize; cols * rows];
    for r in 0..rows {
        for c in 0..cols {
            if depth(c, r).is_some() {
                sizes[pieces.root(r * cols + c)] += 1;
            }
        }
    }
    let mut all_votes = 0;
    for frame in hand_frames {
        for r in 0..rows {
            for c in 0..cols {
                let Some(z) = depth(c, r) else { continue };
                let Some(&raw) = frame.get(r * step * w + c * step) else {
                    continue;
                };
                let zf = f32::from(raw) * depth_unit_mm;
                let nearer = HAND_MIN_MM.max(HAND_SIGMAS * noise.sigma_mm(z));
                if raw != 0 && zf < z - nearer && zf > z - HAND_MAX_MM {
                    votes[pieces.root(r * cols + c)] += 1;
                    all_votes += 1;
                }
            }
        }
    }
    let count = sizes.iter().filter(|&&s| s > 0).count();
    let kept = (0..cols * rows)
        .filter(|&i| sizes[i] > 0)
        .max_by_key(|&i| (votes[i], sizes[i]));
    let inside = (0..cols * rows)
        .map(|i| {
            let (c, r) = (i % cols, i / cols);
            depth(c, r).is_some() && Some(pieces.root(i)) == kept
        })
        .collect();
    SurfaceRegion {
        cols,
        rows,
        inside,
        valid,
        pieces: count,
        hand_votes: (kept.map_or(0, |i| votes[i]), all_votes),
    }
}

/// Disjoint sets over sample indices, with path halving.
struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        Self {
            parent: (0..n).collect(),
        }
    }

    fn root(&mut self, mut i: usize) -> usize {
        while self.parent[i] != i {
            self.parent[i] = self.parent[self.parent[i]];
            i = self.parent[i];
        }
        i
    }

    fn join(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.root(a), self.root(b));
        if ra != rb {
            self.parent[ra.max(rb)] = ra.min(rb);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn intrinsics(w: u16, h: u16) -> Intrinsics {
        Intrinsics {
            width: w,
            height: h,
            fx: 100.0,
            fy: 100.0,
            cx: f32::from(w) / 2.0,
            cy: f32::from(h) / 2.0,
            distortion: None,
        }
    }

    fn pixel(mean_mm: f32) -> BackgroundPixel {
        BackgroundPixel {
            mean_mm,
            spread_mm: 1.0,
            count: 30,
        }
    }

    /// A table (1000 mm) over the left two thirds, the floor (1700 mm) on
    /// the right; a hand over the table.
    #[test]
    fn the_piece_under_the_hand_is_kept_and_the_floor_left_out() {
        let (w, h) = (60u16, 40u16);
        let k = intrinsics(w, h);
        let per_pixel: Vec<_> = (0..h)
            .flat_map(|_| {
                (0..w).map(|x| {
                    pixel(if x < 40 {
                        1000.0 + f32::from(x)
                    } else {
                        1700.0
                    })
                })
            })
            .collect();
        let noise = DepthNoise {
            a_mm: 1.0,
            b_per_mm: 0.0,
        };
        let mut hand = vec![0u16; usize::from(w) * usize::from(h)];
        for y in 8..20 {
            for x in 8..20 {
                hand[y * usize::from(w) + x] = 900;
            }
        }
        let region = find_region(&k, &per_pixel, 15, &noise, 1.0, &[&hand]);
        assert_eq!(region.pieces, 2);
        assert!(region.contains_pixel(4, 4) && region.contains_pixel(36, 36));
        assert!(!region.contains_pixel(40, 4) && !region.contains_pixel(56, 36));
        assert_eq!(region.len(), 10 * 10);
        assert_eq!(region.hand_votes, (9, 9));
        // An arm reaching over the floor, far above it, does not count.
        let mut arm = hand.clone();
        for y in 0..40 {
            for x in 40..60 {
                arm[y * usize::from(w) + x] = 950;
            }
        }
        let region = find_region(&k, &per_pixel, 15, &noise, 1.0, &[&arm]);
        assert!(region.contains_pixel(4, 4) && region.hand_votes == (9, 9));
        // With the hand over the floor instead, the floor is the surface.
        let mut hand = vec![0u16; usize::from(w) * usize::from(h)];
        hand[8 * usize::from(w) + 48] = 1600;
        let region = find_region(&k, &per_pixel, 15, &noise, 1.0, &[&hand]);
        assert!(region.contains_pixel(48, 8) && !region.contains_pixel(4, 4));
    }

    #[test]
    fn without_a_hand_the_largest_piece_is_kept_and_unread_pixels_never() {
        let (w, h) = (40u16, 40u16);
        let k = intrinsics(w, h);
        let mut per_pixel: Vec<_> = (0..h)
            .flat_map(|_| (0..w).map(|x| pixel(if x < 12 { 2000.0 } else { 1000.0 })))
            .collect();
        per_pixel[20 * 40 + 20].count = 3;
        let noise = DepthNoise {
            a_mm: 1.0,
            b_per_mm: 0.0,
        };
        let region = find_region(&k, &per_pixel, 15, &noise, 1.0, &[]);
        assert!(region.contains_pixel(16, 0) && !region.contains_pixel(8, 0));
        assert!(!region.contains_pixel(20, 20));
        assert_eq!(region.valid, 99);
    }
}
