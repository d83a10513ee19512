//! The options of a V4L2 source and their compact command-line form,
//! `DEVICE[,format=Z16|Y16][,size=WxH][,fps=N][,buffers=N][,unit=MM][,fov=H,V][,camera=FILE]`.

use std::path::{Path, PathBuf};

use omnisurf_camera::CameraInfo;

/// The 16-bit depth layouts: little-endian u16 per pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthFormat {
    /// `Z16 `: UVC depth cameras (RealSense D4xx/L5xx, Orbbec).
    Z16,
    /// `Y16 `: 16-bit grey, the same layout (the kernel's vivid offers it).
    Y16,
}

impl DepthFormat {
    /// The V4L2 four-character code.
    pub fn fourcc(self) -> [u8; 4] {
        match self {
            Self::Z16 => *b"Z16 ",
            Self::Y16 => *b"Y16 ",
        }
    }

    /// The format with this code, if it is one of the depth layouts.
    pub fn from_fourcc(code: [u8; 4]) -> Option<Self> {
        match &code {
            b"Z16 " => Some(Self::Z16),
            b"Y16 " => Some(Self::Y16),
            _ => None,
        }
    }
}

/// Most buffers a stream may map: each holds one frame.
pub const MAX_BUFFERS: u32 = 32;

/// How to open a V4L2 node.
#[derive(Debug, Clone, PartialEq)]
pub struct V4l2Options {
    /// The node, e.g. `/dev/video0`.
    pub device: PathBuf,
    /// The format; when `None`, `Z16 ` if offered, else `Y16 `.
    pub format: Option<DepthFormat>,
    /// Size; the node's current one when `None`.
    pub size: Option<(u32, u32)>,
    /// Frame rate; the node's current one when `None`.
    pub fps: Option<u32>,
    /// Memory-mapped buffers (2..=[`MAX_BUFFERS`]).
    pub buffers: u32,
    /// Millimetres per count (RealSense: 1.0); default 1.0.
    pub depth_unit_mm: Option<f32>,
    /// Field of view in degrees, horizontal and vertical, for intrinsics
    /// when no camera file is given.
    pub fov_deg: Option<(f32, f32)>,
    /// A `camera.toml` with intrinsics and unit (a RealSense's are not on V4L2).
    pub camera: Option<CameraInfo>,
    /// No frame for this long means the camera is gone.
    pub timeout_ms: u32,
}

impl V4l2Options {
    /// Defaults for `device`: automatic format, current size and rate, 4 buffers, 1 mm.
    pub fn new(device: impl Into<PathBuf>) -> Self {
        Self {
            device: device.into(),
            format: None,
            size: None,
            fps: None,
            buffers: 4,
            depth_unit_mm: None,
            fov_deg: None,
            camera: None,
            timeout_ms: 2000,
        }
    }

    /// Parses the compact form (see the module); errors name the option.
    /// `read_camera` reads the file of `camera=FILE` (the format is
    /// `omnisurf-replay`'s `camera.toml`; its error is passed on as it is).
    pub fn from_spec<E: std::error::Error + Send + Sync + 'static>(
        spec: &str,
        read_camera: impl Fn(&Path) -> Result<CameraInfo, E>,
    ) -> Result<Self, V4l2SpecError> {
        let mut parts = split_options(spec).into_iter();
        let device = parts
            .next()
            .filter(|d| !d.is_empty())
            .ok_or_else(|| V4l2SpecError::NoDevice(spec.to_owned()))?;
        let mut options = Self::new(device);
        for part in parts {
            let (key, value) = part
                .split_once('=')
                .ok_or_else(|| V4l2SpecError::NotKeyValue(part.clone()))?;
            let bad = |what: &str| V4l2SpecError::BadValue {
                key: key.to_owned(),
                value: value.to_owned(),
                expected: what.to_owned(),
            };
            match key {
                "format" => {
                    options.format = Some(match value.to_ascii_uppercase().trim() {
                        "Z16" => DepthFormat::Z16,
                        "Y16" => DepthFormat::Y16,
                        _ => return Err(bad("Z16 or Y16")),
                    })
                }
                "size" => {
                    options.size = Some(
                        value
                            .split_once('x')
                            .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
                            .filter(|&(w, h): &(u32, u32)| w > 0 && h > 0 && w <= 8192 && h <= 8192)
                            .ok_or_else(|| bad("WIDTHxHEIGHT, e.g. 640x480"))?,
                    )
                }
                "fps" => {
                    options.fps = Some(
                        value
                            .parse()
                            .ok()
                            .filter(|&f: &u32| f > 0 && f <= 1000)
                            .ok_or_else(|| bad("frames per second, 1 to 1000"))?,
                    )
                }
                "buffers" => {
                    options.buffers = value
                        .parse()
                        .ok()
                        .filter(|&n: &u32| (2..=MAX_BUFFERS).contains(&n))
                        .ok_or_else(|| bad(&format!("2 to {MAX_BUFFERS} buffers")))?
                }
                "unit" => {
                    options.depth_unit_mm = Some(
                        value
                            .parse()
                            .ok()
                            .filter(|&u: &f32| u.is_finite() && u > 0.0)
                            .ok_or_else(|| bad("millimetres per count, e.g. 1.0"))?,
                    )
                }
                "fov" => {
                    options.fov_deg = Some(
                        value
                            .split_once(',')
                            .and_then(|(h, v)| Some((h.parse().ok()?, v.parse().ok()?)))
                            .filter(|&(h, v): &(f32, f32)| {
                                [h, v]
                                    .iter()
                                    .all(|a| a.is_finite() && *a > 0.0 && *a < 180.0)
                            })
                            .ok_or_else(|| bad("horizontal,vertical degrees, e.g. 87,58"))?,
                    )
                }
                "camera" => {
                    options.camera = Some(
                        read_camera(Path::new(value))
                            .map_err(|e| V4l2SpecError::Camera(Box::new(e)))?,
                    )
                }
                _ => return Err(V4l2SpecError::UnknownOption(key.to_owned())),
            }
        }
        Ok(options)
    }
}

/// A V4L2 source's compact form that does not parse; the message names the
/// option.
#[derive(Debug)]
#[non_exhaustive]
pub enum V4l2SpecError {
    /// Nothing before the first comma; the whole spec (the message gives the
    /// form).
    NoDevice(String),
    /// An option without `=`.
    NotKeyValue(String),
    /// An option's value is not one it takes; displays as
    /// ``v4l2 option `KEY=VALUE`: expected <what>``.
    BadValue {
        /// The option.
        key: String,
        /// Its value.
        value: String,
        /// What it takes, in words.
        expected: String,
    },
    /// An option V4L2 sources do not have.
    UnknownOption(String),
    /// The file of `camera=FILE` cannot be read (the reader's own error,
    /// which names the file).
    Camera(Box<dyn std::error::Error + Send + Sync>),
}

impl std::fmt::Display for V4l2SpecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoDevice(spec) => write!(
                f,
                "v4l2 source `{spec}`: expected DEVICE[,format=Z16|Y16][,size=WxH][,fps=N][,buffers=N][,unit=MM][,fov=H,V][,camera=FILE]"
            ),
            Self::NotKeyValue(part) => write!(f, "v4l2 option `{part}`: expected KEY=VALUE"),
            Self::BadValue {
                key,
                value,
                expected,
            } => write!(f, "v4l2 option `{key}={value}`: expected {expected}"),
            Self::UnknownOption(key) => write!(
                f,
                "v4l2 option `{key}`: unknown; expected format, size, fps, buffers, unit, fov or camera"
            ),
            Self::Camera(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for V4l2SpecError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Camera(e) => Some(e.as_ref()),
            _ => None,
        }
    }
}

/// Splits at commas, except the one inside `fov=H,V`.
fn split_options(spec: &str) -> Vec<String> {
    let mut parts: Vec<String> = Vec::new();
    for piece in spec.split(',') {
        match parts.last_mut() {
            Some(last)
                if last.starts_with("fov=") && !last.contains(',') && !piece.contains('=') =>
            {
                last.push(',');
                last.push_str(piece);
            }
            _ => parts.push(piece.to_owned()),
        }
    }
    parts
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn no_file(path: &Path) -> Result<CameraInfo, std::io::Error> {
        Err(std::io::Error::other(format!(
            "{}: no such file",
            path.display()
        )))
    }

    #[test]
    fn specs_parse_and_bad_options_are_named() {
        let o = V4l2Options::from_spec(
            "/dev/video2,format=y16,size=640x480,fps=30,buffers=6,unit=0.1,fov=87,58",
            no_file,
        )
        .unwrap();
        assert_eq!(o.device, PathBuf::from("/dev/video2"));
        assert_eq!(o.format, Some(DepthFormat::Y16));
        assert_eq!(o.size, Some((640, 480)));
        assert_eq!(o.fps, Some(30));
        assert_eq!(o.buffers, 6);
        assert_eq!(o.depth_unit_mm, Some(0.1));
        assert_eq!(o.fov_deg, Some((87.0, 58.0)));
        let plain = V4l2Options::from_spec("/dev/video0", no_file).unwrap();
        assert_eq!(plain, V4l2Options::new("/dev/video0"));
        for (spec, named) in [
            ("/dev/video0,format=RGB3", "format=RGB3"),
            ("/dev/video0,size=640", "size=640"),
            ("/dev/video0,buffers=1000", "buffers=1000"),
            ("/dev/video0,unit=-1", "unit=-1"),
            ("/dev/video0,fov=200,10", "fov=200,10"),
            ("/dev/video0,colour=1", "colour"),
            (
                "/dev/video0,camera=/nonexistent/camera.toml",
                "/nonexistent/camera.toml",
            ),
            ("", "expected DEVICE"),
        ] {
            let err = V4l2Options::from_spec(spec, no_file)
                .unwrap_err()
                .to_string();
            assert!(err.contains(named), "{spec}: {err}");
        }
    }

    #[test]
    fn fourccs_of_the_depth_layouts() {
        assert_eq!(DepthFormat::from_fourcc(*b"Z16 "), Some(DepthFormat::Z16));
        assert_eq!(DepthFormat::from_fourcc(*b"Y16 "), Some(DepthFormat::Y16));
        assert_eq!(DepthFormat::from_fourcc(*b"YUYV"), None);
        assert_eq!(&DepthFormat::Z16.fourcc(), b"Z16 ");
    }
}
