//! Live sources (OpenNI2 devices and `.oni` files, V4L2 cameras) as the run
//! loop's [`FrameStream`]s: frames in the order the device gives them; a
//! damaged frame is `Bad`; a device that goes away is `Lost`, and asking
//! again tries to reopen it; a recording's end is `End`. Each source is
//! compiled in by its cargo feature.

use omnisurf_frames::LiveStream;

use crate::spec::SourceSpec;

/// A live source that cannot be opened.
#[derive(Debug)]
#[non_exhaustive]
pub enum LiveError {
    /// The OpenNI2 device or recording could not be opened.
    #[cfg(feature = "openni2")]
    OpenNi2(omnisurf_openni2::OpenNi2Error),
    /// A `v4l2:` source's options do not parse, or its camera file cannot
    /// be read (the message names the option or the file).
    #[cfg(feature = "v4l2")]
    V4l2Options(omnisurf_v4l2::V4l2SpecError),
    /// The V4L2 camera could not be opened.
    #[cfg(feature = "v4l2")]
    V4l2(omnisurf_v4l2::V4l2Error),
    /// This build has no sources of this kind; says which feature adds them.
    NotBuilt {
        /// The cargo feature (`openni2`, `v4l2`).
        feature: &'static str,
        /// The kind of source, in words.
        what: &'static str,
    },
    /// The spec is not of a live source.
    NotLive(SourceSpec),
}

impl std::fmt::Display for LiveError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            #[cfg(feature = "openni2")]
            Self::OpenNi2(e) => write!(f, "{e}"),
            #[cfg(feature = "v4l2")]
            Self::V4l2Options(e) => write!(f, "{e}"),
            #[cfg(feature = "v4l2")]
            Self::V4l2(e) => write!(f, "{e}"),
            Self::NotBuilt { feature, what } => write!(
                f,
                "this omnisurf was built without {what} sources: rebuild with \
                 `cargo build --release -p omnisurf --features {feature}` (see README, Live sources)"
            ),
            Self::NotLive(spec) => write!(f, "{spec:?} is not a live source"),
        }
    }
}

impl std::error::Error for LiveError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            #[cfg(feature = "openni2")]
            Self::OpenNi2(e) => Some(e),
            #[cfg(feature = "v4l2")]
            Self::V4l2Options(e) => Some(e),
            #[cfg(feature = "v4l2")]
            Self::V4l2(e) => Some(e),
            _ => None,
        }
    }
}

/// Opens a `v4l2:` or `openni2:` source, or says which feature it needs.
pub fn open(spec: &SourceSpec) -> Result<LiveStream, LiveError> {
    match spec {
        #[cfg(feature = "openni2")]
        SourceSpec::OpenNi2(uri) => {
            let source =
                omnisurf_openni2::OpenNi2Source::open(uri, omnisurf_openni2::OpenOptions::new())
                    .map_err(LiveError::OpenNi2)?;
            if source.intrinsics_from() == omnisurf_openni2::IntrinsicsFrom::NominalFov {
                eprintln!(
                    "omnisurf: openni2:{uri} reports no field of view; assuming 58 x 45 degrees"
                );
            }
            Ok(LiveStream::new(Box::new(source)))
        }
        #[cfg(not(feature = "openni2"))]
        SourceSpec::OpenNi2(_) => Err(not_built("openni2", "OpenNI2")),
        #[cfg(feature = "v4l2")]
        SourceSpec::V4l2(spec) => {
            let spec = spec.display().to_string();
            let options =
                omnisurf_v4l2::V4l2Options::from_spec(&spec, omnisurf_replay::read_camera)
                    .map_err(LiveError::V4l2Options)?;
            let source = omnisurf_v4l2::V4l2Source::open(options).map_err(LiveError::V4l2)?;
            if source.intrinsics_from() == omnisurf_v4l2::IntrinsicsFrom::NominalFov {
                let (h, v) = omnisurf_v4l2::NOMINAL_FOV_DEG;
                eprintln!(
                    "omnisurf: v4l2:{spec}: no camera file or fov= given; assuming {h} x {v} degrees"
                );
            }
            Ok(LiveStream::new(Box::new(source)))
        }
        #[cfg(not(feature = "v4l2"))]
        SourceSpec::V4l2(_) => Err(not_built("v4l2", "V4L2")),
        other => Err(LiveError::NotLive(other.clone())),
    }
}

#[cfg_attr(all(feature = "openni2", feature = "v4l2"), allow(dead_code))]
fn not_built(feature: &'static str, what: &'static str) -> LiveError {
    LiveError::NotBuilt { feature, what }
}

/// `omnisurf devices`: the live sources this build can see, and how to
/// read each; the kinds left out of the build say which feature adds them.
pub fn devices_report() -> String {
    let mut out = String::new();
    #[cfg(feature = "v4l2")]
    {
        out.push_str("V4L2 nodes:\n");
        let nodes = omnisurf_v4l2::nodes();
        if nodes.is_empty() {
            out.push_str("  none\n");
        }
        for n in nodes {
            let formats: Vec<String> = n
                .formats
                .iter()
                .map(|f| {
                    let sizes: Vec<String> =
                        f.sizes.iter().map(|(w, h)| format!("{w}x{h}")).collect();
                    format!(
                        "{} [{}]",
                        omnisurf_v4l2::fourcc_text(f.fourcc).trim(),
                        sizes.join(" ")
                    )
                })
                .collect();
            let verdict = if n.depth_capable {
                format!("depth: --source v4l2:{}", n.path)
            } else {
                "no 16-bit depth format".to_owned()
            };
            out.push_str(&format!(
                "  {} {} ({}): {verdict}\n    {}\n",
                n.path,
                n.card,
                n.driver,
                formats.join(", ")
            ));
        }
    }
    #[cfg(not(feature = "v4l2"))]
    out.push_str("V4L2: not in this build (--features v4l2)\n");
    #[cfg(feature = "openni2")]
    {
        out.push_str("OpenNI2 devices:\n");
        match omnisurf_openni2::devices() {
            Ok(devices) if devices.is_empty() => {
                out.push_str("  none (the runtime's Dummy device is openni2:Dummy)\n")
            }
            Ok(devices) => {
                for d in devices {
                    out.push_str(&format!(
                        "  {} {} ({:04x}:{:04x}): --source openni2:{}\n",
                        d.vendor, d.name, d.usb_vendor_id, d.usb_product_id, d.uri
                    ));
                }
            }
            Err(e) => out.push_str(&format!("  {e}\n")),
        }
    }
    #[cfg(not(feature = "openni2"))]
    out.push_str("OpenNI2: not in this build (--features openni2)\n");
    #[cfg(feature = "usb")]
    {
        out.push_str("USB depth cameras:\n");
        match omnisurf_usb::context().and_then(|c| omnisurf_usb::list(&c)) {
            Ok(devices) => {
                let known: Vec<_> = devices.iter().filter(|d| d.known().is_some()).collect();
                if known.is_empty() {
                    out.push_str(&format!(
                        "  none known among {} USB devices\n",
                        devices.len()
                    ));
                }
                for d in known {
                    out.push_str(&format!("  {d}\n"));
                }
            }
            Err(e) => out.push_str(&format!("  USB unavailable: {e}\n")),
        }
    }
    #[cfg(not(feature = "usb"))]
    out.push_str("USB: not in this build (--features usb)\n");
    out
}
