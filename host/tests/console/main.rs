//! `omnisurf console` from outside: its refusals (Host, Origin, token,
//! messages, paths) over real HTTP, and its live view in a real browser:
//! headless Chromium driven over WebDriver (Debian's `chromium` and
//! `chromium-driver`, installed by tests/run-all.sh), which must show
//! frames and touches and pause and step a recording. The screenshots go
//! to `$OMNISURF_SCREENSHOTS` (docs/images/console to refresh the docs'),
//! else to cargo's temporary directory.
//!
//! `server`: the console as a process and HTTP to it; `security`: its
//! refusals; `browser`: WebDriver; `live`: the live view; `lateral`,
//! `surface`: guided calibrations played by a simulated user.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine;
use serde_json::{json, Value};

mod browser;
mod lateral;
mod live;
mod security;
mod server;
mod surface;

use browser::*;
use lateral::*;
use server::*;
use surface::*;
