//! What the page may ask the console to do. The set is closed and no
//! message carries a path or a name: the page can steer the playback of
//! the source given on the command line and nothing else.

/// Largest control message accepted, bytes.
pub const MAX_MESSAGE: usize = 256;

/// A control message from the page: `{"cmd":"pause"}`, `{"cmd":"play"}`
/// or `{"cmd":"step"}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Hold the replay at the frame shown.
    Pause,
    /// Go on at the recording's own pace.
    Play,
    /// One frame on, staying paused.
    Step,
}

impl Control {
    /// The message's `cmd`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Pause => "pause",
            Self::Play => "play",
            Self::Step => "step",
        }
    }

    /// Parses a message body; anything but exactly one known `cmd` is
    /// refused, with the reason.
    pub fn parse(body: &[u8]) -> Result<Self, MessageError> {
        match command(body, &CONTROL)? {
            "pause" => Ok(Self::Pause),
            "play" => Ok(Self::Play),
            _ => Ok(Self::Step),
        }
    }
}

/// The commands one kind of message knows, and how a refusal names them.
struct Known {
    /// The accepted `cmd` values.
    commands: &'static [&'static str],
    /// The example an object is asked for with.
    example: &'static str,
    /// The accepted values, as the refusal lists them.
    listed: &'static str,
}

const CONTROL: Known = Known {
    commands: &["pause", "play", "step"],
    example: "{\"cmd\":\"pause\"}",
    listed: "\"pause\", \"play\" or \"step\"",
};

const GUIDE: Known = Known {
    commands: &["start", "done", "undo", "save"],
    example: "{\"cmd\":\"start\"}",
    listed: "\"start\", \"done\", \"undo\" or \"save\"",
};

/// Why a message from the page was refused. Its text goes back to the page
/// as the reply's body.
#[derive(Debug)]
#[non_exhaustive]
pub enum MessageError {
    /// The body is longer than [`MAX_MESSAGE`].
    TooLong,
    /// The body is not JSON.
    NotJson(serde_json::Error),
    /// The JSON is not an object; displays the object asked for.
    NotAnObject {
        /// An accepted message, as an example.
        example: &'static str,
    },
    /// The object has a field other than `cmd`.
    UnknownField(String),
    /// `cmd` is missing, not a string or not a known command.
    UnknownCommand {
        /// The accepted commands, as listed to the page.
        expected: &'static str,
    },
}

impl std::fmt::Display for MessageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::TooLong => write!(f, "message longer than {MAX_MESSAGE} bytes"),
            Self::NotJson(e) => write!(f, "not JSON: {e}"),
            Self::NotAnObject { example } => write!(f, "expected an object such as {example}"),
            Self::UnknownField(key) => {
                write!(f, "unknown field `{key}`: only `cmd` is accepted")
            }
            Self::UnknownCommand { expected } => write!(f, "`cmd` must be {expected}"),
        }
    }
}

impl std::error::Error for MessageError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::NotJson(e) => Some(e),
            _ => None,
        }
    }
}

/// The known `cmd` of a message that has exactly that one field.
fn command(body: &[u8], known: &Known) -> Result<&'static str, MessageError> {
    if body.len() > MAX_MESSAGE {
        return Err(MessageError::TooLong);
    }
    let value: serde_json::Value = serde_json::from_slice(body).map_err(MessageError::NotJson)?;
    let object = value.as_object().ok_or(MessageError::NotAnObject {
        example: known.example,
    })?;
    if let Some(key) = object.keys().find(|k| k.as_str() != "cmd") {
        return Err(MessageError::UnknownField(key.clone()));
    }
    let cmd = object.get("cmd").and_then(serde_json::Value::as_str);
    known
        .commands
        .iter()
        .find(|c| Some(**c) == cmd)
        .copied()
        .ok_or(MessageError::UnknownCommand {
            expected: known.listed,
        })
}

/// Parses a guided calibration message: exactly `{"cmd":"start"}`,
/// `"done"`, `"undo"` or `"save"`. Like [`Control`], it names no file: the
/// calibration is saved where `--out` says.
pub fn parse_guide(body: &[u8]) -> Result<crate::guide::GuideCommand, MessageError> {
    use crate::guide::GuideCommand;
    Ok(match command(body, &GUIDE)? {
        "start" => GuideCommand::Start,
        "done" => GuideCommand::Done,
        "undo" => GuideCommand::Undo,
        _ => GuideCommand::Save,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_three_commands_parse_and_nothing_else() {
        assert_eq!(
            Control::parse(br#"{"cmd":"pause"}"#).ok(),
            Some(Control::Pause)
        );
        assert_eq!(
            Control::parse(br#" { "cmd" : "play" } "#).ok(),
            Some(Control::Play)
        );
        assert_eq!(
            Control::parse(br#"{"cmd":"step"}"#).ok(),
            Some(Control::Step)
        );
        for bad in [
            &br#"{"cmd":"calibrate","path":"/etc/passwd"}"#[..],
            br#"{"cmd":"pause","file":"x"}"#,
            br#"{"cmd":"open"}"#,
            br#"{"cmd":1}"#,
            br#"{}"#,
            br#"["pause"]"#,
            br#""pause""#,
            b"pause",
            b"",
        ] {
            assert!(
                Control::parse(bad).is_err(),
                "{}",
                String::from_utf8_lossy(bad)
            );
        }
        let long = format!(r#"{{"cmd":"pause"{}}}"#, " ".repeat(MAX_MESSAGE));
        assert!(Control::parse(long.as_bytes())
            .unwrap_err()
            .to_string()
            .contains("longer"));
    }

    /// The refusals' texts are the page's reply bodies.
    #[test]
    fn refusals_say_why() {
        let say = |body: &[u8]| Control::parse(body).unwrap_err().to_string();
        let guide = |body: &[u8]| parse_guide(body).unwrap_err().to_string();
        assert_eq!(say(b"[]"), r#"expected an object such as {"cmd":"pause"}"#);
        assert_eq!(
            guide(b"[]"),
            r#"expected an object such as {"cmd":"start"}"#
        );
        assert_eq!(
            say(br#"{"cmd":"open"}"#),
            r#"`cmd` must be "pause", "play" or "step""#
        );
        assert_eq!(
            guide(br#"{"cmd":1}"#),
            r#"`cmd` must be "start", "done", "undo" or "save""#
        );
        assert_eq!(
            say(br#"{"cmd":"pause","path":"x"}"#),
            "unknown field `path`: only `cmd` is accepted"
        );
        assert!(say(b"pause").starts_with("not JSON: "));
        let long = vec![b' '; MAX_MESSAGE + 1];
        assert_eq!(say(&long), "message longer than 256 bytes");
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(body in proptest::collection::vec(any::<u8>(), 0..300)) {
            let _ = Control::parse(&body);
            let _ = parse_guide(&body);
        }

        /// An object is accepted exactly when its only field is a known `cmd`.
        #[test]
        fn objects_pass_only_with_one_known_cmd(
            fields in proptest::collection::btree_map("[a-z]{1,6}", "[a-z/.]{0,8}", 0..4),
        ) {
            let body = serde_json::to_vec(&fields).unwrap();
            let known = ["pause", "play", "step"];
            let expected = fields.len() == 1
                && fields.get("cmd").is_some_and(|c| known.contains(&c.as_str()));
            let parsed = Control::parse(&body);
            prop_assert_eq!(parsed.is_ok(), expected, "{:?}", fields);
            let guide = ["start", "done", "undo", "save"];
            let expected = fields.len() == 1
                && fields.get("cmd").is_some_and(|c| guide.contains(&c.as_str()));
            prop_assert_eq!(parse_guide(&body).is_ok(), expected, "{:?}", fields);
            if let Ok(c) = parsed {
                prop_assert_eq!(Some(c.name()), fields.get("cmd").map(String::as_str));
            }
        }

        /// Every command survives a round trip through its JSON form.
        #[test]
        fn commands_round_trip(i in 0usize..3) {
            let c = [Control::Pause, Control::Play, Control::Step][i];
            let body = format!(r#"{{"cmd":"{}"}}"#, c.name());
            prop_assert_eq!(Control::parse(body.as_bytes()).ok(), Some(c));
        }
    }
}
