//! The V4L2 nodes that can stream depth, for `omnisurf devices`.

use v4l::video::Capture;
use v4l::Device;

use crate::spec::DepthFormat;

/// A format a node offers: four-character code, the driver's description,
/// and its frame sizes (discrete ones, or a stepwise range's two ends).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FormatInfo {
    /// e.g. `Y16 `.
    pub fourcc: [u8; 4],
    /// e.g. `16-bit Greyscale`.
    pub description: String,
    /// Sizes in pixels.
    pub sizes: Vec<(u32, u32)>,
}

/// A capture node and what it offers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// `/dev/videoN`.
    pub path: String,
    /// The driver's name for the card.
    pub card: String,
    /// The driver.
    pub driver: String,
    /// The formats it offers.
    pub formats: Vec<FormatInfo>,
    /// Whether it offers `Z16 ` or `Y16 `.
    pub depth_capable: bool,
}

/// Every V4L2 node on the system, depth-capable or not.
pub fn nodes() -> Vec<NodeInfo> {
    let mut nodes: Vec<NodeInfo> = v4l::context::enum_devices()
        .iter()
        .filter_map(|node| {
            let device = Device::with_path(node.path()).ok()?;
            let caps = device.query_caps().ok()?;
            let formats: Vec<FormatInfo> = device
                .enum_formats()
                .unwrap_or_default()
                .into_iter()
                .map(|d| {
                    let sizes = device
                        .enum_framesizes(d.fourcc)
                        .unwrap_or_default()
                        .into_iter()
                        .flat_map(|s| match s.size {
                            v4l::framesize::FrameSizeEnum::Discrete(d) => vec![(d.width, d.height)],
                            v4l::framesize::FrameSizeEnum::Stepwise(s) => {
                                vec![(s.min_width, s.min_height), (s.max_width, s.max_height)]
                            }
                        })
                        .collect();
                    FormatInfo {
                        fourcc: d.fourcc.repr,
                        description: d.description,
                        sizes,
                    }
                })
                .collect();
            let depth_capable = formats
                .iter()
                .any(|f| DepthFormat::from_fourcc(f.fourcc).is_some());
            Some(NodeInfo {
                path: node.path().display().to_string(),
                card: caps.card,
                driver: caps.driver,
                formats,
                depth_capable,
            })
        })
        .collect();
    nodes.sort_by(|a, b| a.path.cmp(&b.path));
    nodes
}
