//! Sensor effects beyond the renderer's per-pixel model, applied to a
//! rendered frame: what real depth cameras add and the preset scenarios
//! leave out.
//!
//! - *Spatially correlated noise*: block matching (Kinect v1's correlation
//!   window, a D4xx's stereo matcher) makes neighbouring pixels err
//!   together. Modelled as a disparity error field, Gaussian nodes every
//!   `block_px` pixels interpolated bilinearly; a new field every frame,
//!   plus a fixed one (the sensor's own pattern).
//! - *Per-frame depth offset jitter*: the whole image moves by a common
//!   disparity offset from frame to frame.
//! - *Disparity quantisation* again after the above: 1/8 px (Kinect v1,
//!   Xtion) or a finer subpixel step (D4xx-like).
//! - *Dropouts in clusters*: discs of missing pixels, a new set every frame.
//! - *Flying pixels* at every depth edge of the frame (table edges, the
//!   floor, objects), not only the hands': a blend of the two sides.
//!
//! Deterministic from the frame seed; counter-based, so the order pixels
//! are visited in does not matter.

use crate::math::mix64;
use crate::render::{inverse_normal_cdf, Disparity};
use crate::rig::Rig;

/// The extra effects, all in the sensor's disparity terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorExtra {
    /// Baseline × focal length of the disparity, mm·px (75 × 580 for Kinect v1).
    pub baseline_focal: f32,
    /// σ of the per-frame correlated disparity field, px.
    pub correlated_px: f32,
    /// σ of the fixed correlated disparity field, px.
    pub fixed_px: f32,
    /// Distance between the field's nodes, px.
    pub block_px: f32,
    /// σ of the per-frame disparity offset shared by every pixel, px.
    pub offset_px: f32,
    /// Quantisation after the noise, `None`: none.
    pub disparity: Option<Disparity>,
    /// Mean number of dropout clusters per frame.
    pub clusters: f32,
    /// Radii of the clusters, px (uniform in the range).
    pub cluster_radius_px: (f32, f32),
    /// Probability that a pixel at a depth edge (jump above `edge_mm`)
    /// reads a blend of the two sides.
    pub flying: f32,
    /// Probability that such a pixel has no reading.
    pub edge_drop: f32,
    /// A depth edge is a jump of more than this between neighbours, mm.
    pub edge_mm: f32,
    /// Seed of the fixed field.
    pub seed: u64,
}

/// A standard normal deviate from a 64-bit hash.
fn gauss(h: u64) -> f32 {
    let p = ((h >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    inverse_normal_cdf(p) as f32
}

fn unit(h: u64) -> f32 {
    (h >> 40) as f32 * (1.0 / 16_777_216.0)
}

fn hash(key: u64, i: u64) -> u64 {
    mix64(key ^ mix64(i.wrapping_add(0x5E45_0000)))
}

/// Gaussian nodes `block` px apart (interpolated bilinearly between them):
/// the per-frame field plus the fixed one.
struct Field {
    nodes: Vec<f32>,
    nx: usize,
    /// Per column: left node and weight of the right one.
    cols: Vec<(usize, f32)>,
    block: f32,
}

impl Field {
    /// Bilinear interpolation of independent nodes has a smaller variance
    /// in between (down to 1/4 at cell centres); nodes are scaled so the
    /// average variance is sigma².
    fn new(keys: [(u64, f32); 2], w: usize, h: usize, block: f32) -> Self {
        let block = block.max(1.0);
        let nx = (w as f32 / block).ceil() as usize + 2;
        let ny = (h as f32 / block).ceil() as usize + 2;
        let scale = 1.0 / (4.0f32 / 9.0).sqrt();
        let mut nodes = vec![0.0f32; nx * ny];
        for (key, sigma) in keys {
            if sigma > 0.0 {
                for (i, n) in nodes.iter_mut().enumerate() {
                    *n += scale * sigma * gauss(hash(key, i as u64));
                }
            }
        }
        let cols = (0..w)
            .map(|x| {
                let f = x as f32 / block;
                let i = f as usize;
                (i, f - i as f32)
            })
            .collect();
        Self {
            nodes,
            nx,
            cols,
            block,
        }
    }

    /// Fills `row` with the field along image row `y`, using `blend`
    /// (`nx` long) for the nodes of the row.
    fn row(&self, y: usize, row: &mut [f32], blend: &mut [f32]) {
        let f = y as f32 / self.block;
        let iy = f as usize;
        let ty = f - iy as f32;
        let n0 = self.nodes.get(iy * self.nx..(iy + 1) * self.nx);
        let n1 = self.nodes.get((iy + 1) * self.nx..(iy + 2) * self.nx);
        let (Some(n0), Some(n1)) = (n0, n1) else {
            row.fill(0.0);
            return;
        };
        for ((b, &a0), &a1) in blend.iter_mut().zip(n0).zip(n1) {
            *b = a0 + ty * (a1 - a0);
        }
        for (o, &(ix, tx)) in row.iter_mut().zip(&self.cols) {
            let a = blend.get(ix).copied().unwrap_or(0.0);
            let b = blend.get(ix + 1).copied().unwrap_or(a);
            *o = a + tx * (b - a);
        }
    }
}

impl SensorExtra {
    /// Applies the effects to `out` (a frame of `rig`, depth units),
    /// `seed` choosing the frame's realisation.
    pub fn apply(&self, rig: &Rig, out: &mut [u16], seed: u64) {
        let (w, h) = (
            usize::from(rig.intrinsics.width),
            usize::from(rig.intrinsics.height),
        );
        if out.len() < w * h || w == 0 || h == 0 {
            return;
        }
        let unit_mm = rig.depth_unit_mm.max(1e-6);
        let key = mix64(seed ^ 0x0005_E450_0000_0001);
        // Flying pixels and edge losses, from the frame as rendered: per
        // pixel, the largest neighbour across a jump.
        if self.flying > 0.0 || self.edge_drop > 0.0 {
            let thr = (self.edge_mm / unit_mm).max(0.0) as i32;
            let mut far = vec![0u16; w * h];
            let jump =
                |a: u16, b: u16| a != 0 && b != 0 && (i32::from(a) - i32::from(b)).abs() > thr;
            for y in 0..h {
                let row = &out[y * w..(y + 1) * w];
                for x in 0..w - 1 {
                    let (a, b) = (row[x], row[x + 1]);
                    if jump(a, b) {
                        let i = y * w + x;
                        far[i] = far[i].max(b);
                        far[i + 1] = far[i + 1].max(a);
                    }
                }
                if y + 1 < h {
                    let next = &out[(y + 1) * w..(y + 2) * w];
                    for x in 0..w {
                        let (a, b) = (row[x], next[x]);
                        if jump(a, b) {
                            let i = y * w + x;
                            far[i] = far[i].max(b);
                            far[i + w] = far[i + w].max(a);
                        }
                    }
                }
            }
            for (i, (o, &f)) in out.iter_mut().zip(&far).enumerate() {
                if f == 0 {
                    continue;
                }
                let r = unit(hash(key ^ 0xF1, i as u64));
                if r < self.edge_drop {
                    *o = 0;
                } else if r < self.edge_drop + self.flying {
                    let t = unit(hash(key ^ 0xF2, i as u64));
                    let (z, f) = (f32::from(*o), f32::from(f));
                    *o = (z + t * (f - z) + 0.5).max(1.0) as u16;
                }
            }
        }
        // Correlated disparity noise, offset, quantisation.
        let bf = self.baseline_focal.max(1.0);
        let field = (self.correlated_px > 0.0 || self.fixed_px > 0.0).then(|| {
            Field::new(
                [
                    (key ^ 0xC0, self.correlated_px),
                    (mix64(self.seed ^ 0xF1_0ED), self.fixed_px),
                ],
                w,
                h,
                self.block_px,
            )
        });
        let offset = self.offset_px * gauss(hash(key, 0x0FF5E7));
        let step = self.disparity.map(|d| d.step_px.max(1e-6));
        // Disparity of each depth unit, and depth units of each level.
        let top = out.iter().copied().max().unwrap_or(0);
        let disparity: Vec<f32> = (0..=top)
            .map(|d| bf / (f32::from(d) * unit_mm).max(1e-3))
            .collect();
        let low = out.iter().copied().filter(|&d| d > 0).min().unwrap_or(1);
        let max_level = step.map_or(0, |s| {
            ((disparity.get(usize::from(low)).copied().unwrap_or(0.0) + 2.0) / s + 2.0).min(1e6)
                as usize
        });
        let level_units: Vec<u16> = match step {
            Some(s) => (0..=max_level)
                .map(|l| {
                    if l == 0 {
                        0
                    } else {
                        ((bf / (l as f32 * s)) / unit_mm + 0.5).clamp(1.0, 65535.0) as u16
                    }
                })
                .collect(),
            None => Vec::new(),
        };
        let mut noise_row = vec![0.0f32; w];
        let mut blend = vec![0.0f32; field.as_ref().map_or(0, |f| f.nx)];
        let inv_step = step.map(|s| 1.0 / s);
        for (y, row) in out.chunks_mut(w).enumerate().take(h) {
            match &field {
                Some(f) => f.row(y, &mut noise_row, &mut blend),
                None => noise_row.fill(0.0),
            }
            for (o, &n) in row.iter_mut().zip(&noise_row) {
                if *o == 0 {
                    continue;
                }
                let d = disparity.get(usize::from(*o)).copied().unwrap_or(0.0) + offset + n;
                if d <= 0.0 {
                    *o = 0;
                    continue;
                }
                *o = match inv_step {
                    Some(k) => {
                        let level = (d * k + 0.5) as usize;
                        level_units.get(level).copied().unwrap_or(0)
                    }
                    None => ((bf / d) / unit_mm + 0.5).clamp(1.0, 65535.0) as u16,
                };
            }
        }
        // Dropout clusters.
        if self.clusters > 0.0 {
            let base = self.clusters.floor();
            let n = base as usize + usize::from(unit(hash(key, 0xC1)) < self.clusters - base);
            // Between 0 and twice the mean, uniformly.
            let n = (unit(hash(key, 0xC2)) * 2.0 * n as f32).round() as usize;
            let (r0, r1) = self.cluster_radius_px;
            for c in 0..n {
                let hc = hash(key ^ 0xC3, c as u64);
                let cx = unit(hc) * w as f32;
                let cy = unit(mix64(hc)) * h as f32;
                let r = r0 + (r1 - r0) * unit(mix64(hc ^ 1));
                let (y0, y1) = ((cy - r).max(0.0) as usize, ((cy + r) as usize).min(h - 1));
                let (x0, x1) = ((cx - r).max(0.0) as usize, ((cx + r) as usize).min(w - 1));
                for y in y0..=y1 {
                    for x in x0..=x1 {
                        let (dx, dy) = (x as f32 - cx, y as f32 - cy);
                        if dx * dx + dy * dy <= r * r {
                            out[y * w + x] = 0;
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::Rig;

    fn extra() -> SensorExtra {
        SensorExtra {
            baseline_focal: 75.0 * 580.0,
            correlated_px: 0.08,
            fixed_px: 0.02,
            block_px: 8.0,
            offset_px: 0.02,
            disparity: Some(Disparity {
                baseline_mm: 75.0,
                focal_px: 580.0,
                step_px: 0.125,
            }),
            clusters: 10.0,
            cluster_radius_px: (2.0, 6.0),
            flying: 0.3,
            edge_drop: 0.1,
            edge_mm: 30.0,
            seed: 3,
        }
    }

    #[test]
    fn the_effects_are_deterministic_correlated_and_quantised() {
        // Any 640x480 rig with millimetre depths: only the image size counts.
        let rig = Rig::bench();
        let flat = vec![1000u16; 640 * 480];
        let e = extra();
        let mut a = flat.clone();
        let mut b = flat.clone();
        e.apply(&rig, &mut a, 7);
        e.apply(&rig, &mut b, 7);
        assert_eq!(a, b);
        let mut c = flat.clone();
        e.apply(&rig, &mut c, 8);
        assert_ne!(a, c);
        // Every reading lies on a disparity level.
        let k = 75.0 * 580.0 / 0.125;
        let levels: Vec<u16> = (200..600).map(|l| (k / l as f32).round() as u16).collect();
        assert!(a.iter().all(|&d| d == 0 || levels.contains(&d)));
        // Some clusters of dropouts.
        let zeros = a.iter().filter(|&&d| d == 0).count();
        assert!(zeros > 0 && zeros < 640 * 480 / 20, "{zeros}");
        // Neighbours err together: the error's lag-1 correlation is high.
        let err: Vec<f32> = a.iter().map(|&d| f32::from(d) - 1000.0).collect();
        let (mut num, mut den) = (0.0f64, 0.0f64);
        for y in 0..480 {
            for x in 0..639 {
                let (p, q) = (y * 640 + x, y * 640 + x + 1);
                if a[p] != 0 && a[q] != 0 {
                    num += f64::from(err[p] * err[q]);
                    den += f64::from(err[p] * err[p]);
                }
            }
        }
        assert!(num / den > 0.5, "correlation {}", num / den);
    }

    #[test]
    fn depth_edges_get_flying_pixels() {
        // Any 640x480 rig with millimetre depths: only the image size counts.
        let rig = Rig::bench();
        let mut frame = vec![1000u16; 640 * 480];
        for row in frame.chunks_mut(640) {
            for d in &mut row[320..] {
                *d = 1700;
            }
        }
        let e = SensorExtra {
            correlated_px: 0.0,
            fixed_px: 0.0,
            offset_px: 0.0,
            disparity: None,
            clusters: 0.0,
            ..extra()
        };
        let mut out = frame.clone();
        e.apply(&rig, &mut out, 1);
        let between = out.iter().filter(|&&d| d > 1010 && d < 1690).count();
        assert!(between > 50, "{between}");
        assert!(out.iter().zip(&frame).filter(|(a, b)| a != b).count() < 2 * 480 + 10);
    }
}
