//! The surface behind each pixel, precomputed once per calibration so the
//! per-frame path only compares depths (the surface method's first stage).
//!
//! The image is sampled on a grid of `stride` pixels; for each sample the
//! caller provides a [`Band`] (the raw depths that lie in the candidate band
//! above the surface, read every frame) and a [`SurfaceDepth`] (where the
//! pixel's ray meets the surface and how depth converts to height there,
//! read only for candidates). Two models fill them: the fitted B-spline
//! ([`fill_from_bspline`]) and the per-pixel background of Wilson 2010
//! ([`fit_background`], [`fill_from_background`]), the baseline.

use nalgebra::Vector3;

use crate::bspline::BSplineSurface;
use crate::camera::Intrinsics;
use crate::frame::DepthFrame;
use crate::geometry::{Region, RigidTransform};

/// Raw depths `near .. near + span` of one sample are candidates: one
/// wrapping subtraction and one comparison a pixel (a depth of 0, no
/// reading, wraps above any span since `near` ≥ 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Band {
    /// Nearest candidate depth (the band's top), raw units, ≥ 1.
    pub near: u16,
    /// Number of candidate raw depths from `near` on (0: none).
    pub span: u16,
}

impl Band {
    /// A band no depth falls in.
    pub const EMPTY: Self = Self { near: 1, span: 0 };

    /// Whether raw depth `d` is a candidate.
    #[inline(always)]
    pub fn contains(&self, d: u16) -> bool {
        d.wrapping_sub(self.near) < self.span
    }

    /// Whether no depth is a candidate.
    pub fn is_empty(&self) -> bool {
        self.span == 0
    }
}

/// Where one sample's ray meets the surface.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SurfaceDepth {
    /// Camera depth (z) of the meeting point, mm; 0 when the ray misses.
    pub depth_mm: f32,
    /// Height above the surface (along its normal) per mm of depth in front
    /// of it on this ray: |ray| · cos(incidence) for a ray of camera-z 1.
    pub height_per_mm: f32,
}

/// Depth noise of the sensor as a function of depth: σ(z) = a + b·z²
/// (Khoshelham & Elberink 2012), measured at calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthNoise {
    /// Constant term, mm.
    pub a_mm: f32,
    /// Quadratic term, 1/mm.
    pub b_per_mm: f32,
}

impl DepthNoise {
    /// σ at depth z (mm).
    pub fn sigma_mm(&self, z_mm: f32) -> f32 {
        self.a_mm + self.b_per_mm * z_mm * z_mm
    }
}

/// The candidate band above the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandSpec {
    /// Lowest height above the surface that is a candidate, mm (raised
    /// where the noise is larger, see `noise_sigmas`).
    pub low_mm: f32,
    /// Highest height above the surface that is a candidate, mm.
    pub high_mm: f32,
    /// The band starts at least this many noise σ above the surface.
    pub noise_sigmas: f32,
}

impl Default for BandSpec {
    fn default() -> Self {
        Self {
            low_mm: 3.0,
            high_mm: 80.0,
            noise_sigmas: 3.0,
        }
    }
}

/// The sample grid over an image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Grid {
    /// Image pixels between samples (1: every pixel).
    pub stride: u16,
    /// Samples per row.
    pub cols: u16,
    /// Sampled rows.
    pub rows: u16,
}

impl Grid {
    /// The grid of `stride` over a `width` x `height` image; `None` for a
    /// zero stride.
    pub fn new(width: u16, height: u16, stride: u16) -> Option<Self> {
        (stride > 0).then(|| Self {
            stride,
            cols: width.div_ceil(stride),
            rows: height.div_ceil(stride),
        })
    }

    /// Samples in the grid (the length of the caller's buffers).
    pub fn len(&self) -> usize {
        usize::from(self.cols) * usize::from(self.rows)
    }

    /// Whether the grid has no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Image pixel of sample (col, row).
    #[inline]
    pub fn pixel(&self, col: u16, row: u16) -> (u16, u16) {
        (
            col.saturating_mul(self.stride),
            row.saturating_mul(self.stride),
        )
    }
}

fn raw(mm: f32, unit_mm: f32, up: bool) -> u16 {
    let r = mm / unit_mm;
    let r = if up { libm::ceilf(r) } else { libm::floorf(r) };
    r.clamp(1.0, f32::from(u16::MAX)) as u16
}

/// The band of raw depths for a surface at camera depth `depth_mm` whose
/// heights grow by `height_per_mm` per mm of depth, with noise σ there.
fn band_for(s: &SurfaceDepth, spec: &BandSpec, sigma_mm: f32, unit_mm: f32) -> Band {
    if !(s.depth_mm > 0.0 && s.height_per_mm > 1e-3) {
        return Band::EMPTY;
    }
    let low = spec
        .low_mm
        .max(spec.noise_sigmas * sigma_mm * s.height_per_mm);
    let near_mm = s.depth_mm - spec.high_mm / s.height_per_mm;
    let far_mm = s.depth_mm - low / s.height_per_mm;
    if far_mm <= near_mm || far_mm <= 0.0 {
        return Band::EMPTY;
    }
    let near = raw(near_mm.max(unit_mm), unit_mm, true);
    let far = raw(far_mm, unit_mm, false);
    if far < near {
        return Band::EMPTY;
    }
    Band {
        near,
        span: (far - near).saturating_add(1),
    }
}

/// What [`fill_from_bspline`] and [`fill_from_background`] need besides the model.
#[derive(Debug, Clone, Copy)]
pub struct MapSetup<'a, const Q: usize> {
    /// Camera intrinsics.
    pub intrinsics: &'a Intrinsics,
    /// Camera frame to surface frame.
    pub to_surface: &'a RigidTransform,
    /// Q, in the surface frame: samples whose surface point lies outside get
    /// an empty band.
    pub workspace: &'a Region<Q>,
    /// The sample grid.
    pub grid: Grid,
    /// The candidate band.
    pub band: BandSpec,
    /// Depth unit of the frames, mm.
    pub depth_unit_mm: f32,
}

/// Fills `bands` and `depths` (one per grid sample) with where each sample's
/// ray meets the B-spline surface. Returns the number of samples whose ray
/// meets it inside the workspace.
pub fn fill_from_bspline<const Q: usize, const C: usize, const K: usize>(
    setup: &MapSetup<'_, Q>,
    surface: &BSplineSurface<C, K>,
    noise: &DepthNoise,
    bands: &mut [Band],
    depths: &mut [SurfaceDepth],
) -> usize {
    let g = setup.grid;
    let origin = setup.to_surface.translation;
    let mean_z = surface.control().iter().map(|c| c.z).sum::<f32>()
        / (surface.control().len().max(1) as f32);
    let mut inside = 0;
    let samples = (0..g.rows).flat_map(|r| (0..g.cols).map(move |c| (c, r)));
    for (((c, r), band), depth) in samples.zip(bands.iter_mut()).zip(depths.iter_mut()) {
        *band = Band::EMPTY;
        *depth = SurfaceDepth::default();
        let (x, y) = g.pixel(c, r);
        let (rx, ry) = setup.intrinsics.ray(f32::from(x), f32::from(y));
        let dir = setup.to_surface.rotation * Vector3::new(rx, ry, 1.0);
        let Some((t, uv)) = surface.ray_hit(&origin, &dir, mean_z) else {
            continue;
        };
        let hit = origin + dir * t;
        if !setup.workspace.contains(&hit.xy()) {
            continue;
        }
        let n = surface.normal(uv.x, uv.y);
        *depth = SurfaceDepth {
            depth_mm: t,
            height_per_mm: libm::fabsf(dir.dot(&n)),
        };
        *band = band_for(depth, &setup.band, noise.sigma_mm(t), setup.depth_unit_mm);
        if !band.is_empty() {
            inside += 1;
        }
    }
    inside
}

/// One sample of the per-pixel background model.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BackgroundPixel {
    /// Mean depth of the empty surface, mm (0: never read).
    pub mean_mm: f32,
    /// Standard deviation of the readings about the mean, mm.
    pub spread_mm: f32,
    /// Readings that went into the mean.
    pub count: u16,
}

/// Readings further than this many σ (at least [`MIN_SPREAD_MM`]) from a
/// first mean are outliers and left out of the second.
const OUTLIER_SIGMAS: f32 = 3.0;
/// Floor of the spread used to reject outliers, mm.
pub const MIN_SPREAD_MM: f32 = 1.0;

/// Mean and spread of each grid sample over `frames` of the empty surface,
/// missing readings ignored and outliers (beyond 3σ of a first pass)
/// rejected. `out` has one entry per grid sample.
pub fn fit_background(frames: &[DepthFrame<'_>], grid: Grid, out: &mut [BackgroundPixel]) {
    let samples = (0..grid.rows).flat_map(|r| (0..grid.cols).map(move |c| (c, r)));
    for ((c, r), px) in samples.zip(out.iter_mut()) {
        let (x, y) = grid.pixel(c, r);
        let readings = || frames.iter().filter_map(move |f| f.depth_mm(x, y));
        let stats = |keep: &dyn Fn(f32) -> bool| {
            let (mut n, mut s, mut s2) = (0u32, 0.0f64, 0.0f64);
            for d in readings().filter(|&d| keep(d)) {
                n += 1;
                s += f64::from(d);
                s2 += f64::from(d) * f64::from(d);
            }
            if n == 0 {
                return (0, 0.0, 0.0);
            }
            let mean = s / f64::from(n);
            let var = (s2 / f64::from(n) - mean * mean).max(0.0);
            (n, mean as f32, libm::sqrt(var) as f32)
        };
        let (n0, mean0, spread0) = stats(&|_| true);
        if n0 == 0 {
            *px = BackgroundPixel::default();
            continue;
        }
        let limit = OUTLIER_SIGMAS * spread0.max(MIN_SPREAD_MM);
        let (n, mean, spread) = stats(&|d| libm::fabsf(d - mean0) <= limit);
        *px = BackgroundPixel {
            mean_mm: mean,
            spread_mm: spread,
            count: n.min(u32::from(u16::MAX)) as u16,
        };
    }
}

/// Fills `bands` and `depths` from a background model: the surface is the
/// mean depth, its normal from the neighbouring samples, the band's bottom
/// `noise_sigmas` of that sample's own spread above it (at least `low_mm`).
pub fn fill_from_background<const Q: usize>(
    setup: &MapSetup<'_, Q>,
    background: &[BackgroundPixel],
    bands: &mut [Band],
    depths: &mut [SurfaceDepth],
) -> usize {
    let g = setup.grid;
    let cols = usize::from(g.cols);
    let point = |c: u16, r: u16| -> Option<Vector3<f32>> {
        let b = background.get(usize::from(r) * cols + usize::from(c))?;
        if b.mean_mm.is_nan() || b.mean_mm <= 0.0 {
            return None;
        }
        let (x, y) = g.pixel(c, r);
        Some(
            setup
                .intrinsics
                .deproject(f32::from(x), f32::from(y), b.mean_mm),
        )
    };
    let mut inside = 0;
    let samples = (0..g.rows).flat_map(|r| (0..g.cols).map(move |c| (c, r)));
    for (((c, r), band), depth) in samples.zip(bands.iter_mut()).zip(depths.iter_mut()) {
        *band = Band::EMPTY;
        *depth = SurfaceDepth::default();
        let Some(p) = point(c, r) else { continue };
        if !setup.workspace.contains(&setup.to_surface.apply(&p).xy()) {
            continue;
        }
        // Central differences where both neighbours exist, else one-sided.
        let along = |a: Option<Vector3<f32>>, b: Option<Vector3<f32>>| match (a, b) {
            (Some(a), Some(b)) => Some(b - a),
            (None, Some(b)) => Some(b - p),
            (Some(a), None) => Some(p - a),
            (None, None) => None,
        };
        let du = along(c.checked_sub(1).and_then(|c| point(c, r)), point(c + 1, r));
        let dv = along(r.checked_sub(1).and_then(|r| point(c, r)), point(c, r + 1));
        let (Some(du), Some(dv)) = (du, dv) else {
            continue;
        };
        let n = du.cross(&dv);
        let len = n.norm();
        if len.is_nan() || len <= 0.0 {
            continue;
        }
        let (x, y) = g.pixel(c, r);
        let (rx, ry) = setup.intrinsics.ray(f32::from(x), f32::from(y));
        let ray = Vector3::new(rx, ry, 1.0);
        let Some(spread) = background
            .get(usize::from(r) * cols + usize::from(c))
            .map(|b| b.spread_mm)
        else {
            continue;
        };
        *depth = SurfaceDepth {
            depth_mm: p.z,
            height_per_mm: libm::fabsf(ray.dot(&n)) / len,
        };
        *band = band_for(depth, &setup.band, spread, setup.depth_unit_mm);
        if !band.is_empty() {
            inside += 1;
        }
    }
    inside
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::geometry::Polygon;
    use nalgebra::{Matrix3, Vector2};

    #[test]
    fn bands_hold_the_heights_asked_for() {
        let b = band_for(
            &SurfaceDepth {
                depth_mm: 1000.0,
                height_per_mm: 1.0,
            },
            &BandSpec::default(),
            0.5,
            1.0,
        );
        assert_eq!((b.near, b.span), (920, 78));
        assert!(b.contains(920) && b.contains(997) && b.contains(950));
        assert!(!b.contains(919) && !b.contains(998) && !b.contains(0));
        assert!(!Band::EMPTY.contains(0) && !Band::EMPTY.contains(1));
        // Noisier: the bottom moves up to 3σ.
        let b = band_for(
            &SurfaceDepth {
                depth_mm: 1000.0,
                height_per_mm: 1.0,
            },
            &BandSpec::default(),
            2.0,
            1.0,
        );
        assert_eq!(b.near + b.span - 1, 994);
    }

    #[test]
    fn a_flat_background_gives_the_same_bands_as_the_plane_it_is() {
        let k = Intrinsics::pinhole(32, 24, 30.0, 30.0, 15.5, 11.5);
        // Camera 1 m above the surface looking straight down.
        let down = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        let to_surface = RigidTransform::new_checked(down, Vector3::new(0.0, 0.0, 1000.0)).unwrap();
        let big = 1e6;
        let q = Polygon::<4>::new_checked(&[
            Vector2::new(-big, -big),
            Vector2::new(big, -big),
            Vector2::new(big, big),
            Vector2::new(-big, big),
        ])
        .unwrap();
        let region = Region::new(q);
        let grid = Grid::new(32, 24, 2).unwrap();
        let setup = MapSetup {
            intrinsics: &k,
            to_surface: &to_surface,
            workspace: &region,
            grid,
            band: BandSpec::default(),
            depth_unit_mm: 1.0,
        };
        let mut pixels = [0u16; 32 * 24];
        pixels.fill(1000);
        let frame = DepthFrame::new_checked(&pixels, 32, 24, 32, 1.0).unwrap();
        let mut bg = [BackgroundPixel::default(); 16 * 12];
        fit_background(&[frame, frame], grid, &mut bg);
        assert!(bg.iter().all(|b| b.mean_mm == 1000.0 && b.count == 2));
        let mut bands = [Band::default(); 16 * 12];
        let mut depths = [SurfaceDepth::default(); 16 * 12];
        assert_eq!(
            fill_from_background(&setup, &bg, &mut bands, &mut depths),
            16 * 12
        );
        // At the image centre the ray is the normal.
        let centre = 6 * 16 + 8;
        assert!((depths[centre].height_per_mm - 1.0).abs() < 1e-3);
        assert!(bands[centre].contains(950) && !bands[centre].contains(999));
    }
}
