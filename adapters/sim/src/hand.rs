//! Hands: fingers posed by their contact point, height, yaw and pitch, and the
//! solids (round cones, an ellipsoid) they are rendered from.

use rand::Rng;

use crate::geom::{Ellipsoid, RoundCone, Solid};
use crate::math::V3;

/// A finger touches when its lowest point is at most this high above the
/// surface, mm (the ground truth's `touching`).
pub const TOUCH_HEIGHT_MM: f32 = 0.5;

/// Sizes of one hand, mm. Ranges in [`HandShape::random`] are adult ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandShape {
    /// Radius of the fingertip sphere (7–8 mm: fingertips 14–16 mm wide).
    pub tip_radius_mm: f32,
    /// Radius of the finger at the knuckle (9–10 mm).
    pub base_radius_mm: f32,
    /// Tip-sphere centre to knuckle centre (70–90 mm).
    pub finger_length_mm: f32,
    /// Knuckle spacing across the palm (18–22 mm).
    pub finger_spacing_mm: f32,
    /// Palm ellipsoid semi-axes: along the hand, across it, thickness.
    pub palm_half_mm: [f32; 3],
    /// Length of a curled finger's visible segment.
    pub curled_length_mm: f32,
    /// Thumb radius.
    pub thumb_radius_mm: f32,
    /// Forearm radii at the wrist and at the far end.
    pub forearm_radius_mm: [f32; 2],
    /// Length of the forearm segment that is modelled.
    pub forearm_length_mm: f32,
    /// Elevation of the forearm above the surface plane, degrees.
    pub forearm_pitch_deg: f32,
    /// A left hand (thumb on the other side).
    pub left: bool,
}

impl Default for HandShape {
    fn default() -> Self {
        Self::average()
    }
}

impl HandShape {
    /// A mid-sized adult hand.
    pub fn average() -> Self {
        Self {
            tip_radius_mm: 7.5,
            base_radius_mm: 9.5,
            finger_length_mm: 80.0,
            finger_spacing_mm: 20.0,
            palm_half_mm: [50.0, 42.0, 16.0],
            curled_length_mm: 34.0,
            thumb_radius_mm: 10.0,
            forearm_radius_mm: [27.0, 36.0],
            forearm_length_mm: 250.0,
            forearm_pitch_deg: 50.0,
            left: false,
        }
    }

    /// A random adult hand (uniform within human ranges; 1 in 8 is a left hand).
    pub fn random<R: Rng + ?Sized>(rng: &mut R) -> Self {
        let scale: f32 = rng.gen_range(0.92..1.08);
        Self {
            tip_radius_mm: rng.gen_range(7.0..8.0),
            base_radius_mm: rng.gen_range(9.0..10.0),
            finger_length_mm: rng.gen_range(70.0..90.0),
            finger_spacing_mm: rng.gen_range(18.0..22.0),
            palm_half_mm: [50.0 * scale, 42.0 * scale, rng.gen_range(14.0..18.0)],
            curled_length_mm: rng.gen_range(30.0..38.0),
            thumb_radius_mm: rng.gen_range(9.5..11.0),
            forearm_radius_mm: [rng.gen_range(24.0..29.0), rng.gen_range(32.0..38.0)],
            forearm_length_mm: rng.gen_range(220.0..280.0),
            forearm_pitch_deg: rng.gen_range(40.0..65.0),
            left: rng.gen_bool(0.125),
        }
    }
}

/// One extended finger.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerPose {
    /// Stable finger id (ground truth).
    pub id: u32,
    /// Surface point (x, y) under the lowest point of the finger, mm.
    pub contact_mm: [f32; 2],
    /// Height of the finger's lowest point above the surface, mm (0 = touching).
    pub height_mm: f32,
    /// Direction the finger points (knuckle → tip) on the surface, world yaw
    /// in degrees: 0 = +x, 90 = +y.
    pub yaw_deg: f32,
    /// Angle of the finger below the surface plane towards its tip, degrees (30–70).
    pub pitch_deg: f32,
}

impl FingerPose {
    /// Whether this finger touches ([`TOUCH_HEIGHT_MM`]).
    pub fn touching(&self) -> bool {
        self.height_mm <= TOUCH_HEIGHT_MM
    }

    fn dir(&self) -> V3 {
        let (s, c) = f64::from(self.yaw_deg).to_radians().sin_cos();
        V3::new(c, s, 0.0)
    }

    /// Centre of the fingertip sphere (world, mm).
    pub(crate) fn tip_centre(&self, shape: &HandShape) -> V3 {
        V3::new(
            f64::from(self.contact_mm[0]),
            f64::from(self.contact_mm[1]),
            f64::from(self.height_mm) + f64::from(shape.tip_radius_mm),
        )
    }

    /// Centre of the knuckle sphere (world, mm).
    pub(crate) fn knuckle(&self, shape: &HandShape) -> V3 {
        let (sp, cp) = f64::from(self.pitch_deg).to_radians().sin_cos();
        let l = f64::from(shape.finger_length_mm);
        self.tip_centre(shape) - self.dir() * (l * cp) + V3::Z * (l * sp)
    }
}

/// A hand: 1–3 extended fingers, the others curled, a palm and a forearm.
#[derive(Debug, Clone, PartialEq)]
pub struct Hand {
    /// Sizes.
    pub shape: HandShape,
    /// The extended fingers, in order from the index side.
    pub fingers: Vec<FingerPose>,
    /// Which finger of the hand the first extended one is: 0 index, 1 middle,
    /// 2 ring, 3 little.
    pub first_slot: u8,
    /// Render the other fingers curled under the palm (and a thumb).
    pub curled: bool,
}

/// Everything in front of the camera besides the surface and the background.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    /// The hands.
    pub hands: Vec<Hand>,
}

/// Curled fingers and the thumb stay at least this far above the lowest
/// extended fingertip.
const CURLED_CLEARANCE_MM: f64 = 20.0;

impl Hand {
    /// The solids of this hand, in world coordinates. Extended fingers come first,
    /// in the order of `fingers`.
    pub(crate) fn solids(&self) -> Vec<Solid> {
        let sh = &self.shape;
        let mut out = Vec::with_capacity(10);
        if self.fingers.is_empty() {
            return out;
        }
        let rt = f64::from(sh.tip_radius_mm);
        let rb = f64::from(sh.base_radius_mm);
        let mut dir_sum = V3::ZERO;
        let mut pitch_sum = 0.0;
        let mut lowest = f64::INFINITY;
        for f in &self.fingers {
            out.push(Solid::Cone(RoundCone::new(
                f.tip_centre(sh),
                rt,
                f.knuckle(sh),
                rb,
            )));
            dir_sum = dir_sum + f.dir();
            pitch_sum += f64::from(f.pitch_deg);
            lowest = lowest.min(f64::from(f.height_mm));
        }
        let n = self.fingers.len() as f64;
        let fwd = if dir_sum.len() > 1e-6 {
            dir_sum.unit()
        } else {
            self.fingers[0].dir()
        };
        let right = V3::new(fwd.y, -fwd.x, 0.0);
        let little = if sh.left { -right } else { right };
        let spacing = f64::from(sh.finger_spacing_mm);
        let slot_offset = |j: usize| (j as f64 - 1.5) * spacing;
        // Knuckle line centre implied by each extended finger's slot.
        let mut kc = V3::ZERO;
        for (i, f) in self.fingers.iter().enumerate() {
            let slot = (usize::from(self.first_slot) + i).min(3);
            kc = kc + f.knuckle(sh) - little * slot_offset(slot);
        }
        kc = kc * (1.0 / n);
        let mut half_across = f64::from(sh.palm_half_mm[1]);
        for f in &self.fingers {
            half_across = half_across.max((f.knuckle(sh) - kc).dot(little).abs() + rb);
        }
        let mean_pitch = pitch_sum / n;
        let pp = (0.5 * mean_pitch).clamp(12.0, 35.0).to_radians();
        let back_up = fwd * (-pp.cos()) + V3::Z * pp.sin();
        let half_along = f64::from(sh.palm_half_mm[0]);
        let palm_c = kc + back_up * (half_along - 12.0);
        let mut thick = back_up.cross(little).unit();
        if thick.z < 0.0 {
            thick = -thick;
        }
        out.push(Solid::Ellipsoid(Ellipsoid {
            c: palm_c,
            e: [back_up, little, thick],
            r: [half_along, half_across, f64::from(sh.palm_half_mm[2])],
        }));
        let floor = lowest + CURLED_CLEARANCE_MM;
        let lift = |c: RoundCone| {
            let low = c.lowest_z();
            if low < floor {
                c.shifted(V3::Z * (floor - low))
            } else {
                c
            }
        };
        if self.curled {
            let first = usize::from(self.first_slot);
            let used = first..first + self.fingers.len();
            let lc = f64::from(sh.curled_length_mm);
            for j in (0..4).filter(|j| !used.contains(j)) {
                let k = kc + little * slot_offset(j);
                let p1 = k + fwd * (0.35 * lc) - V3::Z * (0.4 * lc);
                let p2 = k - fwd * (0.35 * lc) - V3::Z * (0.7 * lc);
                let r = 0.9 * rb * if j == 3 { 0.9 } else { 1.0 };
                out.push(Solid::Cone(lift(RoundCone::new(p1, r, p2, r))));
            }
            let tr = f64::from(sh.thumb_radius_mm);
            let tb = kc + little * (-1.5 * spacing - 14.0) - fwd * 38.0 - V3::Z * 6.0;
            let tt = tb + fwd * 34.0 + little * 10.0 - V3::Z * 14.0;
            out.push(Solid::Cone(lift(RoundCone::new(tb, tr, tt, 0.85 * tr))));
        }
        let wrist = palm_c + back_up * (half_along - 4.0);
        let fp = f64::from(sh.forearm_pitch_deg).to_radians();
        let fa = fwd * (-fp.cos()) + V3::Z * fp.sin();
        let [r0, r1] = sh.forearm_radius_mm.map(f64::from);
        let elbow = wrist + fa * f64::from(sh.forearm_length_mm);
        out.push(Solid::Cone(RoundCone::new(wrist, r0, elbow, r1)));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fingertip_is_the_lowest_point_of_the_hand() {
        for (pitch, yaw) in [(30.0, -90.0), (50.0, 0.0), (70.0, 135.0)] {
            let hand = Hand {
                shape: HandShape::average(),
                fingers: vec![FingerPose {
                    id: 1,
                    contact_mm: [10.0, 900.0],
                    height_mm: 3.0,
                    yaw_deg: yaw,
                    pitch_deg: pitch,
                }],
                first_slot: 0,
                curled: true,
            };
            let solids = hand.solids();
            let low = solids
                .iter()
                .map(Solid::lowest_z)
                .fold(f64::INFINITY, f64::min);
            assert!((low - 3.0).abs() < 1e-9, "pitch {pitch}: lowest {low}");
            let finger = solids.first().map(Solid::lowest_z);
            assert!(finger.is_some_and(|z| (z - 3.0).abs() < 1e-9));
        }
    }
}
