//! Who may talk to the console. The console can pause a replay and shows
//! what the camera sees, so a web page elsewhere must not reach it: requests
//! whose `Host` is a name other than `localhost` are refused (DNS rebinding
//! points a name the attacker owns at 127.0.0.1; an IP literal cannot be
//! rebound), requests from another origin are refused (cross-site requests),
//! and off the loopback address every data or control request needs the
//! token printed at start, compared in constant time.

use std::net::{IpAddr, SocketAddr};

/// The checks for one listening address.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Access {
    port: u16,
    /// The token the API needs (`None` on 127.0.0.1 and ::1).
    token: Option<String>,
}

/// What a request carries that the checks read.
#[derive(Debug, Clone, Copy, Default)]
pub struct RequestFacts<'a> {
    /// The `Host` header.
    pub host: Option<&'a str>,
    /// The `Origin` header.
    pub origin: Option<&'a str>,
    /// The `Sec-Fetch-Site` header.
    pub fetch_site: Option<&'a str>,
    /// The token the request gave (`?token=` or `X-Omnisurf-Token`).
    pub token: Option<&'a str>,
    /// Whether it asks for data or control (the page's own files need no token).
    pub api: bool,
}

/// Why a request was refused, with the HTTP status to answer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// 403 (Host, Origin) or 401 (token).
    pub status: u16,
    /// Said to the client.
    pub reason: String,
}

fn refuse(status: u16, reason: impl Into<String>) -> Refusal {
    Refusal {
        status,
        reason: reason.into(),
    }
}

/// Whether the console needs no token on `ip`: only the loopback addresses
/// a user means by "this machine" (127.0.0.1 and ::1).
pub fn open_without_token(ip: IpAddr) -> bool {
    ip == IpAddr::from([127, 0, 0, 1]) || ip == IpAddr::from([0u16, 0, 0, 0, 0, 0, 0, 1])
}

/// A fresh random token: 128 bits from the operating system, as hex.
pub fn new_token() -> Result<String, TokenError> {
    use rand::RngCore;
    let mut bytes = [0u8; 16];
    rand::rngs::OsRng
        .try_fill_bytes(&mut bytes)
        .map_err(TokenError)?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// Why [`new_token`] made no token: the operating system gave no random
/// bytes.
#[derive(Debug)]
pub struct TokenError(rand::Error);

impl std::fmt::Display for TokenError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "no random token could be made: {}", self.0)
    }
}

impl std::error::Error for TokenError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.0)
    }
}

/// Equality that takes the same time wherever the first difference is, so
/// the token cannot be guessed a character at a time by timing.
pub fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false; // the token's length is no secret
    }
    a.iter().zip(b).fold(0u8, |diff, (x, y)| diff | (x ^ y)) == 0
}

/// Splits a `Host` value into host and port (80 when none is given).
fn split_host(host: &str) -> Option<(&str, u16)> {
    let (name, port) = if let Some(rest) = host.strip_prefix('[') {
        let (inside, after) = rest.split_once(']')?;
        let port = match after {
            "" => 80,
            p => p.strip_prefix(':')?.parse().ok()?,
        };
        return inside
            .parse::<std::net::Ipv6Addr>()
            .ok()
            .map(|_| (inside, port));
    } else {
        match host.rsplit_once(':') {
            Some((n, p)) => (n, p.parse().ok()?),
            None => (host, 80),
        }
    };
    Some((name, port))
}

impl Access {
    /// The checks for a console listening on `addr`, with `token` required
    /// there (give one exactly when [`open_without_token`] is false).
    pub fn new(addr: SocketAddr, token: Option<String>) -> Self {
        Self {
            port: addr.port(),
            token,
        }
    }

    /// The token, if one is required.
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref()
    }

    /// Whether `host` (a `Host` header) names this console: `localhost` or
    /// an IP literal, with the console's port.
    pub fn host_allowed(&self, host: &str) -> bool {
        let Some((name, port)) = split_host(host) else {
            return false;
        };
        port == self.port
            && (name.eq_ignore_ascii_case("localhost")
                || name.parse::<std::net::Ipv4Addr>().is_ok()
                || name.parse::<std::net::Ipv6Addr>().is_ok())
    }

    /// Checks one request; `Ok` when it may be answered.
    pub fn check(&self, r: &RequestFacts<'_>) -> Result<(), Refusal> {
        let host = r
            .host
            .ok_or_else(|| refuse(403, "no Host header: refused"))?;
        if !self.host_allowed(host) {
            return Err(refuse(
                403,
                format!(
                    "Host `{host}` refused: open the console by IP address or localhost, port {}",
                    self.port
                ),
            ));
        }
        if let Some(origin) = r.origin {
            if origin != format!("http://{host}") {
                return Err(refuse(
                    403,
                    format!("Origin `{origin}` refused: only the console's own page may ask"),
                ));
            }
        }
        if r.fetch_site == Some("cross-site") {
            return Err(refuse(403, "cross-site request refused"));
        }
        if let (true, Some(expected)) = (r.api, self.token.as_deref()) {
            let given = r.token.unwrap_or("");
            if !constant_time_eq(given.as_bytes(), expected.as_bytes()) {
                return Err(refuse(
                    401,
                    "missing or wrong token: open the URL the console printed at start",
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn facts<'a>(
        host: &'a str,
        origin: Option<&'a str>,
        token: Option<&'a str>,
    ) -> RequestFacts<'a> {
        RequestFacts {
            host: Some(host),
            origin,
            fetch_site: None,
            token,
            api: true,
        }
    }

    #[test]
    fn loopback_needs_no_token_and_other_addresses_do() {
        assert!(open_without_token("127.0.0.1".parse().unwrap()));
        assert!(open_without_token("::1".parse().unwrap()));
        assert!(!open_without_token("0.0.0.0".parse().unwrap()));
        assert!(!open_without_token("127.0.0.2".parse().unwrap()));
        assert!(!open_without_token("192.0.2.7".parse().unwrap()));
    }

    #[test]
    fn hosts_other_than_ip_literals_and_localhost_are_refused() {
        let access = Access::new("127.0.0.1:8090".parse().unwrap(), None);
        for ok in [
            "127.0.0.1:8090",
            "localhost:8090",
            "LOCALHOST:8090",
            "[::1]:8090",
            "10.1.2.3:8090",
        ] {
            assert_eq!(access.check(&facts(ok, None, None)), Ok(()), "{ok}");
        }
        for bad in [
            "evil.example:8090",
            "127.0.0.1.nip.io:8090",
            "127.0.0.1:8091",
            "127.0.0.1",
            "[::1]",
            "[::1:8090",
            "",
        ] {
            let refusal = access.check(&facts(bad, None, None)).unwrap_err();
            assert_eq!(refusal.status, 403, "{bad}");
        }
        let none = RequestFacts::default();
        assert_eq!(access.check(&none).unwrap_err().status, 403);
    }

    #[test]
    fn other_origins_and_cross_site_fetches_are_refused() {
        let access = Access::new("127.0.0.1:8090".parse().unwrap(), None);
        let host = "127.0.0.1:8090";
        assert_eq!(
            access.check(&facts(host, Some("http://127.0.0.1:8090"), None)),
            Ok(())
        );
        for bad in [
            "http://evil.example",
            "null",
            "http://localhost:8090",
            "https://127.0.0.1:8090",
        ] {
            assert_eq!(
                access
                    .check(&facts(host, Some(bad), None))
                    .unwrap_err()
                    .status,
                403,
                "{bad}"
            );
        }
        let cross = RequestFacts {
            fetch_site: Some("cross-site"),
            ..facts(host, None, None)
        };
        assert_eq!(access.check(&cross).unwrap_err().status, 403);
    }

    #[test]
    fn the_api_needs_the_token_and_the_page_does_not() {
        let token = new_token().unwrap();
        assert_eq!(token.len(), 32);
        assert_ne!(token, new_token().unwrap());
        let access = Access::new("0.0.0.0:8090".parse().unwrap(), Some(token.clone()));
        let host = "192.0.2.7:8090";
        assert_eq!(access.check(&facts(host, None, Some(&token))), Ok(()));
        assert_eq!(
            access.check(&facts(host, None, None)).unwrap_err().status,
            401
        );
        // The last character changed: a token right but for one place.
        let last = if token.ends_with('0') { '1' } else { '0' };
        let wrong = format!("{}{last}", &token[..31]);
        assert_eq!(
            access
                .check(&facts(host, None, Some(&wrong)))
                .unwrap_err()
                .status,
            401
        );
        assert_eq!(
            access
                .check(&facts(host, None, Some(&token[..31])))
                .unwrap_err()
                .status,
            401
        );
        let page = RequestFacts {
            api: false,
            ..facts(host, None, None)
        };
        assert_eq!(access.check(&page), Ok(()));
    }

    proptest! {
        #[test]
        fn constant_time_eq_is_equality(a in proptest::collection::vec(any::<u8>(), 0..40),
                                        b in proptest::collection::vec(any::<u8>(), 0..40)) {
            prop_assert_eq!(constant_time_eq(&a, &b), a == b);
            prop_assert!(constant_time_eq(&a, &a.clone()));
        }

        #[test]
        fn only_localhost_or_ip_literals_with_the_port_pass(host in "[a-zA-Z0-9.:\\[\\]-]{0,30}") {
            let access = Access::new("127.0.0.1:8090".parse().unwrap(), None);
            let allowed = access.host_allowed(&host);
            if allowed {
                let (name, port) = split_host(&host).unwrap();
                prop_assert_eq!(port, 8090);
                prop_assert!(name.eq_ignore_ascii_case("localhost") || name.parse::<IpAddr>().is_ok());
            }
        }
    }
}
