//! B-spline surface fitting by global least-squares approximation (Piegl &
//! Tiller, *The NURBS Book*, §9.4), in `f64`.
//!
//! The samples are points of the empty surface in the surface frame (a plane
//! fitted to them is z = 0), so the surface is a height field over that
//! plane: the parameters of a sample are its (x, y) scaled to [0, 1]
//! (§9.4's parameterisation step for gridded data, where the depth image's
//! pixels are the grid), the knots are uniform and clamped, and the control
//! points sit over the Greville abscissae, which makes x(u) and y(v) exactly
//! linear, so only their heights are unknown. Those come from the normal
//! equations (NᵀN) z = Nᵀ q, with a small second-difference penalty that
//! keeps control points without nearby samples (corners of an oblique view)
//! determined. The grid grows from 4x4 until the RMS error is within E or
//! the largest grid is reached (it also grows while the largest error is
//! above 3 mm, so edges are followed too); samples far off a fit are dropped once and
//! it is redone.

use nalgebra::{DMatrix, DVector, Vector3};
use omnisurf_core::bspline::{BSplineSurface, SurfaceError};

/// Rounds of outlier rejection per grid.
const OUTLIER_ROUNDS: usize = 4;
/// A grid is taken early only if it keeps this share of the samples.
const MIN_KEPT_SHARE: f64 = 0.97;

/// Degree in both directions (bicubic).
pub const DEGREE: usize = 3;

/// Fit settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// E: the RMS error to reach, mm.
    pub max_rms_mm: f64,
    /// Largest control grid side.
    pub max_grid: usize,
    /// The grid also grows while the largest error is above this (mm), up
    /// to the largest grid; only E decides whether the fit failed.
    pub max_error_mm: f64,
    /// Samples further than this many RMS errors (and 3 mm) from the first
    /// fit of a grid are outliers, dropped before the refit.
    pub outlier_rms: f64,
    /// Weight of the smoothness penalty relative to the data.
    pub smoothing: f64,
    /// When the largest grid misses E, the fit is still taken if its error
    /// at the scale of that grid's knot spans is within E and the error
    /// finer than the spans is within this (mm): such fine error no grid
    /// follows, it is the sensor's own fixed pattern, and the band's bottom
    /// clears it. At most E unless the caller knows the sensor's noise.
    pub max_fine_rms_mm: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            max_rms_mm: 1.5,
            max_grid: 16,
            max_error_mm: 3.0,
            outlier_rms: 4.0,
            smoothing: 1e-4,
            max_fine_rms_mm: 1.5,
        }
    }
}

/// A fitted surface and how well it fits.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceFit {
    /// The surface, as the core evaluates it.
    pub surface: BSplineSurface,
    /// RMS distance (height) of the kept samples from the surface, mm.
    pub rms_mm: f64,
    /// The part of it at the scale of the grid's knot spans: the RMS of the
    /// mean error of each span's cell, mm (`rms² = coarse² + fine²`).
    pub coarse_rms_mm: f64,
    /// The part finer than a knot span (each sample's error about its
    /// cell's mean), mm.
    pub fine_rms_mm: f64,
    /// Largest |height error| over the kept samples, mm.
    pub max_mm: f64,
    /// Control grid side.
    pub grid: usize,
    /// Samples used / given.
    pub samples_used: usize,
    /// Samples given.
    pub samples_given: usize,
}

/// Why no surface could be fitted.
#[derive(Debug, Clone, PartialEq)]
pub enum SurfaceFitError {
    /// Fewer samples than the fit needs.
    TooFewSamples {
        /// Samples given.
        got: usize,
        /// Samples needed.
        needed: usize,
    },
    /// The samples span no area.
    Degenerate,
    /// The largest grid does not reach E.
    NotReached {
        /// RMS at the largest grid, mm.
        rms_mm: f64,
        /// Its part at the scale of the knot spans, mm.
        coarse_rms_mm: f64,
        /// Its part finer than the spans, mm.
        fine_rms_mm: f64,
        /// The grid side tried last.
        grid: usize,
        /// E, mm.
        target_mm: f64,
        /// The bound of the finer part, mm.
        fine_target_mm: f64,
    },
    /// The core refused the result (should not happen: names the field).
    Core(SurfaceError),
}

impl std::fmt::Display for SurfaceFitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::TooFewSamples { got, needed } => write!(
                f,
                "too few valid surface samples: {got}, at least {needed} are needed"
            ),
            Self::Degenerate => write!(f, "the surface samples span no area"),
            Self::NotReached {
                rms_mm,
                coarse_rms_mm,
                fine_rms_mm,
                grid,
                target_mm,
                fine_target_mm,
            } => write!(
                f,
                "the fit reaches {rms_mm:.2} mm RMS with {grid}x{grid} control points, \
                 above E = {target_mm:.2} mm ({coarse_rms_mm:.2} mm at the scale of the knot spans, \
                 {fine_rms_mm:.2} mm finer, where {fine_target_mm:.2} mm would be the sensor's own \
                 pattern): the surface is not smooth at this grid or the view holds more than it \
                 (raise --max-rms or the grid, or average more frames)"
            ),
            Self::Core(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for SurfaceFitError {}

/// Uniform clamped knots for `n` control points of degree [`DEGREE`] on [0, 1].
fn knots(n: usize) -> Vec<f64> {
    let inner = n - DEGREE;
    let mut k = vec![0.0; DEGREE + 1];
    k.extend((1..inner).map(|i| i as f64 / inner as f64));
    k.extend(std::iter::repeat_n(1.0, DEGREE + 1));
    k
}

/// The span of `t` and its [`DEGREE`] + 1 non-zero basis values (P&T A2.1, A2.2).
fn basis(knots: &[f64], n: usize, t: f64) -> (usize, [f64; DEGREE + 1]) {
    let t = t.clamp(0.0, 1.0);
    let mut s = DEGREE;
    while s + 1 < n && t >= knots[s + 1] {
        s += 1;
    }
    let mut v = [0.0; DEGREE + 1];
    let (mut left, mut right) = ([0.0; DEGREE + 1], [0.0; DEGREE + 1]);
    v[0] = 1.0;
    for j in 1..=DEGREE {
        left[j] = t - knots[s + 1 - j];
        right[j] = knots[s + j] - t;
        let mut saved = 0.0;
        for r in 0..j {
            let den = right[r + 1] + left[j - r];
            let temp = if den > 0.0 { v[r] / den } else { 0.0 };
            v[r] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        v[j] = saved;
    }
    (s, v)
}

/// Greville abscissa of control point `i` (where it sits along its axis).
fn greville(knots: &[f64], i: usize) -> f64 {
    knots[i + 1..=i + DEGREE].iter().sum::<f64>() / DEGREE as f64
}

struct Domain {
    x0: f64,
    y0: f64,
    sx: f64,
    sy: f64,
}

impl Domain {
    fn params(&self, p: &Vector3<f64>) -> (f64, f64) {
        ((p.x - self.x0) / self.sx, (p.y - self.y0) / self.sy)
    }
}

/// Heights of the n x n control points fitted to `samples` (those with
/// `keep`), by the penalised normal equations.
fn solve(
    samples: &[Vector3<f64>],
    keep: &[bool],
    d: &Domain,
    n: usize,
    smoothing: f64,
) -> Option<DVector<f64>> {
    let k = knots(n);
    let m = n * n;
    let mut ata = DMatrix::<f64>::zeros(m, m);
    let mut atb = DVector::<f64>::zeros(m);
    let mut used = 0usize;
    for (p, _) in samples.iter().zip(keep).filter(|(_, &k)| k) {
        let (u, v) = d.params(p);
        let (su, bu) = basis(&k, n, u);
        let (sv, bv) = basis(&k, n, v);
        let mut idx = [0usize; (DEGREE + 1) * (DEGREE + 1)];
        let mut val = [0.0f64; (DEGREE + 1) * (DEGREE + 1)];
        for a in 0..=DEGREE {
            for b in 0..=DEGREE {
                idx[a * (DEGREE + 1) + b] = (su - DEGREE + a) * n + (sv - DEGREE + b);
                val[a * (DEGREE + 1) + b] = bu[a] * bv[b];
            }
        }
        for (&i, &vi) in idx.iter().zip(&val) {
            atb[i] += vi * p.z;
            for (&j, &vj) in idx.iter().zip(&val) {
                ata[(i, j)] += vi * vj;
            }
        }
        used += 1;
    }
    // Second differences of the control heights along both directions.
    let lambda = smoothing * used as f64 / m as f64;
    let mut penalise = |a: usize, b: usize, c: usize| {
        let idx = [a, b, c];
        let w = [1.0, -2.0, 1.0];
        for (&i, &wi) in idx.iter().zip(&w) {
            for (&j, &wj) in idx.iter().zip(&w) {
                ata[(i, j)] += lambda * wi * wj;
            }
        }
    };
    for i in 0..n {
        for j in 0..n.saturating_sub(2) {
            penalise(i * n + j, i * n + j + 1, i * n + j + 2);
            penalise(j * n + i, (j + 1) * n + i, (j + 2) * n + i);
        }
    }
    ata.cholesky().map(|c| c.solve(&atb))
}

/// Heights of the surface over each sample minus the sample's, using the
/// core's evaluation (what runs).
fn residuals(surface: &BSplineSurface, d: &Domain, samples: &[Vector3<f64>]) -> Vec<f64> {
    samples
        .iter()
        .map(|p| {
            let (u, v) = d.params(p);
            f64::from(surface.point(u as f32, v as f32).z) - p.z
        })
        .collect()
}

fn to_core(d: &Domain, n: usize, z: &DVector<f64>) -> Result<BSplineSurface, SurfaceFitError> {
    let k = knots(n);
    let mut control = Vec::with_capacity(n * n);
    for i in 0..n {
        for j in 0..n {
            control.push(nalgebra::Vector3::new(
                (d.x0 + greville(&k, i) * d.sx) as f32,
                (d.y0 + greville(&k, j) * d.sy) as f32,
                z[i * n + j] as f32,
            ));
        }
    }
    let kf: Vec<f32> = k.iter().map(|&v| v as f32).collect();
    BSplineSurface::new_checked((DEGREE, DEGREE), &kf, &kf, (n, n), &control)
        .map_err(SurfaceFitError::Core)
}

/// The RMS error's parts (`coarse`, `fine`) at and below the scale of an
/// `n` x `n` grid's knot spans: the kept samples are binned into one cell
/// per span, and each cell's mean error is the coarse part of its samples'.
fn scale_parts(
    r: &[f64],
    keep: &[bool],
    d: &Domain,
    samples: &[Vector3<f64>],
    n: usize,
) -> (f64, f64) {
    let spans = n.saturating_sub(DEGREE).max(1);
    let cell = |p: &Vector3<f64>| {
        let (u, v) = d.params(p);
        let at = |t: f64| ((t * spans as f64).floor().max(0.0) as usize).min(spans - 1);
        at(u) * spans + at(v)
    };
    let mut sums = vec![(0.0f64, 0usize); spans * spans];
    for ((&e, p), _) in r.iter().zip(samples).zip(keep).filter(|(_, &k)| k) {
        if let Some(c) = sums.get_mut(cell(p)) {
            c.0 += e;
            c.1 += 1;
        }
    }
    let (mut coarse, mut fine, mut m) = (0.0, 0.0, 0usize);
    for ((&e, p), _) in r.iter().zip(samples).zip(keep).filter(|(_, &k)| k) {
        let mean = sums.get(cell(p)).map_or(0.0, |c| c.0 / c.1.max(1) as f64);
        coarse += mean * mean;
        fine += (e - mean) * (e - mean);
        m += 1;
    }
    let m = m.max(1) as f64;
    ((coarse / m).sqrt(), (fine / m).sqrt())
}

fn rms_max(r: &[f64], keep: &[bool]) -> (f64, f64, usize) {
    let (mut s2, mut max, mut n) = (0.0, 0.0f64, 0usize);
    for (&e, _) in r.iter().zip(keep).filter(|(_, &k)| k) {
        s2 += e * e;
        max = max.max(e.abs());
        n += 1;
    }
    ((s2 / n.max(1) as f64).sqrt(), max, n)
}

/// Grid sides tried, smallest first.
fn grid_sides(max: usize) -> impl Iterator<Item = usize> {
    [4usize, 5, 6, 7, 8, 10, 12, 14, 16, 20, 24, 32]
        .into_iter()
        .filter(move |&n| n <= max)
}

/// Fits a bicubic B-spline to surface-frame `samples` (mm), growing the
/// control grid until the RMS error is within `options.max_rms_mm` and the
/// largest within `options.max_error_mm` (else the largest grid whose RMS
/// is within E, or whose error at its knot spans' scale is within E and
/// finer error within `options.max_fine_rms_mm`; an error if none is).
pub fn fit_surface(
    samples: &[Vector3<f64>],
    options: &FitOptions,
) -> Result<SurfaceFit, SurfaceFitError> {
    let needed = 64;
    let finite: Vec<Vector3<f64>> = samples
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .copied()
        .collect();
    if finite.len() < needed {
        return Err(SurfaceFitError::TooFewSamples {
            got: finite.len(),
            needed,
        });
    }
    let (mut lo, mut hi) = (finite[0], finite[0]);
    for p in &finite {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let (sx, sy) = (hi.x - lo.x, hi.y - lo.y);
    if !(sx > 1.0 && sy > 1.0) {
        return Err(SurfaceFitError::Degenerate);
    }
    let d = Domain {
        x0: lo.x,
        y0: lo.y,
        sx,
        sy,
    };
    let mut last = None;
    for n in grid_sides(options.max_grid.min(16)) {
        // Fit, drop the samples far from the fit, refit: a few rounds, so
        // that a box or a mug on the surface, which pulls the first fit
        // towards it, ends up wholly left out.
        let mut keep = vec![true; finite.len()];
        for _ in 0..OUTLIER_ROUNDS {
            let Some(z) = solve(&finite, &keep, &d, n, options.smoothing) else {
                break;
            };
            let surface = to_core(&d, n, &z)?;
            let r = residuals(&surface, &d, &finite);
            let (rms, _, _) = rms_max(&r, &keep);
            let limit = (options.outlier_rms * rms).max(3.0);
            let before = keep.iter().filter(|&&k| k).count();
            for (k, e) in keep.iter_mut().zip(&r) {
                *k = e.abs() <= limit;
            }
            if keep.iter().filter(|&&k| k).count() == before {
                break;
            }
        }
        let Some(z) = solve(&finite, &keep, &d, n, options.smoothing) else {
            continue;
        };
        let surface = to_core(&d, n, &z)?;
        let r = residuals(&surface, &d, &finite);
        let (rms, max, used) = rms_max(&r, &keep);
        let (coarse, fine) = scale_parts(&r, &keep, &d, &finite, n);
        let fit = SurfaceFit {
            surface,
            rms_mm: rms,
            coarse_rms_mm: coarse,
            fine_rms_mm: fine,
            max_mm: max,
            grid: n,
            samples_used: used,
            samples_given: samples.len(),
        };
        // A grid too coarse for the surface leaves its bumps out as
        // outliers: it must keep nearly every sample to be taken.
        let kept_enough = used as f64 >= MIN_KEPT_SHARE * finite.len() as f64;
        if rms <= options.max_rms_mm && max <= options.max_error_mm && kept_enough {
            return Ok(fit);
        }
        last = Some(fit);
    }
    let fine_target = options.max_fine_rms_mm.max(options.max_rms_mm);
    match last {
        Some(f) if f.rms_mm <= options.max_rms_mm => Ok(f),
        Some(f) if f.coarse_rms_mm <= options.max_rms_mm && f.fine_rms_mm <= fine_target => Ok(f),
        Some(f) => Err(SurfaceFitError::NotReached {
            rms_mm: f.rms_mm,
            coarse_rms_mm: f.coarse_rms_mm,
            fine_rms_mm: f.fine_rms_mm,
            grid: f.grid,
            target_mm: options.max_rms_mm,
            fine_target_mm: fine_target,
        }),
        None => Err(SurfaceFitError::Degenerate),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cylinder of radius 700 mm, axis along y, over 600 x 400 mm.
    fn cylinder(x: f64) -> f64 {
        let r = 700.0;
        (r * r - x * x).sqrt() - r
    }

    #[test]
    fn a_noiseless_cylinder_is_fitted_to_a_tenth_of_a_millimetre() {
        let mut samples = Vec::new();
        for i in 0..=120 {
            for j in 0..=80 {
                let (x, y) = (-300.0 + 5.0 * i as f64, -200.0 + 5.0 * j as f64);
                samples.push(Vector3::new(x, y, cylinder(x)));
            }
        }
        let options = FitOptions {
            max_rms_mm: 0.02,
            ..FitOptions::default()
        };
        let fit = fit_surface(&samples, &options).unwrap();
        assert!(
            fit.max_mm <= 0.1,
            "{} mm max, {}x{}",
            fit.max_mm,
            fit.grid,
            fit.grid
        );
        assert!(fit.grid <= 16);
        assert_eq!(fit.samples_used, samples.len());
        // Between the samples too, through the core's evaluation.
        for &(x, y) in &[(-297.5, 12.5), (101.0, -173.0), (0.0, 0.0), (222.2, 199.0)] {
            let c = fit.surface.closest(
                &omnisurf_core::nalgebra::Vector3::new(x as f32, y as f32, cylinder(x) as f32),
                fit.surface
                    .guess(&omnisurf_core::nalgebra::Vector2::new(x as f32, y as f32)),
            );
            assert!(c.distance.abs() < 0.1, "({x}, {y}): {}", c.distance);
        }
    }

    #[test]
    fn outliers_are_dropped_and_an_unreachable_error_is_an_error() {
        let mut samples = Vec::new();
        for i in 0..=60 {
            for j in 0..=40 {
                let (x, y) = (10.0 * i as f64, 10.0 * j as f64);
                let spike = if (i * 7 + j * 3) % 97 == 0 { 40.0 } else { 0.0 };
                samples.push(Vector3::new(x, y, 0.01 * x + spike));
            }
        }
        let fit = fit_surface(&samples, &FitOptions::default()).unwrap();
        assert!(
            fit.rms_mm < 0.05 && fit.samples_used < samples.len(),
            "{fit:?}"
        );
        // Pixel-scale bumps no 16x16 grid can follow.
        let rough: Vec<_> = samples
            .iter()
            .map(|p| Vector3::new(p.x, p.y, 10.0 * ((p.x * 0.9).sin() * (p.y * 0.7).cos())))
            .collect();
        let err = fit_surface(&rough, &FitOptions::default()).unwrap_err();
        assert!(
            matches!(err, SurfaceFitError::NotReached { grid: 16, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("above E = 1.50 mm"), "{err}");
        // The same roughness at a sensor's level of noise: finer than any
        // grid, taken when the caller says the sensor reads that much.
        let sensor = FitOptions {
            max_fine_rms_mm: 8.0,
            ..FitOptions::default()
        };
        let fit = fit_surface(&rough, &sensor).unwrap();
        assert!(
            fit.rms_mm > 1.5 && fit.coarse_rms_mm <= 1.5 && fit.fine_rms_mm <= 8.0,
            "{fit:?}"
        );
        // but not where the sensor reads less than that roughness.
        let quieter = FitOptions {
            max_fine_rms_mm: 4.0,
            ..FitOptions::default()
        };
        let err = fit_surface(&rough, &quieter).unwrap_err();
        assert!(err.to_string().contains("4.00 mm would be"), "{err}");
        assert!(matches!(
            fit_surface(&samples[..10], &FitOptions::default()),
            Err(SurfaceFitError::TooFewSamples { got: 10, .. })
        ));
    }
}
