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
    pub fn parse(body: &[u8]) -> Result<Self, String> {
        if body.len() > MAX_MESSAGE {
            return Err(format!("message longer than {MAX_MESSAGE} bytes"));
        }
        let value: serde_json::Value =
            serde_json::from_slice(body).map_err(|e| format!("not JSON: {e}"))?;
        let object = value
            .as_object()
            .ok_or("expected an object such as {\"cmd\":\"pause\"}")?;
        if let Some(key) = object.keys().find(|k| k.as_str() != "cmd") {
            return Err(format!("unknown field `{key}`: only `cmd` is accepted"));
        }
        match object.get("cmd").and_then(serde_json::Value::as_str) {
            Some("pause") => Ok(Self::Pause),
            Some("play") => Ok(Self::Play),
            Some("step") => Ok(Self::Step),
            _ => Err("`cmd` must be \"pause\", \"play\" or \"step\"".into()),
        }
    }
}

/// Parses a guided calibration message: exactly `{"cmd":"start"}`,
/// `"done"`, `"undo"` or `"save"`. Like [`Control`], it names no file: the
/// calibration is saved where `--out` says.
pub fn parse_guide(body: &[u8]) -> Result<crate::guide::GuideCommand, String> {
    use crate::guide::GuideCommand;
    if body.len() > MAX_MESSAGE {
        return Err(format!("message longer than {MAX_MESSAGE} bytes"));
    }
    let value: serde_json::Value =
        serde_json::from_slice(body).map_err(|e| format!("not JSON: {e}"))?;
    let object = value
        .as_object()
        .ok_or("expected an object such as {\"cmd\":\"start\"}")?;
    if let Some(key) = object.keys().find(|k| k.as_str() != "cmd") {
        return Err(format!("unknown field `{key}`: only `cmd` is accepted"));
    }
    match object.get("cmd").and_then(serde_json::Value::as_str) {
        Some("start") => Ok(GuideCommand::Start),
        Some("done") => Ok(GuideCommand::Done),
        Some("undo") => Ok(GuideCommand::Undo),
        Some("save") => Ok(GuideCommand::Save),
        _ => Err("`cmd` must be \"start\", \"done\", \"undo\" or \"save\"".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_three_commands_parse_and_nothing_else() {
        assert_eq!(Control::parse(br#"{"cmd":"pause"}"#), Ok(Control::Pause));
        assert_eq!(
            Control::parse(br#" { "cmd" : "play" } "#),
            Ok(Control::Play)
        );
        assert_eq!(Control::parse(br#"{"cmd":"step"}"#), Ok(Control::Step));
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
            .contains("longer"));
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
            prop_assert_eq!(Control::parse(body.as_bytes()), Ok(c));
        }
    }
}
