//! The Zenoh configuration a spec stands for, and opening a session.
//!
//! Defaults differ from Zenoh's own on purpose: multicast scouting is off
//! (nothing is sent beyond the endpoints named) and a peer that is given no
//! `listen=` listens on `tcp/127.0.0.1:0`, not on every interface.

use zenoh::{Config, Session, Wait};

use crate::{Error, Mode, ZenohSpec};

/// The configuration of a session for `spec`: from its `config=` file if
/// it has one (what the spec gives as well on top), else omnisurf's.
pub fn zenoh_config(spec: &ZenohSpec) -> Result<Config, Error> {
    let Some(path) = &spec.config else {
        return config_for(spec.mode, &spec.connect, &spec.listen);
    };
    let mut config = Config::from_file(path).map_err(|error| Error::Config {
        at: Some(path.display().to_string()),
        error,
    })?;
    let mut settings = Vec::new();
    if spec.mode_given {
        settings.push(("mode", format!("\"{}\"", spec.mode.as_str())));
    }
    if !spec.connect.is_empty() {
        settings.push(("connect/endpoints", json(&spec.connect)?));
    }
    if !spec.listen.is_empty() {
        settings.push(("listen/endpoints", json(&spec.listen)?));
    }
    for (key, value) in &settings {
        config
            .insert_json5(key, value)
            .map_err(setting(key, value))?;
    }
    Ok(config)
}

/// A list of endpoints as the JSON Zenoh's configuration takes.
fn json(v: &[String]) -> Result<String, Error> {
    serde_json::to_string(v).map_err(|e| Error::Config {
        at: None,
        error: Box::new(e),
    })
}

/// For `map_err`: Zenoh refused `key = value`.
fn setting(key: &str, value: &str) -> impl FnOnce(zenoh::Error) -> Error {
    let at = Some(format!("{key} = {value}"));
    move |error| Error::Config { at, error }
}

/// The configuration of a session in `mode` with these endpoints (shared by
/// the `zenoh:` and the `ros2:` sinks).
pub(crate) fn config_for(
    mode: Mode,
    connect: &[String],
    listen: &[String],
) -> Result<Config, Error> {
    let mut config = Config::default();
    let listen = match (mode, listen.is_empty()) {
        (Mode::Peer, true) => vec!["tcp/127.0.0.1:0".to_owned()],
        _ => listen.to_vec(),
    };
    let settings = [
        ("mode", format!("\"{}\"", mode.as_str())),
        ("connect/endpoints", json(connect)?),
        ("listen/endpoints", json(&listen)?),
        ("scouting/multicast/enabled", "false".to_owned()),
    ];
    for (key, value) in &settings {
        config
            .insert_json5(key, value)
            .map_err(setting(key, value))?;
    }
    Ok(config)
}

/// Opens a session. A peer whose `connect=` endpoint is not up yet still
/// opens (Zenoh keeps trying it in the background); a client without its
/// router fails here, and the caller retries.
pub fn open(config: Config) -> Result<Session, Error> {
    zenoh::open(config)
        .wait()
        .map_err(|error| Error::Open { key: None, error })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn by_default_a_peer_listens_on_loopback_only_and_does_not_scout() {
        let spec = ZenohSpec::parse("omnisurf/wall").unwrap();
        let config = zenoh_config(&spec).unwrap();
        let listen: Vec<String> =
            serde_json::from_str(&config.get_json("listen/endpoints").unwrap()).unwrap();
        assert_eq!(listen, ["tcp/127.0.0.1:0"]);
        assert_eq!(
            config.get_json("scouting/multicast/enabled").unwrap(),
            "false"
        );
        assert_eq!(config.get_json("mode").unwrap(), "\"peer\"");
    }

    #[test]
    fn endpoints_given_are_used() {
        let spec = ZenohSpec::parse("a,connect=tcp/127.0.0.1:7447,mode=client").unwrap();
        let config = zenoh_config(&spec).unwrap();
        let connect: Vec<String> =
            serde_json::from_str(&config.get_json("connect/endpoints").unwrap()).unwrap();
        assert_eq!(connect, ["tcp/127.0.0.1:7447"]);
        let listen: Vec<String> =
            serde_json::from_str(&config.get_json("listen/endpoints").unwrap()).unwrap();
        assert!(listen.is_empty());
        assert!(zenoh_config(&ZenohSpec::parse("a,connect=nonsense").unwrap()).is_err());
    }

    #[test]
    fn a_config_file_is_the_base_and_the_spec_goes_on_top() {
        let dir =
            std::env::temp_dir().join(format!("omnisurf-zenoh-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("zenoh.json5");
        std::fs::write(
            &file,
            r#"{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:7447"] } }"#,
        )
        .unwrap();
        let text = format!("a,config={}", file.display());
        let config = zenoh_config(&ZenohSpec::parse(&text).unwrap()).unwrap();
        assert_eq!(config.get_json("mode").unwrap(), "\"client\"");
        let text = format!(
            "a,config={},connect=tcp/127.0.0.1:9,mode=peer",
            file.display()
        );
        let config = zenoh_config(&ZenohSpec::parse(&text).unwrap()).unwrap();
        assert_eq!(config.get_json("mode").unwrap(), "\"peer\"");
        let connect: Vec<String> =
            serde_json::from_str(&config.get_json("connect/endpoints").unwrap()).unwrap();
        assert_eq!(connect, ["tcp/127.0.0.1:9"]);
        let missing = ZenohSpec::parse("a,config=/nonexistent/zenoh.json5").unwrap();
        let err = zenoh_config(&missing).unwrap_err().to_string();
        assert!(err.contains("/nonexistent/zenoh.json5"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_tls_and_access_control_examples_of_the_docs_load() {
        let doc =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/zenoh.md"))
                .unwrap();
        let examples: Vec<&str> = doc
            .split("```json5\n")
            .skip(1)
            .map(|rest| rest.split("```").next().unwrap())
            .collect();
        assert_eq!(examples.len(), 2, "the fusing node's and a sensor node's");
        let dir = std::env::temp_dir().join(format!("omnisurf-zenoh-docs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (k, text) in examples.iter().enumerate() {
            let file = dir.join(format!("example-{k}.json5"));
            std::fs::write(&file, text).unwrap();
            let spec =
                ZenohSpec::parse(&format!("omnisurf/wall,config={}", file.display())).unwrap();
            let config = zenoh_config(&spec).unwrap_or_else(|e| panic!("example {k}: {e}"));
            assert_eq!(
                config.get_json("scouting/multicast/enabled").unwrap(),
                "false"
            );
            let tls = config
                .get_json("transport/link/tls/root_ca_certificate")
                .unwrap();
            assert_eq!(tls, "\"/etc/omnisurf/ca.pem\"");
        }
        let fusing = dir.join("example-0.json5");
        let spec = ZenohSpec::parse(&format!("a,config={}", fusing.display())).unwrap();
        let config = zenoh_config(&spec).unwrap();
        assert_eq!(config.get_json("access_control/enabled").unwrap(), "true");
        assert_eq!(
            config
                .get_json("access_control/default_permission")
                .unwrap(),
            "\"deny\""
        );
        // A field Zenoh does not know is refused, naming the file.
        let bad = dir.join("bad.json5");
        std::fs::write(
            &bad,
            r#"{ access_control: { enabled: true, default: "deny" } }"#,
        )
        .unwrap();
        let spec = ZenohSpec::parse(&format!("a,config={}", bad.display())).unwrap();
        let err = zenoh_config(&spec).unwrap_err().to_string();
        assert!(err.contains("bad.json5"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
