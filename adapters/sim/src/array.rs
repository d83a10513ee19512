//! Several lateral sensors side by side along one edge of a long display, the
//! set-up of TR-459 Sec. 3.3 and Fig. 5: each sensor covers its part of the
//! display, neighbours overlap in a wedge that widens away from the cameras.
//!
//! The sensors are bench-like (30 mm above the surface, nearly parallel to it,
//! all looking along +y) and 1.2 m apart; with the Xtion's 58° field of view
//! neighbouring views meet 1.13 m out, so the display starts at 1.2 m, where
//! the overlap is 80 mm wide, and ends at 1.95 m, where it is 880 mm wide.
//! Each sensor is placed a little differently (height, pitch, roll, yaw), as
//! people mount them, and is calibrated on its own.

use crate::relief::{Relief, SurfaceExtent};
use crate::rig::{xtion_intrinsics, CameraPose, Display, Rig};

/// Distance between neighbouring sensors, mm.
pub const SPACING_MM: f32 = 1200.0;
/// Near edge of the display (distance from the sensors), mm.
const NEAR_MM: f32 = 1200.0;
/// Far edge of the display, mm.
const FAR_MM: f32 = 1950.0;
/// Display pixel size, mm (2048 x 640 px for two sensors).
const MM_PER_PX: f32 = 1.171_875;

/// Sensors that make one surface, and the display they share.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorArray {
    /// "wall2", "wall3".
    pub name: String,
    /// One rig per sensor, in order along x; each has the shared display, its
    /// own pose and its own workspace Qk (the part of the display it sees).
    pub sensors: Vec<Rig>,
    /// The shared display.
    pub display: Display,
}

impl SensorArray {
    /// Two sensors (TR-459 Fig. 5 with k = 2): a 2.4 x 0.75 m display.
    pub fn two() -> Self {
        Self::new("wall2", 2)
    }

    /// Three sensors: a 3.6 x 0.75 m display.
    pub fn three() -> Self {
        Self::new("wall3", 3)
    }

    /// `n` sensors, `SPACING_MM` apart, centred on x = 0.
    fn new(name: &str, n: usize) -> Self {
        let half_width = 0.5 * SPACING_MM * n as f32;
        let width_px = (2.0 * half_width / MM_PER_PX).round() as u16;
        let height_px = ((FAR_MM - NEAR_MM) / MM_PER_PX).round() as u16;
        // As on the bench: u across (world -x), v away from the cameras.
        let display = Display {
            width_px,
            height_px,
            origin_mm: [half_width, NEAR_MM],
            mm_per_px: MM_PER_PX,
            u_axis: [-1.0, 0.0],
            v_axis: [0.0, 1.0],
        };
        // Mounting differences, sensor by sensor (fixed, not random: the
        // rigs are the experiment's set-up, the seeds vary the runs).
        let mounts = [
            (31.0, 0.35, 0.2, 0.4),
            (28.0, 0.25, -0.3, -0.5),
            (33.0, 0.4, 0.1, 0.2),
            (29.0, 0.3, -0.2, -0.3),
        ];
        let sensors = (0..n)
            .map(|k| {
                let x = (k as f32 - 0.5 * (n as f32 - 1.0)) * SPACING_MM;
                let (height, pitch, roll, yaw) = mounts[k % mounts.len()];
                sensor(k, x, height, pitch, roll, yaw, display, half_width)
            })
            .collect();
        Self {
            name: name.into(),
            sensors,
            display,
        }
    }

    /// One rig that sees the whole display (for scripting paths and truth):
    /// the first sensor's camera, the display as workspace.
    pub fn world(&self) -> Rig {
        let mut rig = self.sensors.first().cloned().unwrap_or_else(Rig::bench);
        rig.name = self.name.clone();
        rig.workspace = self.display.corners().to_vec();
        rig.targets_uv = None;
        rig
    }

    /// x of the seam between sensors k and k + 1 (midway between them), mm.
    pub fn seams_x(&self) -> Vec<f32> {
        self.sensors
            .windows(2)
            .map(|w| 0.5 * (w[0].pose.position_mm[0] + w[1].pose.position_mm[0]))
            .collect()
    }
}

#[allow(clippy::too_many_arguments)]
fn sensor(
    k: usize,
    x: f32,
    height_mm: f32,
    pitch_deg: f32,
    roll_deg: f32,
    yaw_deg: f32,
    display: Display,
    half_width: f32,
) -> Rig {
    let mut rig = Rig {
        name: format!("sensor{k}"),
        intrinsics: xtion_intrinsics(),
        pose: CameraPose {
            position_mm: [x, 0.0, height_mm],
            yaw_deg,
            pitch_deg,
            roll_deg,
        },
        depth_unit_mm: 1.0,
        display,
        workspace: Vec::new(),
        surface: SurfaceExtent {
            x_min: -half_width - 400.0,
            x_max: half_width + 400.0,
            y_min: -50.0,
            y_max: 2400.0,
        },
        background_mm: Some(3800.0),
        user_yaw_deg: -90.0,
        depth_range_mm: (NEAR_MM - 100.0, FAR_MM + 150.0),
        targets_uv: None,
        relief: Relief::Flat,
        room: Default::default(),
    };
    rig.workspace = rig.visible_display(15.0);
    // Calibration targets over the largest x range seen at every depth.
    let (_, _, y0, y1) = rig.workspace_bounds();
    let (mut x0, mut x1) = (f32::MIN, f32::MAX);
    for i in 0..=20 {
        let y = y0 + (y1 - y0) * (0.02 + 0.96 * i as f32 / 20.0);
        let xs: Vec<f32> = (0..=400)
            .map(|j| -half_width + 2.0 * half_width * j as f32 / 400.0)
            .filter(|&x| rig.workspace_contains(x, y))
            .collect();
        if let (Some(lo), Some(hi)) = (xs.first(), xs.last()) {
            (x0, x1) = (x0.max(*lo), x1.min(*hi));
        }
    }
    let (ua, va) = display.to_uv(x0, y0);
    let (ub, vb) = display.to_uv(x1, y1);
    rig.targets_uv = Some([ua.min(ub), va.min(vb), ua.max(ub), va.max(vb)]);
    rig
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbours_overlap_and_together_cover_the_display() {
        for array in [SensorArray::two(), SensorArray::three()] {
            let world = array.world();
            let (x0, x1, y0, y1) = world.workspace_bounds();
            let mut covered = 0;
            let mut total = 0;
            for j in 0..=20 {
                for i in 0..=60 {
                    let x = x0 + 10.0 + (x1 - x0 - 20.0) * i as f32 / 60.0;
                    let y = y0 + 10.0 + (y1 - y0 - 20.0) * j as f32 / 20.0;
                    let seen = array
                        .sensors
                        .iter()
                        .filter(|r| r.workspace_contains(x, y))
                        .count();
                    total += 1;
                    covered += usize::from(seen > 0);
                }
            }
            assert!(
                covered * 100 >= total * 97,
                "{}: {covered}/{total}",
                array.name
            );
            for (seam, w) in array.seams_x().iter().zip(array.sensors.windows(2)) {
                for y in [y0 + 15.0, y1 - 15.0] {
                    assert!(
                        w[0].workspace_contains(*seam, y) && w[1].workspace_contains(*seam, y),
                        "{}: seam {seam} at y {y} is not in both",
                        array.name
                    );
                }
            }
        }
    }
}
