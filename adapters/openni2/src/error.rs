//! What can go wrong with OpenNI2, in words that say what to do.

use std::ffi::c_int;

/// An OpenNI2 failure.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OpenNi2Error {
    /// The runtime library could not be loaded.
    RuntimeMissing {
        /// The library asked for.
        library: String,
        /// The loader's reason.
        reason: String,
    },
    /// A call into the runtime failed.
    Call {
        /// The C function.
        call: &'static str,
        /// Its `OniStatus`.
        status: c_int,
        /// The runtime's extended error.
        message: String,
    },
    /// The device was lost and not reopened yet.
    NotOpen(String),
    /// A URI or path with a NUL byte in it.
    BadUri(String),
    /// The device has no depth sensor.
    NoDepthSensor(String),
    /// The depth stream's pixels are not in millimetres or 100 µm.
    UnsupportedFormat {
        /// The device.
        uri: String,
        /// Its `OniPixelFormat`.
        format: i32,
    },
    /// No depth mode of the device matches what was asked for.
    NoSuchMode {
        /// The device.
        uri: String,
        /// What was asked, e.g. `640x480@30`.
        wanted: String,
        /// The modes it has.
        available: String,
    },
}

impl std::fmt::Display for OpenNi2Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::RuntimeMissing { library, reason } => write!(
                f,
                "the OpenNI2 runtime ({library}) could not be loaded: {reason}; install it \
                 (Debian/Ubuntu: `apt-get install libopenni2-0`) or point \
                 OMNISURF_OPENNI2_LIB at libOpenNI2.so"
            ),
            Self::Call {
                call,
                status,
                message,
            } => {
                write!(f, "OpenNI2 {call} failed (status {status})")?;
                if !message.is_empty() {
                    write!(f, ": {message}")?;
                }
                Ok(())
            }
            Self::NotOpen(uri) => write!(f, "OpenNI2 device {uri} was lost; reopen it first"),
            Self::BadUri(uri) => write!(f, "OpenNI2 URI {uri:?} contains a NUL byte"),
            Self::NoDepthSensor(uri) => write!(f, "OpenNI2 device {uri} has no depth sensor"),
            Self::UnsupportedFormat { uri, format } => write!(
                f,
                "OpenNI2 device {uri}: depth pixel format {format} is not in millimetres (100) \
                 or 100 µm (101)"
            ),
            Self::NoSuchMode {
                uri,
                wanted,
                available,
            } => write!(
                f,
                "OpenNI2 device {uri} has no depth mode {wanted}; it has {available}"
            ),
        }
    }
}

impl std::error::Error for OpenNi2Error {}
