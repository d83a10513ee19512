//! Several sensors as one surface (TR-459 Sec. 3.3).
//!
//! Each sensor k is calibrated on its own into the shared display frame
//! (Hk maps its surface xy to display u, v; Qk is its workspace). A fingertip
//! in an overlap On (inside two or more Qk) is seen by each of those sensors;
//! detections there that are closer than τo are merged into one, so the single
//! tracker downstream sees one finger, and a finger that moves from one
//! sensor's area into another's keeps its touch id.
//!
//! The merge weights each sensor by how well it sees that point: a lateral
//! sensor measures a fingertip's position along its line of sight from depth
//! (noise growing with the square of the range) and across it from the pixel
//! grid (growing with the range). Each detection gets that covariance, carried
//! into display coordinates through the Jacobian of Hk, and the merged point is
//! the information-weighted mean: where two sensors look from different
//! directions, each corrects the other's weak axis.

use heapless::Vec;
use nalgebra::{Matrix2, Vector2};

use crate::config::{MAX_POLYGON, MAX_SENSORS};
use crate::geometry::{GeometryError, Homography, Polygon};
use crate::tracker::Detection;

/// Why sensors cannot be fused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FusionError {
    /// A sensor's homography has no inverse.
    SingularHomography(u8),
    /// A sensor's workspace does not map to a simple display polygon.
    Workspace(u8, GeometryError),
    /// Two sensors have the same number.
    DuplicateSensor(u8),
    /// More sensors than the fusion's capacity.
    TooManySensors,
    /// The named setting is not finite and positive.
    Config(&'static str),
}

impl core::fmt::Display for FusionError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::SingularHomography(s) => write!(f, "sensor {s}: homography has no inverse"),
            Self::Workspace(s, e) => write!(f, "sensor {s}: workspace in display: {e}"),
            Self::DuplicateSensor(s) => write!(f, "sensor {s} is given twice"),
            Self::TooManySensors => write!(f, "more than {MAX_SENSORS} sensors"),
            Self::Config(name) => write!(f, "fusion setting `{name}` must be finite and > 0"),
        }
    }
}

impl core::error::Error for FusionError {}

/// What fusion needs to know of one sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorGeometry<const Q: usize = MAX_POLYGON> {
    sensor: u8,
    camera_xy: Vector2<f32>,
    homography: Homography,
    inverse: Homography,
    workspace: Polygon<Q>,
}

impl<const Q: usize> SensorGeometry<Q> {
    /// Sensor `sensor` with its camera at `camera_xy` (its surface frame, mm),
    /// its Hk, and its workspace Qk (surface mm), which is mapped into the
    /// display once here.
    pub fn new_checked(
        sensor: u8,
        camera_xy: Vector2<f32>,
        homography: Homography,
        workspace_mm: &Polygon<Q>,
    ) -> Result<Self, FusionError> {
        let inverse = homography
            .inverse()
            .ok_or(FusionError::SingularHomography(sensor))?;
        let mut display: Vec<Vector2<f32>, Q> = Vec::new();
        for p in workspace_mm.vertices() {
            let uv = homography
                .apply(p)
                .ok_or(FusionError::Workspace(sensor, GeometryError::NotFinite))?;
            let _ = display.push(uv); // as many as `workspace_mm` has, ≤ Q
        }
        let workspace =
            Polygon::new_checked(&display).map_err(|e| FusionError::Workspace(sensor, e))?;
        if !camera_xy.iter().all(|c| c.is_finite()) {
            return Err(FusionError::Config("camera_xy"));
        }
        Ok(Self {
            sensor,
            camera_xy,
            homography,
            inverse,
            workspace,
        })
    }

    /// The sensor's number.
    pub fn sensor(&self) -> u8 {
        self.sensor
    }

    /// Qk in display coordinates.
    pub fn workspace(&self) -> &Polygon<Q> {
        &self.workspace
    }
}

/// Fusion settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionConfig {
    /// τo: detections of different sensors closer than this (display pixels)
    /// inside an overlap are one fingertip.
    pub merge_distance_px: f32,
    /// Position noise along the line of sight at 1 m, mm; grows with range².
    pub along_sigma_mm_at_1m: f32,
    /// Position noise across the line of sight at 1 m, mm; grows with range.
    pub across_sigma_mm_at_1m: f32,
}

impl Default for FusionConfig {
    /// τo of 30 display pixels (about 30 mm at the usual 1 mm/px, more than
    /// two sensors disagree by and less than two fingertips are apart); an
    /// Xtion-class sensor's noise.
    fn default() -> Self {
        Self {
            merge_distance_px: 30.0,
            along_sigma_mm_at_1m: 1.5,
            across_sigma_mm_at_1m: 0.6,
        }
    }
}

impl FusionConfig {
    /// Checks every setting is finite and positive.
    pub fn new_checked(self) -> Result<Self, FusionError> {
        let ok = |v: f32| v.is_finite() && v > 0.0;
        if !ok(self.merge_distance_px) {
            return Err(FusionError::Config("merge_distance_px"));
        }
        if !ok(self.along_sigma_mm_at_1m) {
            return Err(FusionError::Config("along_sigma_mm_at_1m"));
        }
        if !ok(self.across_sigma_mm_at_1m) {
            return Err(FusionError::Config("across_sigma_mm_at_1m"));
        }
        Ok(self)
    }
}

/// What one fusion step did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FusionStats {
    /// Detections that were merged into another sensor's.
    pub merged: u16,
    /// Detections dropped because the output was full, or from a sensor
    /// fusion does not know.
    pub dropped: u16,
}

/// The sensors of one surface.
#[derive(Debug, Clone, PartialEq)]
pub struct Fusion<const S: usize = MAX_SENSORS, const Q: usize = MAX_POLYGON> {
    sensors: Vec<SensorGeometry<Q>, S>,
    config: FusionConfig,
}

/// A detection on its way through a fusion step.
#[derive(Clone, Copy)]
struct Item {
    detection: Detection,
    /// Inverse covariance in display coordinates.
    information: Matrix2<f32>,
    /// Bit k: inside sensor k's workspace (k in `sensors` order).
    inside: u32,
    /// Bit of its own sensor.
    own: u32,
    taken: bool,
}

impl Item {
    /// Whether `self` and `other` (of another sensor) may be one fingertip:
    /// one of them lies where both sensors see. Either will do, so that a
    /// fingertip on the edge of an overlap, where the two sensors disagree
    /// about which side it is on, is still seen once.
    fn shares_overlap(&self, other: &Item) -> bool {
        let both = self.own | other.own;
        self.own != other.own && (self.inside & both == both || other.inside & both == both)
    }
}

impl<const S: usize, const Q: usize> Fusion<S, Q> {
    /// Fusion of `sensors` (numbers distinct) with checked settings.
    pub fn new_checked(
        sensors: &[SensorGeometry<Q>],
        config: FusionConfig,
    ) -> Result<Self, FusionError> {
        let config = config.new_checked()?;
        let mut kept: Vec<SensorGeometry<Q>, S> = Vec::new();
        for s in sensors {
            if kept.iter().any(|k| k.sensor == s.sensor) {
                return Err(FusionError::DuplicateSensor(s.sensor));
            }
            kept.push(s.clone())
                .map_err(|_| FusionError::TooManySensors)?;
        }
        Ok(Self {
            sensors: kept,
            config,
        })
    }

    /// The sensors.
    pub fn sensors(&self) -> &[SensorGeometry<Q>] {
        &self.sensors
    }

    /// Whether display point `uv` lies in an overlap On (two or more Qk).
    pub fn in_overlap(&self, uv: &Vector2<f32>) -> bool {
        self.inside(uv).count_ones() >= 2
    }

    /// Bit k set: `uv` is inside sensor k's workspace.
    fn inside(&self, uv: &Vector2<f32>) -> u32 {
        self.sensors
            .iter()
            .enumerate()
            .filter(|(_, s)| s.workspace.contains(uv))
            .fold(0, |bits, (k, _)| bits | bit(k))
    }

    /// Merges one time step's detections of every sensor (each tagged with
    /// its sensor) into `out`: one detection per fingertip.
    pub fn fuse<const D: usize>(
        &self,
        detections: &[Detection],
        out: &mut Vec<Detection, D>,
    ) -> FusionStats {
        let mut stats = FusionStats::default();
        let mut items: Vec<Item, D> = Vec::new();
        for d in detections {
            let Some(item) = self.item(d) else {
                stats.dropped = stats.dropped.saturating_add(1);
                continue;
            };
            if items.push(item).is_err() {
                stats.dropped = stats.dropped.saturating_add(1);
            }
        }
        for i in 0..items.len() {
            let Some(mut seed) = items.get(i).copied().filter(|it| !it.taken) else {
                continue;
            };
            let mut members = seed;
            if seed.inside.count_ones() >= 2 || items.iter().any(|o| seed.shares_overlap(o)) {
                members = self.gather(&mut items, i, &mut seed, &mut stats);
            }
            if out.push(self.merged(&seed, &members)).is_err() {
                stats.dropped = stats.dropped.saturating_add(1);
            }
        }
        stats
    }

    /// Takes, from each other sensor, the untaken detection nearest to item
    /// `i` within τo that shares an overlap with it, when `i` is its nearest
    /// in turn (mutual nearest neighbours: two fingers side by side in an
    /// overlap are not crossed).
    /// Returns the information-weighted sums in an `Item`'s shape.
    fn gather<const D: usize>(
        &self,
        items: &mut Vec<Item, D>,
        i: usize,
        seed: &mut Item,
        stats: &mut FusionStats,
    ) -> Item {
        let tau2 = self.config.merge_distance_px * self.config.merge_distance_px;
        let d2 =
            |a: &Detection, b: &Detection| (a.u - b.u) * (a.u - b.u) + (a.v - b.v) * (a.v - b.v);
        let nearest = |items: &Vec<Item, D>, to: &Item, sensor: u8| {
            items
                .iter()
                .enumerate()
                .filter(|(_, it)| !it.taken && it.detection.sensor == sensor)
                .filter(|(_, it)| it.shares_overlap(to))
                .map(|(k, it)| (k, d2(&to.detection, &it.detection)))
                .filter(|&(_, dist)| dist < tau2)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(k, _)| k)
        };
        if let Some(it) = items.get_mut(i) {
            it.taken = true;
        }
        let mut sum = Sum::of(seed);
        for s in self.sensors.iter().map(|s| s.sensor) {
            if s == seed.detection.sensor {
                continue;
            }
            let Some(k) = nearest(items, seed, s) else {
                continue;
            };
            let Some(candidate) = items.get(k).copied() else {
                continue;
            };
            // Mutual: `i` must be the candidate's nearest of the seed's sensor.
            if let Some(it) = items.get_mut(i) {
                it.taken = false;
            }
            let back = nearest(items, &candidate, seed.detection.sensor);
            if let Some(it) = items.get_mut(i) {
                it.taken = true;
            }
            if back != Some(i) {
                continue;
            }
            if let Some(it) = items.get_mut(k) {
                it.taken = true;
            }
            sum.add(&candidate);
            stats.merged = stats.merged.saturating_add(1);
            // The best-placed sensor speaks for the merged detection.
            if det(&candidate.information) > det(&seed.information) {
                *seed = candidate;
            }
        }
        sum.item(seed)
    }

    /// The output detection of a group: its weighted position and height, in
    /// the surface frame of the best-placed sensor (`seed`).
    fn merged(&self, seed: &Item, members: &Item) -> Detection {
        let uv = Vector2::new(members.detection.u, members.detection.v);
        let xy = self
            .sensors
            .iter()
            .find(|s| s.sensor == seed.detection.sensor)
            .and_then(|s| s.inverse.apply(&uv))
            .filter(|xy| xy.iter().all(|c| c.is_finite()))
            .unwrap_or(Vector2::new(seed.detection.x_mm, seed.detection.y_mm));
        Detection {
            u: uv.x,
            v: uv.y,
            x_mm: xy.x,
            y_mm: xy.y,
            height_mm: members.detection.height_mm,
            touching: members.detection.touching,
            lifted: members.detection.lifted,
            sensor: seed.detection.sensor,
        }
    }

    /// A detection with its covariance; `None` for an unknown sensor.
    fn item(&self, d: &Detection) -> Option<Item> {
        let (k, s) = self
            .sensors
            .iter()
            .enumerate()
            .find(|(_, s)| s.sensor == d.sensor)?;
        let uv = Vector2::new(d.u, d.v);
        let xy = Vector2::new(d.x_mm, d.y_mm);
        Some(Item {
            detection: *d,
            information: self.information(s, &xy),
            inside: self.inside(&uv),
            own: bit(k),
            taken: false,
        })
    }

    /// Inverse covariance (display px⁻²) of sensor `s`'s estimate at `xy`.
    fn information(&self, s: &SensorGeometry<Q>, xy: &Vector2<f32>) -> Matrix2<f32> {
        let ray = xy - s.camera_xy;
        let range_m = (ray.norm() * 1e-3).max(0.05);
        let along = ray.try_normalize(1e-6).unwrap_or(Vector2::new(1.0, 0.0));
        let across = Vector2::new(-along.y, along.x);
        let sa = self.config.along_sigma_mm_at_1m * range_m * range_m;
        let sc = self.config.across_sigma_mm_at_1m * range_m;
        let cov_xy =
            along * along.transpose() * (sa * sa) + across * across.transpose() * (sc * sc);
        let j = jacobian(&s.homography, xy);
        let cov_uv = j * cov_xy * j.transpose();
        cov_uv.try_inverse().unwrap_or(Matrix2::zeros())
    }
}

/// Information-weighted sums of a group of detections.
struct Sum {
    information: Matrix2<f32>,
    weighted_uv: Vector2<f32>,
    height: f32,
    weight: f32,
    touching: bool,
    lifted: bool,
}

impl Sum {
    fn of(it: &Item) -> Self {
        let mut sum = Self {
            information: Matrix2::zeros(),
            weighted_uv: Vector2::zeros(),
            height: 0.0,
            weight: 0.0,
            touching: false,
            lifted: true,
        };
        sum.add(it);
        sum
    }

    fn add(&mut self, it: &Item) {
        let d = &it.detection;
        self.information += it.information;
        self.weighted_uv += it.information * Vector2::new(d.u, d.v);
        let w = it.information.trace();
        self.height += w * d.height_mm;
        self.weight += w;
        // Either sensor seeing contact is contact: a start still needs the
        // tracker's dwell, and a miss is the costlier error at a seam.
        self.touching |= d.touching;
        // Lifted only when every sensor sees it lifted.
        self.lifted &= d.lifted;
    }

    /// The sums as an item shaped like `seed` (position, height, touching).
    fn item(&self, seed: &Item) -> Item {
        let uv = self
            .information
            .try_inverse()
            .map(|cov| cov * self.weighted_uv)
            .filter(|uv| uv.iter().all(|c| c.is_finite()))
            .unwrap_or(Vector2::new(seed.detection.u, seed.detection.v));
        let height = if self.weight > 0.0 {
            self.height / self.weight
        } else {
            seed.detection.height_mm
        };
        Item {
            detection: Detection {
                u: uv.x,
                v: uv.y,
                height_mm: height,
                touching: self.touching,
                lifted: self.lifted,
                ..seed.detection
            },
            ..*seed
        }
    }
}

/// Bit `k` of a sensor mask (sensors past the 32nd share no overlaps).
fn bit(k: usize) -> u32 {
    u32::try_from(k)
        .ok()
        .and_then(|k| 1u32.checked_shl(k))
        .unwrap_or(0)
}

fn det(m: &Matrix2<f32>) -> f32 {
    m.determinant()
}

/// d(u, v)/d(x, y) of `h` at `xy`.
fn jacobian(h: &Homography, xy: &Vector2<f32>) -> Matrix2<f32> {
    let m = h.matrix();
    let (x, y) = (xy.x, xy.y);
    let nu = m.m11 * x + m.m12 * y + m.m13;
    let nv = m.m21 * x + m.m22 * y + m.m23;
    let w = m.m31 * x + m.m32 * y + m.m33;
    if libm::fabsf(w) < 1e-9 {
        return Matrix2::zeros();
    }
    let w2 = w * w;
    Matrix2::new(
        (m.m11 * w - m.m31 * nu) / w2,
        (m.m12 * w - m.m32 * nu) / w2,
        (m.m21 * w - m.m31 * nv) / w2,
        (m.m22 * w - m.m32 * nv) / w2,
    )
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    /// Two sensors 1200 mm apart on the near edge, both looking along +y;
    /// display = surface mm (identity H); each covers its half plus 100 mm.
    fn two() -> Fusion<4, 8> {
        let h = Homography::new_checked(Matrix3::identity()).unwrap();
        let rect = |x0: f32, x1: f32| {
            Polygon::<8>::new_checked(&[
                Vector2::new(x0, 1000.0),
                Vector2::new(x1, 1000.0),
                Vector2::new(x1, 2000.0),
                Vector2::new(x0, 2000.0),
            ])
            .unwrap()
        };
        let a = SensorGeometry::new_checked(0, Vector2::new(-600.0, 0.0), h, &rect(-1200.0, 100.0))
            .unwrap();
        let b = SensorGeometry::new_checked(1, Vector2::new(600.0, 0.0), h, &rect(-100.0, 1200.0))
            .unwrap();
        Fusion::new_checked(&[a, b], FusionConfig::default()).unwrap()
    }

    fn at(sensor: u8, u: f32, v: f32) -> Detection {
        Detection {
            u,
            v,
            x_mm: u,
            y_mm: v,
            height_mm: 1.0,
            touching: true,
            lifted: false,
            sensor,
        }
    }

    fn fuse(f: &Fusion<4, 8>, d: &[Detection]) -> (Vec<Detection, 16>, FusionStats) {
        let mut out = Vec::new();
        let stats = f.fuse(d, &mut out);
        (out, stats)
    }

    #[test]
    fn one_fingertip_seen_twice_in_the_overlap_is_one_detection() {
        let (out, stats) = fuse(&two(), &[at(0, 0.0, 1500.0), at(1, 8.0, 1502.0)]);
        assert_eq!(out.len(), 1);
        assert_eq!(stats.merged, 1);
        assert!(out[0].u > 0.0 && out[0].u < 8.0, "{:?}", out[0]);
    }

    #[test]
    fn detections_outside_the_overlap_are_never_merged() {
        let (out, stats) = fuse(&two(), &[at(0, -150.0, 1500.0), at(1, -130.0, 1500.0)]);
        assert_eq!((out.len(), stats.merged), (2, 0));
    }

    #[test]
    fn a_fingertip_on_the_edge_of_the_overlap_is_seen_once() {
        // Sensor 0 puts it just inside the overlap, sensor 1 just outside.
        let (out, stats) = fuse(&two(), &[at(0, -97.0, 1500.0), at(1, -103.0, 1500.0)]);
        assert_eq!((out.len(), stats.merged), (1, 1));
        let (out, _) = fuse(&two(), &[at(1, -103.0, 1500.0), at(0, -97.0, 1500.0)]);
        assert_eq!(out.len(), 1, "whichever comes first");
    }

    #[test]
    fn two_fingertips_of_one_sensor_stay_two() {
        let (out, _) = fuse(&two(), &[at(0, 0.0, 1500.0), at(0, 10.0, 1500.0)]);
        assert_eq!(out.len(), 2);
    }

    #[test]
    fn side_by_side_fingers_pair_with_their_own_twins() {
        // Two fingertips 25 mm apart, each seen by both sensors with 3 mm
        // disagreement: nearest pairs, never crossed.
        let d = [
            at(0, -12.0, 1500.0),
            at(0, 13.0, 1500.0),
            at(1, 15.0, 1500.0),
            at(1, -10.0, 1500.0),
        ];
        let (out, stats) = fuse(&two(), &d);
        assert_eq!((out.len(), stats.merged), (2, 2));
        let mut us: Vec<f32, 4> = out.iter().map(|d| d.u).collect();
        us.sort_unstable_by(f32::total_cmp);
        assert!(
            (us[0] + 11.0).abs() < 2.0 && (us[1] - 14.0).abs() < 2.0,
            "{us:?}"
        );
    }

    #[test]
    fn the_nearer_sensor_weighs_more_and_speaks_for_the_merge() {
        // At x = 85 sensor 1 (at +600) is nearer than sensor 0 (at -600).
        let (out, _) = fuse(&two(), &[at(0, 75.0, 1200.0), at(1, 95.0, 1200.0)]);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].sensor, 1);
        assert!(out[0].u > 85.0, "{:?}", out[0]);
    }

    #[test]
    fn touching_if_either_sensor_sees_contact() {
        let near = Detection {
            touching: false,
            height_mm: 3.0,
            ..at(1, 2.0, 1500.0)
        };
        let (out, _) = fuse(&two(), &[at(0, 0.0, 1500.0), near]);
        assert!(out[0].touching);
        assert!(out[0].height_mm > 1.0 && out[0].height_mm < 3.0);
    }

    #[test]
    fn lifted_only_if_every_sensor_sees_it_lifted() {
        let lifted = |sensor, u| Detection {
            touching: false,
            lifted: true,
            height_mm: 30.0,
            ..at(sensor, u, 1500.0)
        };
        let near = Detection {
            touching: false,
            height_mm: 3.0,
            ..at(1, 2.0, 1500.0)
        };
        let (out, _) = fuse(&two(), &[lifted(0, 0.0), near]);
        assert!(
            out.len() == 1 && !out[0].lifted && !out[0].touching,
            "{out:?}"
        );
        let (out, _) = fuse(&two(), &[lifted(0, 0.0), lifted(1, 2.0)]);
        assert!(out.len() == 1 && out[0].lifted, "{out:?}");
    }

    #[test]
    fn a_full_output_and_unknown_sensors_are_counted() {
        let f = two();
        let mut out: Vec<Detection, 1> = Vec::new();
        let stats = f.fuse(
            &[at(0, -500.0, 1500.0), at(1, 500.0, 1500.0), at(7, 0.0, 0.0)],
            &mut out,
        );
        assert_eq!((out.len(), stats.dropped), (1, 2));
    }

    #[test]
    fn bad_settings_and_sensors_are_refused() {
        let f = two();
        let cfg = FusionConfig {
            merge_distance_px: f32::NAN,
            ..FusionConfig::default()
        };
        assert_eq!(
            Fusion::<4, 8>::new_checked(f.sensors(), cfg),
            Err(FusionError::Config("merge_distance_px"))
        );
        let twice = [f.sensors()[0].clone(), f.sensors()[0].clone()];
        assert_eq!(
            Fusion::<4, 8>::new_checked(&twice, FusionConfig::default()),
            Err(FusionError::DuplicateSensor(0))
        );
        assert_eq!(
            Fusion::<1, 8>::new_checked(f.sensors(), FusionConfig::default()),
            Err(FusionError::TooManySensors)
        );
    }
}
