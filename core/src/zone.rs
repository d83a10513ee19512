//! Zone Z: the band of τh pixel rows above the horizon line L, and the
//! extraction of its 3D points.
//!
//! L is the zone's lower edge: with the camera a little higher than ideal
//! (TR-459 Fig. 2, "approximate" placement) fingertips touching nearest the
//! camera appear on L and the farthest touches τh rows above it. The band
//! follows L's slope, so each image column has its own base row.
//!
//! A pixel becomes a [`ZonePoint`] when its depth is in [τa, τc], its
//! surface-frame position lies inside the workspace polygon Q, and its height
//! above the plane P lies in the band where fingertips are looked for.

use heapless::Vec;
use nalgebra::{Vector2, Vector3};

use crate::camera::Intrinsics;
use crate::config::{MAX_ZONE_SEGMENTS, MAX_ZONE_WIDTH};
use crate::frame::DepthFrame;
use crate::geometry::{Region, RigidTransform};
use crate::stats::FrameStats;

/// Why a zone was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ZoneError {
    /// The two points of L are not finite or are one above the other.
    BadLine,
    /// τh is zero.
    NoRows,
    /// The image is wider than [`MAX_ZONE_WIDTH`].
    TooWide,
    /// L crosses more than [`MAX_ZONE_SEGMENTS`] image rows.
    TooSteep,
    /// The depth range is empty, negative or not finite.
    BadDepthRange,
    /// The height band is empty or not finite.
    BadHeightBand,
}

impl core::fmt::Display for ZoneError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::BadLine => "horizon line needs two finite points with different x",
            Self::NoRows => "zone must have at least one row",
            Self::TooWide => "image is wider than the core's zone capacity",
            Self::TooSteep => "horizon line is too steep for the core's zone capacity",
            Self::BadDepthRange => "depth range must satisfy 0 < min < max",
            Self::BadHeightBand => "height band must satisfy low < high, finite",
        })
    }
}

impl core::error::Error for ZoneError {}

/// What defines the zone, as stored in a calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneSpec {
    /// Two image points (u, v) on the horizon line L.
    pub line: [(f32, f32); 2],
    /// τh: rows above L.
    pub rows: u16,
    /// τa: nearest usable depth, mm.
    pub min_depth_mm: f32,
    /// τc: farthest usable depth, mm.
    pub max_depth_mm: f32,
    /// Lowest height above P that a zone point may have, mm (negative: below
    /// the plane, to allow for noise and calibration error).
    pub band_low_mm: f32,
    /// Highest height above P that a zone point may have, mm.
    pub band_high_mm: f32,
}

/// A pixel of the zone that passed every test, with its position on the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZonePoint {
    /// Image column.
    pub col: u16,
    /// Rows above L (0 on L).
    pub level: u16,
    /// Image row.
    pub row: u16,
    /// Depth along the optical axis, mm.
    pub depth_mm: f32,
    /// Surface-frame position, mm (z is the height above P).
    pub surface: Vector3<f32>,
}

/// A run of image columns in which L lies on one row: the zone reads each
/// run as a contiguous slice of every image row it covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Segment {
    /// First column.
    start: u16,
    /// One past the last column.
    end: u16,
    /// Image row of L in these columns (may lie outside the image).
    base_row: i32,
}

/// The zone, ready to read frames of one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Zone {
    spec: ZoneSpec,
    width: u16,
    segments: Vec<Segment, MAX_ZONE_SEGMENTS>,
}

impl Zone {
    /// Validates `spec` for images of `intrinsics` and precomputes L's row per column.
    pub fn new_checked(spec: ZoneSpec, intrinsics: &Intrinsics) -> Result<Self, ZoneError> {
        let [(x0, y0), (x1, y1)] = spec.line;
        if ![x0, y0, x1, y1].iter().all(|v| v.is_finite()) || libm::fabsf(x1 - x0) < 1.0 {
            return Err(ZoneError::BadLine);
        }
        if spec.rows == 0 {
            return Err(ZoneError::NoRows);
        }
        if !(spec.min_depth_mm > 0.0
            && spec.min_depth_mm < spec.max_depth_mm
            && spec.max_depth_mm.is_finite())
        {
            return Err(ZoneError::BadDepthRange);
        }
        if !(spec.band_low_mm.is_finite()
            && spec.band_high_mm.is_finite()
            && spec.band_low_mm < spec.band_high_mm)
        {
            return Err(ZoneError::BadHeightBand);
        }
        if usize::from(intrinsics.width) > MAX_ZONE_WIDTH {
            return Err(ZoneError::TooWide);
        }
        let slope = (y1 - y0) / (x1 - x0);
        let mut segments: Vec<Segment, MAX_ZONE_SEGMENTS> = Vec::new();
        for col in 0..intrinsics.width {
            let row = libm::roundf(y0 + slope * (f32::from(col) - x0));
            // Clamp far outside values; such columns simply have no zone pixels.
            let base_row = row.clamp(-1.0e6, 1.0e6) as i32;
            match segments.last_mut() {
                Some(last) if last.base_row == base_row => last.end = col + 1,
                _ => segments
                    .push(Segment {
                        start: col,
                        end: col + 1,
                        base_row,
                    })
                    .map_err(|_| ZoneError::TooSteep)?,
            }
        }
        Ok(Self {
            spec,
            width: intrinsics.width,
            segments,
        })
    }

    /// The specification this zone was built from.
    pub fn spec(&self) -> &ZoneSpec {
        &self.spec
    }

    /// Number of columns (the image width).
    pub fn width(&self) -> u16 {
        self.width
    }

    /// Image row of cell (col, level), if it lies inside an image of `height` rows.
    #[inline]
    pub fn row_of(&self, col: u16, level: u16, height: u16) -> Option<u16> {
        let i = self.segments.partition_point(|s| s.end <= col);
        let segment = self.segments.get(i).filter(|s| s.start <= col)?;
        Self::image_row(segment, level, height)
    }

    /// The zone's pixels at `level` in images of `height` rows, as runs of
    /// columns `start..end` on one image row: `(row, start, end)`.
    pub fn runs(&self, level: u16, height: u16) -> impl Iterator<Item = (u16, u16, u16)> + '_ {
        self.segments
            .iter()
            .filter_map(move |s| Some((Self::image_row(s, level, height)?, s.start, s.end)))
    }

    fn image_row(segment: &Segment, level: u16, height: u16) -> Option<u16> {
        u16::try_from(segment.base_row - i32::from(level))
            .ok()
            .filter(|r| *r < height)
    }

    /// Number of image pixels in the zone for images of `height` rows.
    pub fn pixel_count(&self, height: u16) -> u32 {
        (0..self.spec.rows)
            .map(|level| {
                (0..self.width())
                    .filter(|&c| self.row_of(c, level, height).is_some())
                    .count() as u32
            })
            .sum()
    }
}

/// The surface geometry a zone point is tested against.
#[derive(Debug, Clone, Copy)]
pub struct SurfaceGeometry<'a, const Q: usize> {
    /// Camera intrinsics.
    pub intrinsics: &'a Intrinsics,
    /// Camera to surface frame.
    pub to_surface: &'a RigidTransform,
    /// Workspace polygon Q, mm.
    pub workspace: &'a Region<Q>,
}

/// Reads the zone of `frame` into `points`, in order of level then column
/// (the order [`crate::ccl::label`] expects).
///
/// Points beyond the capacity of `points` are counted in
/// `stats.points_dropped`; the frame goes on.
pub fn extract<const P: usize, const Q: usize>(
    frame: &DepthFrame<'_>,
    zone: &Zone,
    geometry: &SurfaceGeometry<'_, Q>,
    points: &mut Vec<ZonePoint, P>,
    stats: &mut FrameStats,
) {
    points.clear();
    let spec = &zone.spec;
    let unit = frame.depth_unit_mm();
    // Depth range in raw counts, so that rejecting a pixel is one integer compare.
    let min_raw = libm::ceilf(spec.min_depth_mm / unit).clamp(1.0, 65535.0) as u16;
    let max_raw = libm::floorf(spec.max_depth_mm / unit).clamp(0.0, 65535.0) as u16;
    let cam = geometry.intrinsics;
    let r = &geometry.to_surface.rotation;
    let t = &geometry.to_surface.translation;
    let (col_x, col_y, col_z) = (
        r.column(0).into_owned(),
        r.column(1).into_owned(),
        r.column(2).into_owned(),
    );

    let (inv_fx, inv_fy) = (1.0 / cam.fx, 1.0 / cam.fy);
    // Pixels with no reading (0) wrap around above the span: one compare per pixel.
    let span = max_raw.wrapping_sub(min_raw);
    if min_raw > max_raw {
        return;
    }
    for level in 0..spec.rows {
        for (row, start, end) in zone.runs(level, frame.height()) {
            let ry_row = (f32::from(row) - cam.cy) * inv_fy;
            let Some(pixels) = frame
                .row(row)
                .and_then(|r| r.get(usize::from(start)..usize::from(end)))
            else {
                continue;
            };
            stats.pixels_read = stats.pixels_read.saturating_add(u32::from(end - start));
            // Most of the zone is empty or out of range: test 16 pixels at a
            // time with a compare the compiler vectorises, and look closer
            // only at chunks that hold a reading in range.
            let in_range = |raw: u16| raw.wrapping_sub(min_raw) <= span;
            for (chunk_start, chunk) in (start..).step_by(CHUNK).zip(pixels.chunks(CHUNK)) {
                if !chunk.iter().fold(false, |any, &raw| any | in_range(raw)) {
                    continue;
                }
                for (col, &raw) in (chunk_start..).zip(chunk) {
                    if !in_range(raw) {
                        continue;
                    }
                    stats.in_range = stats.in_range.saturating_add(1);
                    let depth_mm = f32::from(raw) * unit;
                    let (rx, ry) = match cam.distortion {
                        None => ((f32::from(col) - cam.cx) * inv_fx, ry_row),
                        Some(_) => cam.ray(f32::from(col), f32::from(row)),
                    };
                    // R * (rx, ry, 1) * depth + t, without building the camera-frame point.
                    let surface = (col_x * rx + col_y * ry + col_z) * depth_mm + t;
                    if surface.z < spec.band_low_mm || surface.z > spec.band_high_mm {
                        continue;
                    }
                    let xy = Vector2::new(surface.x, surface.y);
                    if !geometry.workspace.contains(&xy) {
                        continue;
                    }
                    let point = ZonePoint {
                        col,
                        level,
                        row,
                        depth_mm,
                        surface,
                    };
                    if points.push(point).is_err() {
                        stats.points_dropped = stats.points_dropped.saturating_add(1);
                    } else {
                        stats.points_kept = stats.points_kept.saturating_add(1);
                    }
                }
            }
        }
    }
}

/// Pixels tested at once for "any reading in range".
const CHUNK: usize = 16;

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::geometry::Polygon;
    use nalgebra::Matrix3;

    const W: u16 = 64;
    const H: u16 = 48;

    fn camera() -> Intrinsics {
        Intrinsics::pinhole(W, H, 60.0, 60.0, 31.5, 23.5)
    }

    /// A level camera 50 mm above the surface, looking along the surface's +y.
    fn level() -> RigidTransform {
        RigidTransform::new_checked(
            Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0),
            Vector3::new(0.0, 0.0, 50.0),
        )
        .unwrap()
    }

    fn spec() -> ZoneSpec {
        ZoneSpec {
            line: [(0.0, 25.0), (63.0, 24.0)],
            rows: 4,
            min_depth_mm: 500.0,
            max_depth_mm: 2000.0,
            band_low_mm: -10.0,
            band_high_mm: 100.0,
        }
    }

    fn square(half: f32) -> Region<4> {
        Region::new(
            Polygon::new_checked(&[
                Vector2::new(-half, 0.0),
                Vector2::new(half, 0.0),
                Vector2::new(half, 5000.0),
                Vector2::new(-half, 5000.0),
            ])
            .unwrap(),
        )
    }

    #[test]
    fn band_follows_the_slope_of_l_and_lies_above_it() {
        let zone = Zone::new_checked(spec(), &camera()).unwrap();
        assert_eq!(zone.row_of(0, 0, H), Some(25));
        assert_eq!(zone.row_of(0, 3, H), Some(22));
        assert_eq!(zone.row_of(63, 0, H), Some(24));
        assert_eq!(
            zone.row_of(32, 0, H),
            Some(24),
            "L's row is rounded per column"
        );
        assert_eq!(zone.pixel_count(H), 4 * 64);
        assert_eq!(
            zone.row_of(0, 0, 20),
            None,
            "rows outside the image are not in the zone"
        );
        assert_eq!(
            zone.pixel_count(24),
            32 + 64 + 64,
            "only the image's part of the band is read"
        );
    }

    #[test]
    fn bad_zones_are_refused() {
        let cam = camera();
        let vertical = ZoneSpec {
            line: [(5.0, 0.0), (5.0, 40.0)],
            ..spec()
        };
        assert_eq!(Zone::new_checked(vertical, &cam), Err(ZoneError::BadLine));
        assert_eq!(
            Zone::new_checked(ZoneSpec { rows: 0, ..spec() }, &cam),
            Err(ZoneError::NoRows)
        );
        let wide = Intrinsics::pinhole(2000, 10, 60.0, 60.0, 1000.0, 5.0);
        assert_eq!(Zone::new_checked(spec(), &wide), Err(ZoneError::TooWide));
        let steep = Intrinsics::pinhole(1280, 2000, 60.0, 60.0, 640.0, 1000.0);
        let line = [(0.0, 0.0), (1279.0, 1279.0)];
        assert_eq!(
            Zone::new_checked(ZoneSpec { line, ..spec() }, &steep),
            Err(ZoneError::TooSteep)
        );
        assert_eq!(
            Zone::new_checked(
                ZoneSpec {
                    min_depth_mm: 3000.0,
                    ..spec()
                },
                &cam
            ),
            Err(ZoneError::BadDepthRange)
        );
        assert_eq!(
            Zone::new_checked(
                ZoneSpec {
                    band_low_mm: f32::NAN,
                    ..spec()
                },
                &cam
            ),
            Err(ZoneError::BadHeightBand)
        );
    }

    #[test]
    fn extraction_keeps_only_in_range_in_workspace_in_band_zone_pixels() {
        let cam = camera();
        let zone = Zone::new_checked(spec(), &cam).unwrap();
        let to_surface = level();
        let mut pixels = [0u16; W as usize * H as usize];
        let mut set = |col: u16, row: u16, d: u16| {
            pixels[usize::from(row) * usize::from(W) + usize::from(col)] = d
        };
        let row0 = |col: u16| zone.row_of(col, 0, H).unwrap();
        set(28, row0(28), 1000); // kept
        set(29, row0(29) - 1, 1000); // kept (level 1)
        set(30, row0(30), 300); // too near
        set(31, row0(31), 2500); // too far
        set(33, row0(33) - 10, 1000); // above the zone
        set(60, row0(60), 1000); // outside Q (x ≈ +480 mm)
        let frame = DepthFrame::new_checked(&pixels, W, H, usize::from(W), 1.0).unwrap();
        let workspace = square(300.0);
        let geometry = SurfaceGeometry {
            intrinsics: &cam,
            to_surface: &to_surface,
            workspace: &workspace,
        };
        let mut points: Vec<ZonePoint, 16> = Vec::new();
        let mut stats = FrameStats::default();
        extract(&frame, &zone, &geometry, &mut points, &mut stats);
        assert_eq!(stats.pixels_read, 4 * 64);
        assert_eq!(stats.in_range, 3);
        assert_eq!(points.len(), 2);
        assert_eq!((points[0].col, points[0].level), (28, 0));
        assert_eq!((points[1].col, points[1].level), (29, 1));
        // Surface height: 50 mm camera height minus the ray's drop over 1 m.
        let expected_z = 50.0 - (f32::from(row0(28)) - 23.5) / 60.0 * 1000.0;
        assert!((points[0].surface.z - expected_z).abs() < 1e-3);
        assert!((points[0].surface.y - 1000.0).abs() < 1e-3);

        // A narrower height band drops them; a full point buffer counts the overflow.
        let narrow = Zone::new_checked(
            ZoneSpec {
                band_high_mm: expected_z - 1.0,
                ..spec()
            },
            &cam,
        )
        .unwrap();
        extract(&frame, &narrow, &geometry, &mut points, &mut stats);
        assert!(points.iter().all(|p| p.surface.z <= expected_z - 1.0));
        let mut tiny: Vec<ZonePoint, 1> = Vec::new();
        let mut stats = FrameStats::default();
        extract(&frame, &zone, &geometry, &mut tiny, &mut stats);
        assert_eq!((stats.points_kept, stats.points_dropped), (1, 1));
    }
}
