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
        /// Zenoh's error, or why omnisurf refuses it.
        reason: Box<dyn std::error::Error + Send + Sync>,
    },
    /// Zenoh refused the configuration (an endpoint, the config file);
    /// displays as `zenoh configuration: [<at>: ]<why>`.
    Config {
        /// What was refused: the config file, or `KEY = VALUE`.
        at: Option<String>,
        /// Zenoh's (or the JSON encoder's) error.
        error: Box<dyn std::error::Error + Send + Sync>,
    },
    /// Opening the session, or declaring on it, failed (no router, a port
    /// in use...); displays as `zenoh session: [<key>: ]<why>`.
    Open {
        /// The key expression declared on, where the message names it.
        key: Option<String>,
        /// Zenoh's error.
        error: Box<dyn std::error::Error + Send + Sync>,
    },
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
            Self::Config { at, error } => {
                f.write_str("zenoh configuration: ")?;
                write_at(f, at.as_deref(), error)
            }
            Self::Open { key, error } => {
                f.write_str("zenoh session: ")?;
                write_at(f, key.as_deref(), error)
            }
            Self::Io(e) => write!(f, "zenoh sink worker: {e}"),
            Self::Ros2Spec(s) => write!(f, "ros2 sink: {s}"),
            Self::MsgDef { type_name, reason } => {
                write!(f, "ROS 2 message definition {type_name}: {reason}")
            }
        }
    }
}

/// `[<at>: ]<error>`.
fn write_at(f: &mut fmt::Formatter<'_>, at: Option<&str>, error: &dyn fmt::Display) -> fmt::Result {
    match at {
        Some(at) => write!(f, "{at}: {error}"),
        None => write!(f, "{error}"),
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Key { reason: error, .. }
            | Self::Config { error, .. }
            | Self::Open { error, .. } => Some(error.as_ref()),
            Self::Io(e) => Some(e),
            _ => None,
        }
    }
}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Self::Io(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zenoh_errors_read_as_their_messages_did() {
        let config = Error::Config {
            at: Some("mode = \"x\"".into()),
            error: "no such mode".into(),
        };
        assert_eq!(
            config.to_string(),
            "zenoh configuration: mode = \"x\": no such mode"
        );
        let open = Error::Open {
            key: None,
            error: "no router".into(),
        };
        assert_eq!(open.to_string(), "zenoh session: no router");
        assert!(
            std::error::Error::source(&open).is_some(),
            "keeps Zenoh's error"
        );
    }
}
