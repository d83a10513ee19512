//! The `zenoh:KEYEXPR[,connect=ENDPOINT][,listen=ENDPOINT][,mode=peer|client][,wait=MS][,config=FILE]`
//! form of `--sink` (and of `--publish` and `--source`).

use std::path::PathBuf;
use std::time::Duration;

use zenoh::key_expr::OwnedKeyExpr;

use crate::Error;

/// A Zenoh session's role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Talks to other peers directly (and to routers).
    #[default]
    Peer,
    /// Talks to one router only (`connect=` required).
    Client,
}

impl Mode {
    /// The name Zenoh's configuration uses.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Peer => "peer",
            Self::Client => "client",
        }
    }
}

/// A parsed `zenoh:` text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ZenohSpec {
    /// The key expression everything is published below.
    pub key: OwnedKeyExpr,
    /// Endpoints to connect to (`tcp/127.0.0.1:7447`), any number.
    pub connect: Vec<String>,
    /// Endpoints to listen on; none given: `tcp/127.0.0.1:0` for a peer
    /// (loopback only, a free port), nothing for a client.
    pub listen: Vec<String>,
    /// Peer or client.
    pub mode: Mode,
    /// Whether `mode=` was given (with a `config=` file, the file's mode
    /// stands unless it was).
    pub mode_given: bool,
    /// A Zenoh configuration file (TLS, access control...): the session
    /// starts from it instead of omnisurf's defaults; `connect=`, `listen=`
    /// and `mode=` given as well override it.
    pub config: Option<PathBuf>,
    /// How long to wait, once the session is open, for a subscriber to
    /// match before the first record is sent (so a replay's first touches
    /// are not published to nobody); 0 (the default) does not wait.
    pub wait: Duration,
}

impl ZenohSpec {
    /// Parses what follows `zenoh:`.
    pub fn parse(text: &str) -> Result<Self, Error> {
        let mut parts = text.split(',');
        let key = parts.next().unwrap_or_default().trim();
        if key.is_empty() {
            return Err(Error::Spec(format!(
                "`zenoh:{text}`: expected zenoh:KEYEXPR[,connect=ENDPOINT][,listen=ENDPOINT][,mode=peer|client][,wait=MS]"
            )));
        }
        let key = OwnedKeyExpr::autocanonize(key.to_owned()).map_err(|reason| Error::Key {
            key: key.to_owned(),
            reason,
        })?;
        if key.as_str().contains(['*', '$']) {
            return Err(Error::Key {
                key: key.to_string(),
                reason: "a publisher's key expression cannot hold wildcards".into(),
            });
        }
        let mut spec = Self {
            key,
            connect: Vec::new(),
            listen: Vec::new(),
            mode: Mode::Peer,
            mode_given: false,
            config: None,
            wait: Duration::ZERO,
        };
        for part in parts {
            match part.trim().split_once('=') {
                Some(("connect", e)) if !e.is_empty() => spec.connect.push(e.to_owned()),
                Some(("listen", e)) if !e.is_empty() => spec.listen.push(e.to_owned()),
                Some(("mode", "peer")) => (spec.mode, spec.mode_given) = (Mode::Peer, true),
                Some(("mode", "client")) => (spec.mode, spec.mode_given) = (Mode::Client, true),
                Some(("config", f)) if !f.is_empty() => spec.config = Some(f.into()),
                Some(("wait", ms)) => {
                    let ms: u64 = ms
                        .parse()
                        .map_err(|_| Error::Spec(format!("wait={ms}: expected milliseconds")))?;
                    spec.wait = Duration::from_millis(ms);
                }
                _ => {
                    return Err(Error::Spec(format!(
                        "unknown option `{part}` in `zenoh:{text}`: expected connect=ENDPOINT, listen=ENDPOINT, mode=peer|client, wait=MS or config=FILE"
                    )))
                }
            }
        }
        if spec.mode == Mode::Client && spec.connect.is_empty() && spec.config.is_none() {
            return Err(Error::Spec(format!(
                "`zenoh:{text}`: mode=client needs connect=ENDPOINT (the router)"
            )));
        }
        if spec.mode == Mode::Client && !spec.listen.is_empty() {
            return Err(Error::Spec(format!(
                "`zenoh:{text}`: a client does not listen"
            )));
        }
        Ok(spec)
    }

    /// The key `KEYEXPR/leaf`.
    pub fn below(&self, leaf: &str) -> String {
        format!("{}/{leaf}", self.key)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn forms_parse() {
        let s = ZenohSpec::parse("omnisurf/wall").unwrap();
        assert_eq!(s.key.as_str(), "omnisurf/wall");
        assert_eq!(s.mode, Mode::Peer);
        assert!(s.connect.is_empty() && s.listen.is_empty());
        let s = ZenohSpec::parse("omnisurf/wall,connect=tcp/127.0.0.1:7447,mode=client,wait=500")
            .unwrap();
        assert_eq!(s.connect, ["tcp/127.0.0.1:7447"]);
        assert_eq!(s.mode, Mode::Client);
        assert_eq!(s.wait, Duration::from_millis(500));
        assert_eq!(s.below("touches"), "omnisurf/wall/touches");
        let s = ZenohSpec::parse("a,config=/etc/zenoh.json5").unwrap();
        assert_eq!(s.config, Some(PathBuf::from("/etc/zenoh.json5")));
        assert!(!s.mode_given);
    }

    #[test]
    fn bad_forms_are_errors() {
        for bad in [
            "",
            "omnisurf/*",
            "a//b,mode=router",
            "a,mode=client",
            "a,connect=tcp/127.0.0.1:1,mode=client,listen=tcp/127.0.0.1:2",
            "a,wait=soon",
            "a,speed=9",
        ] {
            assert!(ZenohSpec::parse(bad).is_err(), "{bad}");
        }
    }
}
