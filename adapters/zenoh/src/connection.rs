//! What the `zenoh:` and the `ros2:` links share: a session that is
//! reopened with backoff while it cannot be opened, watched for its
//! `connect=` endpoints, and waited on once for subscribers.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use zenoh::{Config, Session, Wait};

use crate::{session, Error};

/// The link's connection, as the program reports it in the status.
#[derive(Debug, Default)]
pub struct LinkState {
    up: AtomicBool,
    failures: AtomicU64,
}

impl LinkState {
    /// Whether the session is open and (when `connect=` was given) connected.
    pub fn up(&self) -> bool {
        self.up.load(Ordering::Relaxed)
    }
    /// Sessions that failed to open plus connections lost, so far.
    pub fn failures(&self) -> u64 {
        self.failures.load(Ordering::Relaxed)
    }
    fn fail(&self) {
        self.failures.fetch_add(1, Ordering::Relaxed);
        self.up.store(false, Ordering::Relaxed);
    }
}

/// First and longest wait between two attempts to open the session.
const BACKOFF: (Duration, Duration) = (Duration::from_millis(250), Duration::from_secs(5));
/// How often the connection to the `connect=` endpoints is looked at.
const CHECK_EVERY: Duration = Duration::from_millis(100);

/// An open session and what a link declared on it (publishers, tokens).
struct Open<D> {
    session: Session,
    declared: D,
    connected: bool,
}

/// A link's session, opened on the sink's worker thread when first needed
/// and reopened with backoff while it fails.
pub(crate) struct Connection<D> {
    config: Config,
    /// Whether `connect=` endpoints were given: then up means connected.
    connects: bool,
    /// How long to wait, once, for subscribers (`wait=`).
    wait: Duration,
    state: Arc<LinkState>,
    open: Option<Open<D>>,
    retry_at: Instant,
    backoff: Duration,
    checked_at: Instant,
    waited: bool,
}

impl<D> Connection<D> {
    /// Nothing is opened yet; `state` is what the program reads.
    pub(crate) fn new(
        config: Config,
        connects: bool,
        wait: Duration,
        state: Arc<LinkState>,
    ) -> Self {
        Self {
            config,
            connects,
            wait,
            state,
            open: None,
            retry_at: Instant::now(),
            backoff: BACKOFF.0,
            checked_at: Instant::now(),
            waited: wait.is_zero(),
        }
    }

    /// Before a record: opens the session if it is closed and its backoff
    /// has passed (`declare` declares the link's publishers on it), and the
    /// first time it is open waits up to `wait=` until `matched`.
    pub(crate) fn prepare(
        &mut self,
        declare: impl FnOnce(&Session) -> Result<D, Error>,
        matched: impl Fn(&D) -> bool,
    ) {
        self.ensure_open(declare);
        if !self.waited && self.open.is_some() {
            self.wait_for_subscribers(matched);
        }
    }

    /// While no record comes: reopening, and looking at the connection.
    pub(crate) fn idle(&mut self, declare: impl FnOnce(&Session) -> Result<D, Error>) {
        self.ensure_open(declare);
        if self.checked_at.elapsed() >= CHECK_EVERY {
            self.check();
        }
    }

    /// What was declared, while the session is open.
    pub(crate) fn declared(&mut self) -> Option<&mut D> {
        self.open.as_mut().map(|o| &mut o.declared)
    }

    pub(crate) fn is_up(&self) -> bool {
        self.state.up()
    }

    fn ensure_open(&mut self, declare: impl FnOnce(&Session) -> Result<D, Error>) {
        if self.open.is_some() || Instant::now() < self.retry_at {
            return;
        }
        let opened = session::open(self.config.clone())
            .and_then(|session| declare(&session).map(|declared| (session, declared)));
        match opened {
            Ok((session, declared)) => {
                self.backoff = BACKOFF.0;
                self.open = Some(Open {
                    session,
                    declared,
                    connected: false,
                });
                self.check();
            }
            Err(_) => {
                self.state.fail();
                self.retry_at = Instant::now() + self.backoff;
                self.backoff = (self.backoff * 2).min(BACKOFF.1);
            }
        }
    }

    /// Looks at whether a `connect=` endpoint is connected; a connection
    /// that goes counts as a failure (Zenoh reconnects by itself).
    fn check(&mut self) {
        self.checked_at = Instant::now();
        let Some(open) = self.open.as_mut() else {
            return;
        };
        let connected = !self.connects || has_neighbour(&open.session);
        if open.connected && !connected {
            self.state.failures.fetch_add(1, Ordering::Relaxed);
        }
        open.connected = connected;
        self.state.up.store(connected, Ordering::Relaxed);
    }

    fn wait_for_subscribers(&mut self, matched: impl Fn(&D) -> bool) {
        self.waited = true;
        let Some(open) = self.open.as_ref() else {
            return;
        };
        let end = Instant::now() + self.wait;
        while Instant::now() < end {
            if matched(&open.declared) {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        self.check();
    }

    /// Closes the session: the liveliness tokens go with it, so
    /// subscribers learn at once that this node is gone.
    pub(crate) fn close(&mut self) {
        if let Some(open) = self.open.take() {
            let _ = open.session.close().wait();
        }
    }
}

fn has_neighbour(session: &Session) -> bool {
    let info = session.info();
    info.routers_zid().wait().next().is_some() || info.peers_zid().wait().next().is_some()
}
