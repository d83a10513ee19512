//! Parsing of the command line's compact forms (`replay:DIR`, `u1,v1,u2,v2`),
//! each with an error that names the accepted forms.

use std::fmt;
use std::path::PathBuf;

use omnisurf_frames::Frames;
use omnisurf_replay::{Fakenect, Recording, ReplayError};

/// A compact form of the command line that does not parse; displays the
/// text found and the forms accepted.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum SpecError {
    /// Not one of [`SOURCE_FORMS`].
    Source(String),
    /// Neither one of [`SOURCE_FORMS`] nor `zenoh:`.
    RunSource(String),
    /// Not one of [`SINK_FORMS`].
    Sink(String),
    /// Not `WIDTHxHEIGHT`.
    Size(String),
    /// Not `count` comma-separated finite numbers.
    Numbers {
        /// What the numbers are (`horizon`, `depth range`...).
        what: String,
        /// The text found.
        text: String,
        /// How many numbers are expected.
        count: usize,
    },
    /// A workspace of fewer than three vertices.
    Polygon(String),
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Source(s) => write!(f, "unknown source `{s}`: expected {SOURCE_FORMS}"),
            Self::RunSource(s) => write!(
                f,
                "unknown source `{s}`: expected {SOURCE_FORMS} or zenoh:KEYEXPR[,connect=ENDPOINT][,listen=ENDPOINT][,mode=peer|client]"
            ),
            Self::Sink(s) => write!(f, "unknown sink `{s}`: expected {SINK_FORMS}"),
            Self::Size(s) => write!(
                f,
                "display size `{s}`: expected WIDTHxHEIGHT, e.g. 1024x768"
            ),
            Self::Numbers { what, text, count } => {
                write!(f, "{what} `{text}`: expected {count} comma-separated numbers")
            }
            Self::Polygon(s) => write!(
                f,
                "workspace `{s}`: expected at least three vertices u,v;u,v;u,v"
            ),
        }
    }
}

impl std::error::Error for SpecError {}

/// A source that [`open_frames`] cannot open.
#[derive(Debug)]
#[non_exhaustive]
pub enum OpenFramesError {
    /// The recording or fakenect dump is refused.
    Replay(ReplayError),
    /// The simulated scenario cannot be made.
    Scenario(crate::scenarios::ScenarioError),
    /// A live source, which is read in order only.
    Live,
}

impl fmt::Display for OpenFramesError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Replay(e) => write!(f, "{e}"),
            Self::Scenario(e) => write!(f, "{e}"),
            Self::Live => f.write_str("live sources are read in order by `omnisurf run` only"),
        }
    }
}

impl std::error::Error for OpenFramesError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Replay(e) => Some(e),
            Self::Scenario(e) => Some(e),
            Self::Live => None,
        }
    }
}

/// Where frames come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SourceSpec {
    /// A recording directory.
    Replay(PathBuf),
    /// A libfreenect fakenect dump.
    Fakenect(PathBuf),
    /// A simulated scenario, rendered on the fly.
    Sim(String),
    /// A V4L2 depth camera (a RealSense or Orbbec on Linux): `/dev/videoN`.
    V4l2(PathBuf),
    /// An OpenNI2 device or `.oni` recording.
    OpenNi2(String),
}

/// Accepted source forms, for error messages.
pub const SOURCE_FORMS: &str = "replay:DIR, fakenect:DIR, sim:SCENARIO, v4l2:DEVICE or openni2:URI";

impl std::str::FromStr for SourceSpec {
    type Err = SpecError;
    fn from_str(s: &str) -> Result<Self, SpecError> {
        match s.split_once(':') {
            Some(("replay", dir)) if !dir.is_empty() => Ok(Self::Replay(dir.into())),
            Some(("fakenect", dir)) if !dir.is_empty() => Ok(Self::Fakenect(dir.into())),
            Some(("sim", name)) if !name.is_empty() => Ok(Self::Sim(name.into())),
            Some(("v4l2", dev)) if !dev.is_empty() => Ok(Self::V4l2(dev.into())),
            Some(("openni2", uri)) if !uri.is_empty() => Ok(Self::OpenNi2(uri.into())),
            _ => Err(SpecError::Source(s.into())),
        }
    }
}

/// A source of `omnisurf run`: frames, or a remote sensor node's
/// detections (`zenoh:KEY[,options]`, feature `zenoh`, docs/zenoh.md).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RunSource {
    /// Frames read here.
    Frames(SourceSpec),
    /// What follows `zenoh:`.
    Zenoh(String),
}

impl std::str::FromStr for RunSource {
    type Err = SpecError;
    fn from_str(s: &str) -> Result<Self, SpecError> {
        match s.split_once(':') {
            Some(("zenoh", rest)) if !rest.is_empty() => Ok(Self::Zenoh(rest.into())),
            // The run's error names every form, the frame sources' too.
            _ => s
                .parse()
                .map(Self::Frames)
                .map_err(|_: SpecError| SpecError::RunSource(s.into())),
        }
    }
}

/// Where events go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SinkSpec {
    /// JSONL to a file, or to stdout for `-`.
    Jsonl(Option<PathBuf>),
    /// One human-readable line per event on stdout.
    Stdout,
    /// Binary wire frames over a serial port: `PATH[@BAUD]`.
    Serial(String),
    /// CAN frames: `slcan:PATH[@BITRATE][,options]` or `socketcan:IFACE`.
    Can(String),
    /// TUIO 1.1 over UDP: `[HOST:PORT]`.
    Tuio(String),
    /// A Linux touchscreen through uinput: the device name (empty: default).
    Uinput(String),
    /// Zenoh publishers (feature `zenoh`): `KEYEXPR[,options]`.
    Zenoh(String),
    /// ROS 2 topics the way rmw_zenoh publishes them (feature `zenoh`):
    /// `/NAMESPACE[,domain=N][,options]`.
    Ros2(String),
}

/// Accepted sink forms.
pub const SINK_FORMS: &str = "jsonl:PATH, jsonl:- (stdout), stdout, serial:PATH[@BAUD], \
can:slcan:PATH[@BITRATE], can:socketcan:IFACE, tuio:[HOST:PORT], uinput[:NAME], zenoh:KEYEXPR[,connect=ENDPOINT][,listen=ENDPOINT][,mode=peer|client][,wait=MS] \
or ros2:/NAMESPACE[,domain=N][,connect=ENDPOINT][,listen=ENDPOINT][,mode=peer|client][,wait=MS]";

impl std::str::FromStr for SinkSpec {
    type Err = SpecError;
    fn from_str(s: &str) -> Result<Self, SpecError> {
        match s.split_once(':') {
            _ if s == "stdout" => Ok(Self::Stdout),
            _ if s == "tuio" => Ok(Self::Tuio(String::new())),
            _ if s == "uinput" => Ok(Self::Uinput(String::new())),
            Some(("jsonl", "-")) => Ok(Self::Jsonl(None)),
            Some(("jsonl", path)) if !path.is_empty() => Ok(Self::Jsonl(Some(path.into()))),
            Some(("serial", rest)) if !rest.is_empty() => Ok(Self::Serial(rest.into())),
            Some(("can", rest)) if rest.starts_with("slcan:") || rest.starts_with("socketcan:") => {
                Ok(Self::Can(rest.into()))
            }
            Some(("tuio", rest)) => Ok(Self::Tuio(rest.into())),
            Some(("uinput", name)) => Ok(Self::Uinput(name.into())),
            Some(("zenoh", rest)) if !rest.is_empty() => Ok(Self::Zenoh(rest.into())),
            Some(("ros2", rest)) if !rest.is_empty() => Ok(Self::Ros2(rest.into())),
            _ => Err(SpecError::Sink(s.into())),
        }
    }
}

/// Parses `WxH` (a display size in pixels).
pub fn size(s: &str) -> Result<(u32, u32), SpecError> {
    s.split_once('x')
        .and_then(|(w, h)| Some((w.trim().parse().ok()?, h.trim().parse().ok()?)))
        .filter(|&(w, h): &(u32, u32)| w > 0 && h > 0)
        .ok_or_else(|| SpecError::Size(s.into()))
}

/// Parses `a,b,c,...` into exactly `N` finite numbers.
pub fn numbers<const N: usize>(s: &str, what: &str) -> Result<[f32; N], SpecError> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let bad = || SpecError::Numbers {
        what: what.into(),
        text: s.into(),
        count: N,
    };
    if parts.len() != N {
        return Err(bad());
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p
            .parse::<f32>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(bad)?;
    }
    Ok(out)
}

/// Parses a polygon `u,v;u,v;u,v...` (at least three vertices).
pub fn polygon(s: &str) -> Result<Vec<(f32, f32)>, SpecError> {
    let vertices = s
        .split(';')
        .map(|p| numbers::<2>(p, "workspace vertex").map(|[u, v]| (u, v)))
        .collect::<Result<Vec<_>, _>>()?;
    if vertices.len() < 3 {
        return Err(SpecError::Polygon(s.into()));
    }
    Ok(vertices)
}

/// Opens a recorded or simulated source for random access (a sim: source
/// rendered with `seed`); live sources are read in order only.
pub fn open_frames(
    source: &SourceSpec,
    seed: u64,
) -> Result<Box<dyn Frames + Send>, OpenFramesError> {
    Ok(match source {
        SourceSpec::Replay(dir) => Box::new(Recording::open(dir).map_err(OpenFramesError::Replay)?),
        SourceSpec::Fakenect(dir) => {
            Box::new(Fakenect::open(dir).map_err(OpenFramesError::Replay)?)
        }
        SourceSpec::Sim(name) => {
            crate::scenarios::lateral(name, seed, 20.0)
                .map_err(OpenFramesError::Scenario)?
                .frames
        }
        SourceSpec::V4l2(_) | SourceSpec::OpenNi2(_) => return Err(OpenFramesError::Live),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sources_and_sinks_parse_or_name_the_forms() {
        assert_eq!(
            "replay:rec".parse::<SourceSpec>(),
            Ok(SourceSpec::Replay("rec".into()))
        );
        assert_eq!(
            "sim:demo".parse::<SourceSpec>(),
            Ok(SourceSpec::Sim("demo".into()))
        );
        assert_eq!(
            "zenoh:omnisurf/wall/sensor/left".parse::<RunSource>(),
            Ok(RunSource::Zenoh("omnisurf/wall/sensor/left".into()))
        );
        assert_eq!(
            "sim:demo".parse::<RunSource>(),
            Ok(RunSource::Frames(SourceSpec::Sim("demo".into())))
        );
        assert!("zenoh:"
            .parse::<RunSource>()
            .unwrap_err()
            .to_string()
            .contains("zenoh:KEYEXPR"));
        let err = "kinect:/dev/video0"
            .parse::<SourceSpec>()
            .unwrap_err()
            .to_string();
        assert!(err.contains("replay:DIR"), "{err}");
        assert_eq!("jsonl:-".parse::<SinkSpec>(), Ok(SinkSpec::Jsonl(None)));
        assert_eq!(
            "tuio:127.0.0.1:3333".parse::<SinkSpec>(),
            Ok(SinkSpec::Tuio("127.0.0.1:3333".into()))
        );
        assert_eq!(
            "can:slcan:/dev/ttyACM0@500000".parse::<SinkSpec>(),
            Ok(SinkSpec::Can("slcan:/dev/ttyACM0@500000".into()))
        );
        assert!("can:/dev/x".parse::<SinkSpec>().is_err());
        assert_eq!(
            "uinput".parse::<SinkSpec>(),
            Ok(SinkSpec::Uinput(String::new()))
        );
        assert_eq!(
            "uinput:table".parse::<SinkSpec>(),
            Ok(SinkSpec::Uinput("table".into()))
        );
        assert_eq!(
            "zenoh:omnisurf/wall,connect=tcp/127.0.0.1:7447".parse::<SinkSpec>(),
            Ok(SinkSpec::Zenoh(
                "omnisurf/wall,connect=tcp/127.0.0.1:7447".into()
            ))
        );
        assert!("zenoh:".parse::<SinkSpec>().is_err());
        assert_eq!(size("1024x768"), Ok((1024, 768)));
        assert!(size("1024").is_err());
        assert!("tcp:1"
            .parse::<SinkSpec>()
            .unwrap_err()
            .to_string()
            .contains("jsonl:PATH"));
    }

    #[test]
    fn numbers_and_polygons() {
        assert_eq!(
            numbers::<4>("1, 2,3,4", "horizon"),
            Ok([1.0, 2.0, 3.0, 4.0])
        );
        assert!(numbers::<4>("1,2,3", "horizon").is_err());
        assert!(numbers::<2>("1,nan", "x").is_err());
        assert_eq!(polygon("0,0;10,0;10,10").map(|p| p.len()), Ok(3));
        assert!(polygon("0,0;10,0").is_err());
    }
}
