//! The errors of this crate.

use std::fmt;

/// What went wrong setting a Zenoh link up.
#[derive(Debug)]
pub enum Error {
    /// The `zenoh:` text is malformed.
    Spec(String),
    /// A key expression Zenoh does not accept.
    Key {
        /// The key expression.
        key: String,
        /// Zenoh's reason.
        reason: String,
    },
    /// Zenoh refused the configuration (an endpoint, the config file).
    Config(String),
    /// Opening the session failed (no router, a port in use...).
    Open(String),
    /// The worker thread could not be started.
    Io(std::io::Error),
    /// The `ros2:` text is malformed.
    Ros2Spec(String),
    /// A ROS 2 message definition this crate carries does not parse (a
    /// bug, caught by the tests).
    MsgDef {
        /// `pkg/msg/Name`.
        type_name: String,
        /// What is wrong.
        reason: String,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Spec(s) => write!(f, "zenoh sink: {s}"),
            Self::Key { key, reason } => write!(f, "zenoh key expression {key:?}: {reason}"),
            Self::Config(s) => write!(f, "zenoh configuration: {s}"),
            Self::Open(s) => write!(f, "zenoh session: {s}"),
            Self::Io(e) => write!(f, "zenoh sink worker: {e}"),
            Self::Ros2Spec(s) => write!(f, "ros2 sink: {s}"),
            Self::MsgDef { type_name, reason } => {
                write!(f, "ROS 2 message definition {type_name}: {reason}")
            }
        }
    }
}

impl std::error::Error for Error {}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Self::Io(e)
    }
}
