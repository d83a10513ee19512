//! Samples of the surface method's grid where nothing is detected: where the
//! empty surface already stood inside the band, or in the lower half of
//! the gap below it, that is, things lying on the surface when it was
//! calibrated (a box, a mug, a cable). Without the mask such a thing is a
//! hand that never leaves, and its lowest edge a touch that never ends; a
//! thing just below the band (a cable) enters it with the noise of every
//! few frames.

use omnisurf_core::surface::{BackgroundPixel, Band, Grid, SurfaceDepth};

/// Samples grown around each masked one, so the thing's edges (mixed and
/// flying pixels) are masked too.
const GROW: usize = 2;

/// A run of a sample mask that does not lie within its grid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MaskError {
    /// Which run (0-based).
    pub index: usize,
    /// The run, `[row, first column, last column]`.
    pub run: [u16; 3],
    /// The grid's (columns, rows).
    pub grid: (u16, u16),
}

impl std::fmt::Display for MaskError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [r, a, b] = self.run;
        write!(
            f,
            "run {} [{r}, {a}, {b}] is not within the {}x{} sample grid",
            self.index, self.grid.0, self.grid.1
        )
    }
}

impl std::error::Error for MaskError {}

/// Masked samples as runs along grid rows: `[row, first column, last
/// column]`, rows ascending, as the calibration file keeps them.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SampleMask {
    runs: Vec<[u16; 3]>,
}

impl SampleMask {
    /// The runs, checked against `grid` (the error names what is wrong).
    pub fn from_runs(runs: Vec<[u16; 3]>, grid: Grid) -> Result<Self, MaskError> {
        for (i, &[r, a, b]) in runs.iter().enumerate() {
            if r >= grid.rows || a > b || b >= grid.cols {
                return Err(MaskError {
                    index: i,
                    run: [r, a, b],
                    grid: (grid.cols, grid.rows),
                });
            }
        }
        Ok(Self { runs })
    }

    /// The samples of `grid` whose empty-surface depth (`per_pixel`, full
    /// resolution, read at least `min_count` times) stands in their band or
    /// nearer than half-way from the band's bottom to the surface
    /// (`depths`), with at least one such neighbour (one alone is noise),
    /// grown by [`GROW`].
    pub fn of_objects(
        grid: Grid,
        bands: &[Band],
        depths: &[SurfaceDepth],
        per_pixel: &[BackgroundPixel],
        width: u16,
        min_count: u16,
        depth_unit_mm: f32,
    ) -> Self {
        let (cols, rows) = (usize::from(grid.cols), usize::from(grid.rows));
        let standing: Vec<bool> = (0..cols * rows)
            .map(|i| {
                let (x, y) = grid.pixel((i % cols) as u16, (i / cols) as u16);
                let b = per_pixel[usize::from(y) * usize::from(width) + usize::from(x)];
                let raw = b.mean_mm / depth_unit_mm;
                let standing = |band: &Band| {
                    let bottom = f32::from(band.near) + f32::from(band.span);
                    let surface = depths
                        .get(i)
                        .map_or(0.0, |s| s.depth_mm / depth_unit_mm)
                        .max(bottom);
                    raw >= f32::from(band.near) && raw < (bottom + surface) / 2.0
                };
                b.count >= min_count
                    && raw >= 1.0
                    && raw < f32::from(u16::MAX)
                    && bands
                        .get(i)
                        .is_some_and(|band| !band.is_empty() && standing(band))
            })
            .collect();
        let at = |c: isize, r: isize| {
            c >= 0
                && r >= 0
                && (c as usize) < cols
                && (r as usize) < rows
                && standing[r as usize * cols + c as usize]
        };
        let mut masked = vec![false; cols * rows];
        for r in 0..rows as isize {
            for c in 0..cols as isize {
                let neighbour = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                    .iter()
                    .any(|(dc, dr)| at(c + dc, r + dr));
                if !(at(c, r) && neighbour) {
                    continue;
                }
                let g = GROW as isize;
                for rr in (r - g).max(0)..=(r + g).min(rows as isize - 1) {
                    for cc in (c - g).max(0)..=(c + g).min(cols as isize - 1) {
                        masked[rr as usize * cols + cc as usize] = true;
                    }
                }
            }
        }
        let mut runs = Vec::new();
        for r in 0..rows {
            let mut c = 0;
            while c < cols {
                if masked[r * cols + c] {
                    let start = c;
                    while c + 1 < cols && masked[r * cols + c + 1] {
                        c += 1;
                    }
                    runs.push([r as u16, start as u16, c as u16]);
                }
                c += 1;
            }
        }
        Self { runs }
    }

    /// The runs, for the calibration file.
    pub fn runs(&self) -> &[[u16; 3]] {
        &self.runs
    }

    /// Masked samples.
    pub fn len(&self) -> usize {
        self.runs
            .iter()
            .map(|&[_, a, b]| usize::from(b - a) + 1)
            .sum()
    }

    /// True when nothing is masked.
    pub fn is_empty(&self) -> bool {
        self.runs.is_empty()
    }

    /// Empties the bands of the masked samples (`bands` row-major over a
    /// grid of `cols` columns).
    pub fn apply(&self, bands: &mut [Band], cols: u16) {
        for &[r, a, b] in &self.runs {
            let row = usize::from(r) * usize::from(cols);
            if let Some(run) = bands.get_mut(row + usize::from(a)..=row + usize::from(b)) {
                run.fill(Band::EMPTY);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thing_in_the_band_is_masked_with_its_edges_and_a_lone_sample_is_not() {
        let grid = Grid::new(20, 10, 1).unwrap_or(Grid {
            stride: 1,
            cols: 20,
            rows: 10,
        });
        let band = Band {
            near: 900,
            span: 80,
        };
        let bands = vec![band; grid.len()];
        let depths = vec![
            SurfaceDepth {
                depth_mm: 1000.0,
                height_per_mm: 1.0,
            };
            grid.len()
        ];
        let mut per_pixel = vec![
            BackgroundPixel {
                mean_mm: 1000.0,
                spread_mm: 1.0,
                count: 30
            };
            grid.len()
        ];
        // A box 2x2 samples at (10..12, 4..6), one noisy sample at (2, 2).
        for (c, r) in [(10, 4), (11, 4), (10, 5), (11, 5), (2, 2)] {
            per_pixel[r * 20 + c].mean_mm = 950.0;
        }
        // A cable 15 mm up, 5 below the band's bottom, along row 8; a
        // bump 5 mm up along row 0 is the surface.
        for c in 0..20 {
            per_pixel[8 * 20 + c].mean_mm = 985.0;
            per_pixel[c].mean_mm = 995.0;
        }
        let cable = SampleMask::of_objects(grid, &bands, &depths, &per_pixel, 20, 15, 1.0);
        let runs = cable.runs();
        assert!(
            runs.contains(&[6, 0, 19]) && runs.contains(&[9, 0, 19]),
            "{runs:?}"
        );
        assert!(cable.runs().iter().all(|r| r[0] >= 2));
        for c in 0..20 {
            per_pixel[8 * 20 + c].mean_mm = 1000.0;
        }
        let mask = SampleMask::of_objects(grid, &bands, &depths, &per_pixel, 20, 15, 1.0);
        assert_eq!(mask.len(), 6 * 6, "{:?}", mask.runs());
        assert_eq!(mask.runs()[0], [2, 8, 13]);
        let mut applied = bands.clone();
        mask.apply(&mut applied, grid.cols);
        assert!(applied[4 * 20 + 10].is_empty() && applied[2 * 20 + 8].is_empty());
        assert!(!applied[2 * 20 + 2].is_empty() && !applied[4 * 20 + 14].is_empty());
        assert_eq!(SampleMask::from_runs(mask.runs().to_vec(), grid), Ok(mask));
        let err = SampleMask::from_runs(vec![[3, 5, 20]], grid)
            .unwrap_err()
            .to_string();
        assert!(err.contains("run 0 [3, 5, 20]"), "{err}");
    }
}
