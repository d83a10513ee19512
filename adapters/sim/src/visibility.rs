//! How much of each fingertip the sensor can measure: the ground truth an
//! annotator gives when marking fingertips in depth images.
//!
//! A structured-light sensor measures a point only when both the camera and
//! the projector see it. A steep finger pointing away from the camera hides
//! its own tip, and a finger in front hides the one behind; no detector can
//! see those, so the evaluations report them apart.

use crate::geom::Solid;
use crate::hand::Scene;
use crate::math::V3;
use crate::rig::Rig;

/// A point closer than this to where its ray first meets the scene is seen.
const SEEN_TOLERANCE_MM: f64 = 0.5;

/// Per extended finger (id, pixels): the depth pixels whose ray first meets
/// that finger's tip, at a point the projector lights too (when the noise
/// model has one, `projector_offset_mm`). The tip is the half of the tip
/// sphere beyond its centre along the finger: the finger's body next to
/// it, which lies within the tolerance of the sphere for a few mm, is no
/// tip. Sensor noise and dropouts are not counted: this is what the
/// geometry lets the sensor see.
pub fn tip_pixels(rig: &Rig, scene: &Scene, projector_offset_mm: Option<f32>) -> Vec<(u32, u32)> {
    let solids: Vec<Solid> = scene
        .hands
        .iter()
        .flat_map(|h| rig.relief.drape(h))
        .collect();
    let camera = rig.pose.centre();
    let [right, down, forward] = rig.pose.axes();
    let projector = projector_offset_mm.map(|b| camera + right * f64::from(b));
    let k = &rig.intrinsics;
    let (fx, fy, cx, cy) = (
        f64::from(k.fx),
        f64::from(k.fy),
        f64::from(k.cx),
        f64::from(k.cy),
    );
    let (w, h) = (f64::from(k.width) - 1.0, f64::from(k.height) - 1.0);
    let mut out = Vec::new();
    for hand in &scene.hands {
        let r = f64::from(hand.shape.tip_radius_mm);
        for f in &hand.fingers {
            let [x, y] = f.contact_mm;
            let (xd, yd) = (f64::from(x), f64::from(y));
            let ground = V3::new(xd, yd, f64::from(rig.relief.height(x, y)));
            let centre = ground + rig.relief.normal(xd, yd) * (f64::from(f.height_mm) + r);
            let c = rig.pose.cam_from_world(centre);
            let mut pixels = 0u32;
            let along = (f.tip_centre(&hand.shape) - f.knuckle(&hand.shape)).unit();
            if c.z > r {
                let (u, v) = (cx + fx * c.x / c.z, cy + fy * c.y / c.z);
                let reach = (fx.max(fy) * r / (c.z - r)).ceil() + 1.0;
                let (c0, c1) = ((u - reach).max(0.0), (u + reach).min(w));
                let (r0, r1) = ((v - reach).max(0.0), (v + reach).min(h));
                for row in (r0.floor() as u32)..=(r1.ceil().max(0.0) as u32) {
                    for col in (c0.floor() as u32)..=(c1.ceil().max(0.0) as u32) {
                        let dir = (forward
                            + right * ((f64::from(col) - cx) / fx)
                            + down * ((f64::from(row) - cy) / fy))
                            .unit();
                        let Some(t) = first_hit(&solids, rig, camera, dir) else {
                            continue;
                        };
                        let p = camera + dir * t;
                        let on_tip = (p - centre).len() <= r + SEEN_TOLERANCE_MM
                            && (p - centre).dot(along) >= 0.0;
                        if on_tip && projector.is_none_or(|o| lit(&solids, rig, o, p)) {
                            pixels += 1;
                        }
                    }
                }
            }
            out.push((f.id, pixels));
        }
    }
    out
}

/// Distance along the unit `d` from `o` to the first solid or the relief.
fn first_hit(solids: &[Solid], rig: &Rig, o: V3, d: V3) -> Option<f64> {
    let solid = solids
        .iter()
        .filter_map(|s| s.hit(o, d, 1e-3))
        .min_by(f64::total_cmp);
    let relief = rig.relief.hit(o, d).map(|(t, _)| t);
    match (solid, relief) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// Whether the light from `o` reaches `p` unblocked.
fn lit(solids: &[Solid], rig: &Rig, o: V3, p: V3) -> bool {
    let to = p - o;
    first_hit(solids, rig, o, to.unit()).is_none_or(|t| t >= to.len() - SEEN_TOLERANCE_MM)
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;
    use crate::hand::{FingerPose, Hand, HandShape};
    use crate::surface::{surface_rig, SurfaceKind, View};

    fn one_finger(pitch_deg: f32, yaw_deg: f32) -> Scene {
        let rig = surface_rig(SurfaceKind::Flat, View::Angled);
        let (x, y) = rig.workspace_centre();
        let hand = Hand {
            shape: HandShape::average(),
            fingers: vec![FingerPose {
                id: 1,
                contact_mm: [x, y],
                height_mm: 0.0,
                yaw_deg,
                pitch_deg,
            }],
            first_slot: 0,
            curled: true,
        };
        Scene { hands: vec![hand] }
    }

    #[test]
    fn a_shallow_finger_shows_its_tip_and_a_steep_one_turned_away_hides_it() {
        let rig = surface_rig(SurfaceKind::Flat, View::Angled);
        let [_, _, forward] = rig.pose.axes();
        let away = forward.y.atan2(forward.x).to_degrees() as f32;
        let shallow = tip_pixels(&rig, &one_finger(30.0, away + 180.0), Some(75.0));
        let steep = tip_pixels(&rig, &one_finger(75.0, away), Some(75.0));
        // A 15 mm tip 1.25 m away spans about 7 pixels; its end cap, seen
        // from above the finger, most of 7 x 3.
        assert!(shallow[0].1 >= 15, "{shallow:?}");
        assert_eq!(steep[0].1, 0, "{steep:?}");
        // Turned away, a 40° finger hides its tip behind its own body too,
        // though 4 pixels of that body lie within the tolerance of the tip
        // sphere: they are no tip.
        let away_40 = tip_pixels(&rig, &one_finger(40.0, away), Some(75.0));
        assert_eq!(away_40[0].1, 0, "{away_40:?}");
    }
}
