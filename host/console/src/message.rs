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
    commands: &["start", "done", "undo", "save", "horizon"],
    example: "{\"cmd\":\"start\"}",
    listed: "\"start\", \"done\", \"undo\", \"save\" or \"horizon\"",
};

/// The fields a horizon message has besides `cmd`.
const HORIZON_FIELDS: &str = "`cmd`, `v` and `rows`";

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
    /// The object has a field its command does not take.
    UnknownField {
        /// The field.
        key: String,
        /// The fields the command takes, as listed to the page.
        accepted: &'static str,
    },
    /// `cmd` is missing, not a string or not a known command.
    UnknownCommand {
        /// The accepted commands, as listed to the page.
        expected: &'static str,
    },
    /// A horizon message's `v` is not two numbers.
    HorizonRows,
    /// A row of L in a horizon message lies outside the image.
    RowOutside {
        /// The row asked for.
        row: f64,
        /// The image's height, rows.
        height: u16,
    },
    /// A horizon message's `rows` (τh) is not a whole number from 1 to
    /// the image's height.
    ZoneRows {
        /// The image's height, rows.
        height: u16,
    },
}

impl std::fmt::Display for MessageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::TooLong => write!(f, "message longer than {MAX_MESSAGE} bytes"),
            Self::NotJson(e) => write!(f, "not JSON: {e}"),
            Self::NotAnObject { example } => write!(f, "expected an object such as {example}"),
            Self::UnknownField { key, accepted } => {
                write!(f, "unknown field `{key}`: only {accepted} accepted")
            }
            Self::UnknownCommand { expected } => write!(f, "`cmd` must be {expected}"),
            Self::HorizonRows => f.write_str(
                "`v` must be two numbers: the rows of L at the image's first and last columns",
            ),
            Self::RowOutside { row, height } => write!(
                f,
                "row {row} of L is outside the image: rows 0 to {}",
                height.saturating_sub(1)
            ),
            Self::ZoneRows { height } => write!(
                f,
                "`rows` (τh) must be a whole number of rows from 1 to {height}"
            ),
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

/// The body as a JSON object, refused if too long or not one.
fn object(
    body: &[u8],
    known: &Known,
) -> Result<serde_json::Map<String, serde_json::Value>, MessageError> {
    if body.len() > MAX_MESSAGE {
        return Err(MessageError::TooLong);
    }
    let value: serde_json::Value = serde_json::from_slice(body).map_err(MessageError::NotJson)?;
    match value {
        serde_json::Value::Object(o) => Ok(o),
        _ => Err(MessageError::NotAnObject {
            example: known.example,
        }),
    }
}

/// The known `cmd` of `object`.
fn command_of(
    object: &serde_json::Map<String, serde_json::Value>,
    known: &Known,
) -> Result<&'static str, MessageError> {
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

/// Refuses a field of `object` not in `fields`.
fn only(
    object: &serde_json::Map<String, serde_json::Value>,
    fields: &[&str],
    accepted: &'static str,
) -> Result<(), MessageError> {
    match object.keys().find(|k| !fields.contains(&k.as_str())) {
        Some(key) => Err(MessageError::UnknownField {
            key: key.clone(),
            accepted,
        }),
        None => Ok(()),
    }
}

/// The known `cmd` of a message that has exactly that one field.
fn command(body: &[u8], known: &Known) -> Result<&'static str, MessageError> {
    let object = object(body, known)?;
    only(&object, &["cmd"], "`cmd` is")?;
    command_of(&object, known)
}

/// Parses a guided calibration message: exactly `{"cmd":"start"}`,
/// `"done"`, `"undo"` or `"save"`, or `{"cmd":"horizon","v":[V0,V1],
/// "rows":N}`, L moved on the page: its rows at the image's first and last
/// columns, each inside an image of `height` rows, and τh, 1 to `height`
/// rows. Like [`Control`], it names no file: the calibration is saved
/// where `--out` says.
pub fn parse_guide(body: &[u8], height: u16) -> Result<crate::guide::GuideCommand, MessageError> {
    use crate::guide::GuideCommand;
    let object = object(body, &GUIDE)?;
    let cmd = command_of(&object, &GUIDE);
    if cmd.as_ref().is_ok_and(|c| *c == "horizon") {
        only(&object, &["cmd", "v", "rows"], HORIZON_FIELDS)?;
        return horizon(&object, height);
    }
    only(&object, &["cmd"], "`cmd` is")?;
    Ok(match cmd? {
        "start" => GuideCommand::Start,
        "done" => GuideCommand::Done,
        "undo" => GuideCommand::Undo,
        _ => GuideCommand::Save,
    })
}

/// A horizon message's L and τh, bounds checked.
fn horizon(
    object: &serde_json::Map<String, serde_json::Value>,
    height: u16,
) -> Result<crate::guide::GuideCommand, MessageError> {
    let v = object
        .get("v")
        .and_then(serde_json::Value::as_array)
        .filter(|v| v.len() == 2)
        .ok_or(MessageError::HorizonRows)?;
    let mut line = [0f32; 2];
    for (end, value) in line.iter_mut().zip(v) {
        let row = value.as_f64().ok_or(MessageError::HorizonRows)?;
        if !(0.0..=f64::from(height) - 1.0).contains(&row) {
            return Err(MessageError::RowOutside { row, height });
        }
        *end = row as f32;
    }
    let rows = object
        .get("rows")
        .and_then(serde_json::Value::as_u64)
        .filter(|n| (1..=u64::from(height)).contains(n))
        .and_then(|n| u16::try_from(n).ok())
        .ok_or(MessageError::ZoneRows { height })?;
    Ok(crate::guide::GuideCommand::Horizon { line, rows })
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
        let guide = |body: &[u8]| parse_guide(body, 480).unwrap_err().to_string();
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
            r#"`cmd` must be "start", "done", "undo", "save" or "horizon""#
        );
        for (body, reason) in [
            (
                &br#"{"cmd":"horizon","v":[10,612],"rows":20}"#[..],
                "row 612 of L is outside the image: rows 0 to 479",
            ),
            (
                br#"{"cmd":"horizon","v":[-0.5,10],"rows":20}"#,
                "row -0.5 of L is outside the image: rows 0 to 479",
            ),
            (
                br#"{"cmd":"horizon","v":[10],"rows":20}"#,
                "`v` must be two numbers: the rows of L at the image's first and last columns",
            ),
            (
                br#"{"cmd":"horizon","v":[10,11],"rows":0}"#,
                "`rows` (τh) must be a whole number of rows from 1 to 480",
            ),
            (
                br#"{"cmd":"horizon","v":[10,11],"rows":20,"out":"x"}"#,
                "unknown field `out`: only `cmd`, `v` and `rows` accepted",
            ),
            (
                br#"{"cmd":"start","v":[10,11]}"#,
                "unknown field `v`: only `cmd` is accepted",
            ),
        ] {
            assert_eq!(guide(body), reason, "{}", String::from_utf8_lossy(body));
        }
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
            let _ = parse_guide(&body, 480);
        }

        /// Whatever a horizon message's fields hold, parsing does not panic.
        #[test]
        fn arbitrary_horizon_fields_never_panic(
            v in "[-+0-9.e,\\[\\]\"a-z ]{0,40}",
            rows in "[-+0-9.e\"a-z]{0,12}",
            height in any::<u16>(),
        ) {
            let body = format!(r#"{{"cmd":"horizon","v":{v},"rows":{rows}}}"#);
            let _ = parse_guide(body.as_bytes(), height);
        }

        /// A horizon message is accepted exactly when both rows of L lie
        /// inside the image and τh is 1 to its height, and gives them back.
        #[test]
        fn horizons_pass_only_inside_the_image(
            v0 in -100.0f64..700.0,
            v1 in -100.0f64..700.0,
            rows in -5i64..700,
            height in 1u16..600,
        ) {
            let body = serde_json::to_vec(&serde_json::json!({
                "cmd": "horizon", "v": [v0, v1], "rows": rows,
            })).unwrap();
            let inside = |v: f64| (0.0..=f64::from(height) - 1.0).contains(&v);
            let expected = inside(v0) && inside(v1) && rows >= 1 && rows <= i64::from(height);
            let parsed = parse_guide(&body, height);
            prop_assert_eq!(parsed.is_ok(), expected, "{:?}", parsed);
            match parsed {
                Ok(crate::guide::GuideCommand::Horizon { line, rows: n }) => {
                    prop_assert_eq!(line, [v0 as f32, v1 as f32]);
                    prop_assert_eq!(i64::from(n), rows);
                }
                Ok(other) => prop_assert!(false, "{:?}", other),
                Err(e) => {
                    let said = e.to_string();
                    prop_assert!(said.contains("outside the image") || said.contains("τh"), "{}", said);
                }
            }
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
            prop_assert_eq!(parse_guide(&body, 480).is_ok(), expected, "{:?}", fields);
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
