//! The `ros2:/NAMESPACE[,domain=N][,connect=ENDPOINT][,listen=ENDPOINT][,mode=peer|client][,wait=MS]`
//! form of `--sink`.

use std::time::Duration;

use crate::{Error, Mode};

const FORM: &str =
    "ros2:/NAMESPACE[,domain=N][,connect=ENDPOINT][,listen=ENDPOINT][,mode=peer|client][,wait=MS]";

/// The largest ROS domain id (the DDS port range's; rmw_zenoh accepts it).
pub const MAX_DOMAIN: u32 = 232;

/// A parsed `ros2:` text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ros2Spec {
    /// The ROS namespace of the node and its topics: `/` or `/a/b`.
    pub namespace: String,
    /// The ROS domain id (`ROS_DOMAIN_ID`), 0 by default.
    pub domain: u32,
    /// Endpoints to connect to (rmw_zenoh's router: `tcp/127.0.0.1:7447`).
    pub connect: Vec<String>,
    /// Endpoints to listen on; none given: `tcp/127.0.0.1:0` for a peer.
    pub listen: Vec<String>,
    /// Peer or client.
    pub mode: Mode,
    /// How long to wait, once the session is open, for every topic to have
    /// a subscriber before the first message is sent; 0 does not wait.
    pub wait: Duration,
}

fn err(text: &str, what: String) -> Error {
    Error::Ros2Spec(format!("`ros2:{text}`: {what}"))
}

/// Whether `ns` is a ROS 2 namespace: `/`, or `/`-separated tokens of
/// letters, digits and `_` that do not start with a digit, no trailing `/`.
fn valid_namespace(ns: &str) -> bool {
    match ns.strip_prefix('/') {
        Some("") => true,
        Some(rest) => rest.split('/').all(|t| {
            t.chars().next().is_some_and(|c| !c.is_ascii_digit())
                && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        }),
        None => false,
    }
}

impl Ros2Spec {
    /// Parses what follows `ros2:`.
    pub fn parse(text: &str) -> Result<Self, Error> {
        let mut parts = text.split(',');
        let namespace = parts.next().unwrap_or_default().trim();
        if namespace.is_empty() {
            return Err(err(text, format!("expected {FORM}")));
        }
        if !valid_namespace(namespace) {
            return Err(err(
                text,
                format!(
                    "namespace {namespace:?}: expected `/` or /NAME[/NAME...] with names of letters, digits and _ (not starting with a digit)"
                ),
            ));
        }
        let mut spec = Self {
            namespace: namespace.to_owned(),
            domain: 0,
            connect: Vec::new(),
            listen: Vec::new(),
            mode: Mode::Peer,
            wait: Duration::ZERO,
        };
        for part in parts {
            match part.trim().split_once('=') {
                Some(("domain", n)) => {
                    spec.domain = n
                        .parse()
                        .ok()
                        .filter(|d| *d <= MAX_DOMAIN)
                        .ok_or_else(|| {
                            err(text, format!("domain={n}: expected 0 to {MAX_DOMAIN}"))
                        })?;
                }
                Some(("connect", e)) if !e.is_empty() => spec.connect.push(e.to_owned()),
                Some(("listen", e)) if !e.is_empty() => spec.listen.push(e.to_owned()),
                Some(("mode", "peer")) => spec.mode = Mode::Peer,
                Some(("mode", "client")) => spec.mode = Mode::Client,
                Some(("mode", m)) => {
                    return Err(err(text, format!("mode={m}: expected peer or client")))
                }
                Some(("wait", ms)) => {
                    let ms: u64 = ms
                        .parse()
                        .map_err(|_| err(text, format!("wait={ms}: expected milliseconds")))?;
                    spec.wait = Duration::from_millis(ms);
                }
                _ => {
                    return Err(err(
                        text,
                        format!("unknown option `{part}`: expected domain=N, connect=ENDPOINT, listen=ENDPOINT, mode=peer|client or wait=MS"),
                    ))
                }
            }
        }
        if spec.mode == Mode::Client && spec.connect.is_empty() {
            return Err(err(
                text,
                "mode=client needs connect=ENDPOINT (the router)".into(),
            ));
        }
        if spec.mode == Mode::Client && !spec.listen.is_empty() {
            return Err(err(text, "a client does not listen".into()));
        }
        Ok(spec)
    }

    /// The fully qualified name of topic `leaf`: `/NAMESPACE/leaf`.
    pub fn topic(&self, leaf: &str) -> String {
        match self.namespace.as_str() {
            "/" => format!("/{leaf}"),
            ns => format!("{ns}/{leaf}"),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn forms_parse() {
        let s = Ros2Spec::parse("/omnisurf").unwrap();
        assert_eq!(s.namespace, "/omnisurf");
        assert_eq!(s.domain, 0);
        assert_eq!(s.mode, Mode::Peer);
        assert!(s.connect.is_empty() && s.listen.is_empty() && s.wait.is_zero());
        assert_eq!(s.topic("touches"), "/omnisurf/touches");
        let s = Ros2Spec::parse(
            "/lab/wall_2,domain=42,connect=tcp/127.0.0.1:7447,mode=client,wait=500",
        )
        .unwrap();
        assert_eq!(s.domain, 42);
        assert_eq!(s.connect, ["tcp/127.0.0.1:7447"]);
        assert_eq!(s.mode, Mode::Client);
        assert_eq!(s.wait, Duration::from_millis(500));
        assert_eq!(s.topic("gestures"), "/lab/wall_2/gestures");
        assert_eq!(Ros2Spec::parse("/").unwrap().topic("touches"), "/touches");
    }

    #[test]
    fn bad_forms_are_errors_that_name_the_field() {
        for (bad, field) in [
            ("", "expected ros2:/NAMESPACE"),
            ("omnisurf", "namespace"),
            ("/a/", "namespace"),
            ("/a//b", "namespace"),
            ("/2d", "namespace"),
            ("/a-b", "namespace"),
            ("/a,domain=233", "domain=233"),
            ("/a,domain=x", "domain=x"),
            ("/a,mode=router", "mode=router"),
            ("/a,mode=client", "mode=client"),
            (
                "/a,connect=tcp/127.0.0.1:1,mode=client,listen=tcp/127.0.0.1:2",
                "listen",
            ),
            ("/a,wait=soon", "wait=soon"),
            ("/a,speed=9", "speed=9"),
        ] {
            let e = Ros2Spec::parse(bad).unwrap_err().to_string();
            assert!(e.starts_with("ros2 sink: "), "{e}");
            assert!(e.contains(field), "{bad}: {e}");
        }
    }
}
