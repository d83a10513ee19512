//! OpenNI2 pixel formats and fields of view, turned into omnisurf's depth
//! unit and pinhole intrinsics.

use omnisurf_core::camera::Intrinsics;

use crate::ffi::VideoMode;

/// `ONI_PIXEL_FORMAT_DEPTH_1_MM`.
pub const DEPTH_1_MM: i32 = 100;
/// `ONI_PIXEL_FORMAT_DEPTH_100_UM`.
pub const DEPTH_100_UM: i32 = 101;

/// Millimetres per count of an OpenNI2 depth pixel format, or `None` for
/// formats that are not depth (colour, IR) or not metric (raw shift).
pub fn depth_unit_mm(pixel_format: i32) -> Option<f32> {
    match pixel_format {
        DEPTH_1_MM => Some(1.0),
        DEPTH_100_UM => Some(0.1),
        _ => None,
    }
}

/// Field of view assumed when a device does not report one (the runtime's
/// Dummy device): PrimeSense's 58° x 45°, which Kinect v1 and Xtion share.
pub const NOMINAL_FOV_RAD: (f32, f32) = (
    58.0 * std::f32::consts::PI / 180.0,
    std::f32::consts::FRAC_PI_4,
);

/// Pinhole intrinsics of a `width` x `height` image seen through the given
/// horizontal and vertical field of view (radians); `None` when a field of
/// view is not in (0, π) or the size is zero. OpenNI2 streams are rectified.
pub fn intrinsics_from_fov(width: u16, height: u16, hfov: f32, vfov: f32) -> Option<Intrinsics> {
    Intrinsics::from_fov(width, height, hfov, vfov).ok()
}

/// What to ask of the depth stream; `None` keeps the device's current value.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ModeRequest {
    /// Width in pixels.
    pub width: Option<u16>,
    /// Height in pixels.
    pub height: Option<u16>,
    /// Frames per second.
    pub fps: Option<u16>,
}

impl ModeRequest {
    /// Whether nothing is asked for.
    pub fn is_any(&self) -> bool {
        *self == Self::default()
    }

    /// The first of `modes` that is metric depth and matches the request.
    pub fn pick(&self, modes: &[VideoMode]) -> Option<VideoMode> {
        let matches = |want: Option<u16>, have: i32| want.is_none_or(|w| i32::from(w) == have);
        modes.iter().copied().find(|m| {
            depth_unit_mm(m.pixel_format).is_some()
                && matches(self.width, m.resolution_x)
                && matches(self.height, m.resolution_y)
                && matches(self.fps, m.fps)
        })
    }
}

impl std::fmt::Display for ModeRequest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let part = |v: Option<u16>| v.map_or("*".to_owned(), |v| v.to_string());
        write!(
            f,
            "{}x{}@{}",
            part(self.width),
            part(self.height),
            part(self.fps)
        )
    }
}

/// Modes as `320x240@30 (1 mm), ...` for messages.
pub fn describe(modes: &[VideoMode]) -> String {
    let list: Vec<String> = modes
        .iter()
        .map(|m| {
            let unit = match m.pixel_format {
                DEPTH_1_MM => "1 mm".to_owned(),
                DEPTH_100_UM => "100 µm".to_owned(),
                other => format!("format {other}"),
            };
            format!("{}x{}@{} ({unit})", m.resolution_x, m.resolution_y, m.fps)
        })
        .collect();
    if list.is_empty() {
        "no modes".into()
    } else {
        list.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_formats_map_to_millimetres() {
        assert_eq!(depth_unit_mm(DEPTH_1_MM), Some(1.0));
        assert_eq!(depth_unit_mm(DEPTH_100_UM), Some(0.1));
        // SHIFT_9_2 (raw disparity) and RGB888 are not depth in a unit.
        assert_eq!(depth_unit_mm(102), None);
        assert_eq!(depth_unit_mm(200), None);
    }

    #[test]
    fn fov_gives_the_focal_length_of_the_pinhole() {
        // A 90° field of view over 640 px: f = 320 / tan(45°) = 320.
        let quarter = std::f32::consts::FRAC_PI_2;
        let i = intrinsics_from_fov(640, 480, quarter, quarter).unwrap_or_else(|| unreachable!());
        assert!((i.fx - 320.0).abs() < 1e-3, "{}", i.fx);
        assert!((i.fy - 240.0).abs() < 1e-3, "{}", i.fy);
        assert_eq!((i.cx, i.cy), (319.5, 239.5));
        // Kinect v1 / Xtion: 58° over 640 px is about 577 px.
        let k = intrinsics_from_fov(640, 480, NOMINAL_FOV_RAD.0, NOMINAL_FOV_RAD.1);
        let fx = k.map_or(0.0, |k| k.fx);
        assert!((fx - 577.3).abs() < 0.5, "{fx}");
        assert!(intrinsics_from_fov(640, 480, 0.0, 1.0).is_none());
        assert!(intrinsics_from_fov(640, 480, f32::NAN, 1.0).is_none());
        assert!(intrinsics_from_fov(0, 480, 1.0, 1.0).is_none());
    }

    #[test]
    fn modes_are_picked_by_size_rate_and_depth_unit() {
        let m = |f, w, h, fps| VideoMode {
            pixel_format: f,
            resolution_x: w,
            resolution_y: h,
            fps,
        };
        let modes = [
            m(102, 640, 480, 30),
            m(DEPTH_1_MM, 320, 240, 30),
            m(DEPTH_100_UM, 640, 480, 30),
        ];
        let any = ModeRequest::default();
        assert!(any.is_any());
        assert_eq!(any.pick(&modes), Some(modes[1]));
        let vga = ModeRequest {
            width: Some(640),
            ..ModeRequest::default()
        };
        assert_eq!(vga.pick(&modes), Some(modes[2]));
        let fast = ModeRequest {
            fps: Some(60),
            ..ModeRequest::default()
        };
        assert_eq!(fast.pick(&modes), None);
        assert_eq!(fast.to_string(), "*x*@60");
        assert!(describe(&modes).contains("640x480@30 (100 µm)"));
    }
}
