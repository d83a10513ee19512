//! Refusals over real HTTP: Host, Origin, token, messages, paths.

use super::*;

#[test]
fn the_console_refuses_other_hosts_origins_messages_and_paths() {
    let c = console(&["--source", "sim:demo", "--listen", "127.0.0.1:0"]);
    assert!(
        !c.url.contains("token"),
        "127.0.0.1 needs no token: {}",
        c.url
    );
    let a = c.addr;
    let origin = format!("http://{a}");
    assert_eq!(status_of(a, "GET", "/", &[], ""), 200);
    assert_eq!(
        status_of(a, "GET", "/api/state", &[("Origin", &origin)], ""),
        200
    );
    // DNS rebinding: a name that resolves to 127.0.0.1 but is not ours.
    let rebound = format!("attacker.example:{}", a.port());
    assert_eq!(
        status_of(a, "GET", "/api/state", &[("Host", &rebound)], ""),
        403
    );
    assert_eq!(status_of(a, "GET", "/", &[("Host", &rebound)], ""), 403);
    // Cross-site: another page's script posting to the console.
    let pause = r#"{"cmd":"pause"}"#;
    for evil in ["http://attacker.example", "null"] {
        assert_eq!(
            status_of(a, "POST", "/api/control", &[JSON, ("Origin", evil)], pause),
            403
        );
    }
    assert_eq!(
        status_of(
            a,
            "GET",
            "/api/state",
            &[("Sec-Fetch-Site", "cross-site")],
            ""
        ),
        403
    );
    // A form post (no preflight) is not a control message.
    assert_eq!(
        status_of(
            a,
            "POST",
            "/api/control",
            &[("Content-Type", "text/plain")],
            pause
        ),
        415
    );
    assert_eq!(
        status_of(
            a,
            "POST",
            "/api/control",
            &[JSON, ("Origin", &origin)],
            pause
        ),
        200
    );
    // Nothing the page sends names a file: no such message, no such route.
    for refused in [
        r#"{"cmd":"open","path":"/etc/passwd"}"#,
        r#"{"cmd":"pause","file":"/etc/passwd"}"#,
        r#"{"cmd":"calibrate","out":"/tmp/x.toml"}"#,
    ] {
        assert_eq!(
            status_of(a, "POST", "/api/control", &[JSON], refused),
            400,
            "{refused}"
        );
    }
    for path in [
        "/../../etc/passwd",
        "/etc/passwd",
        "/api/../Cargo.toml",
        "/console.js/../../x",
    ] {
        assert_eq!(status_of(a, "GET", path, &[], ""), 404, "{path}");
    }
    let (status, state) = http(a, "GET", "/api/state?path=/etc/passwd", &[], b"");
    assert_eq!(status, 200);
    let state: Value = serde_json::from_slice(&state).unwrap();
    assert_eq!(state["paused"], true);
    assert_eq!(state["source"], "simulation", "the kind, never a path");
}

#[test]
fn other_addresses_need_the_printed_token() {
    // 127.0.0.2 is on the loopback device but is not 127.0.0.1: the console
    // treats it as any other address.
    let c = console(&["--source", "sim:demo", "--listen", "127.0.0.2:0"]);
    let token = c
        .url
        .split_once("?token=")
        .map(|(_, t)| t.to_owned())
        .unwrap_or_else(|| panic!("no token in {}", c.url));
    assert_eq!(token.len(), 32);
    let a = c.addr;
    assert_eq!(status_of(a, "GET", "/api/state", &[], ""), 401);
    let mut wrong = token.clone().into_bytes();
    wrong[31] = if wrong[31] == b'0' { b'1' } else { b'0' };
    let wrong = String::from_utf8(wrong).unwrap();
    assert_eq!(
        status_of(a, "GET", &format!("/api/state?token={wrong}"), &[], ""),
        401
    );
    assert_eq!(
        status_of(a, "GET", "/api/state", &[("X-Omnisurf-Token", &wrong)], ""),
        401
    );
    assert_eq!(
        status_of(a, "POST", "/api/control", &[JSON], r#"{"cmd":"pause"}"#),
        401
    );
    assert_eq!(
        status_of(a, "GET", &format!("/api/state?token={token}"), &[], ""),
        200
    );
    // A picture exists only once a page asked for one: 200 or 204, but let through.
    let picture = status_of(
        a,
        "GET",
        "/api/frame.png",
        &[("X-Omnisurf-Token", &token)],
        "",
    );
    assert!(picture == 200 || picture == 204, "{picture}");
    // The page itself holds no data and is served without the token.
    assert_eq!(status_of(a, "GET", "/", &[], ""), 200);
}
