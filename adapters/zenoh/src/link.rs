//! The link behind a `zenoh:` sink (and a sensor node's `--publish`): one
//! publisher per topic, a liveliness token, and a session that is reopened
//! with backoff while it cannot be opened. Records arrive already encoded
//! (the program's JSONL objects, or detection messages).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use omnisurf_sinks::{Context, Delivery, Item, Link, Sink};
use zenoh::bytes::Encoding;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::{Config, Session, Wait};

use crate::{session, Error, ZenohSpec};

/// Which key below the sink's key expression a record goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    /// `KEYEXPR/touches`: touch events.
    Touches,
    /// `KEYEXPR/gestures`: gestures and the commands bound to them.
    Gestures,
    /// `KEYEXPR/status`: status at the heartbeat rate.
    Status,
    /// `KEYEXPR/detections`: a sensor node's detection messages.
    Detections,
}

impl Topic {
    /// What a `zenoh:` sink publishes.
    const EVENTS: &'static [Topic] = &[Topic::Touches, Topic::Gestures, Topic::Status];
    /// What a sensor node publishes.
    const SENSOR: &'static [Topic] = &[Topic::Detections];

    /// The last chunk of the key.
    pub fn leaf(self) -> &'static str {
        match self {
            Self::Touches => "touches",
            Self::Gestures => "gestures",
            Self::Status => "status",
            Self::Detections => "detections",
        }
    }

    fn encoding(self) -> Encoding {
        match self {
            Self::Detections => Encoding::APPLICATION_OCTET_STREAM,
            _ => Encoding::APPLICATION_JSON,
        }
    }
}

/// One encoded record for the queue.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Record {
    /// Where it goes.
    pub topic: Topic,
    /// Its payload: one JSON object, or one detection message.
    pub payload: Vec<u8>,
}

impl Item for Record {}

/// The link's connection, as the program reports it in the status.
#[derive(Debug, Default)]
pub struct LinkState {
    pub(crate) up: AtomicBool,
    pub(crate) failures: AtomicU64,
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
    pub(crate) fn fail(&self) {
        self.failures.fetch_add(1, Ordering::Relaxed);
        self.up.store(false, Ordering::Relaxed);
    }
}

/// First and longest wait between two attempts to open the session.
pub(crate) const BACKOFF: (Duration, Duration) =
    (Duration::from_millis(250), Duration::from_secs(5));
/// How often the connection to the `connect=` endpoints is looked at.
pub(crate) const CHECK_EVERY: Duration = Duration::from_millis(100);

struct Open {
    session: Session,
    publishers: Vec<(Topic, Publisher<'static>)>,
    _token: LivelinessToken,
    connected: bool,
}

impl Open {
    fn publisher(&self, topic: Topic) -> Option<&Publisher<'static>> {
        self.publishers
            .iter()
            .find(|(t, _)| *t == topic)
            .map(|(_, p)| p)
    }
}

struct ZenohLink {
    spec: ZenohSpec,
    topics: &'static [Topic],
    config: Config,
    state: Arc<LinkState>,
    open: Option<Open>,
    retry_at: Instant,
    backoff: Duration,
    checked_at: Instant,
    waited: bool,
}

impl ZenohLink {
    /// Opens the session if it is closed and its backoff has passed.
    fn ensure_open(&mut self) {
        if self.open.is_some() || Instant::now() < self.retry_at {
            return;
        }
        match open_publishers(&self.spec, self.topics, self.config.clone()) {
            Ok(open) => {
                self.backoff = BACKOFF.0;
                self.open = Some(open);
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
        let connected = self.spec.connect.is_empty() || has_neighbour(&open.session);
        if open.connected && !connected {
            self.state.failures.fetch_add(1, Ordering::Relaxed);
        }
        open.connected = connected;
        self.state.up.store(connected, Ordering::Relaxed);
    }

    /// Once, before the first record: waits up to `wait=` for a subscriber
    /// of the first topic (touches, or detections) to match.
    fn wait_for_subscriber(&mut self) {
        self.waited = true;
        let Some(open) = self.open.as_ref() else {
            return;
        };
        let end = Instant::now() + self.spec.wait;
        while Instant::now() < end {
            let matching = open
                .publisher(self.topics[0])
                .is_some_and(|p| p.matching_status().wait().is_ok_and(|m| m.matching()));
            if matching {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        self.check();
    }
}

pub(crate) fn has_neighbour(session: &Session) -> bool {
    let info = session.info();
    info.routers_zid().wait().next().is_some() || info.peers_zid().wait().next().is_some()
}

fn open_publishers(
    spec: &ZenohSpec,
    topics: &'static [Topic],
    config: Config,
) -> Result<Open, Error> {
    let session = session::open(config)?;
    let mut publishers = Vec::with_capacity(topics.len());
    for &topic in topics {
        // Nothing may be lost silently in Zenoh's own queues: a congested
        // link blocks this worker, and the drop-oldest queue in front of it
        // then drops and counts.
        let publisher = session
            .declare_publisher(spec.below(topic.leaf()))
            .encoding(topic.encoding())
            .congestion_control(CongestionControl::Block)
            .express(true)
            .wait()
            .map_err(|e| Error::Open(e.to_string()))?;
        publishers.push((topic, publisher));
    }
    let token = session
        .liveliness()
        .declare_token(spec.below("alive"))
        .wait()
        .map_err(|e| Error::Open(e.to_string()))?;
    Ok(Open {
        session,
        publishers,
        _token: token,
        connected: false,
    })
}

impl Link<Record> for ZenohLink {
    fn deliver(&mut self, out: &Record, _ctx: &Context) -> Delivery {
        self.ensure_open();
        if !self.waited && self.open.is_some() {
            self.wait_for_subscriber();
        }
        let Some(open) = self.open.as_ref() else {
            return Delivery::Lost;
        };
        let Some(publisher) = open.publisher(out.topic) else {
            return Delivery::Lost;
        };
        match publisher.put(out.payload.clone()).wait() {
            Ok(()) => Delivery::Sent,
            Err(_) => Delivery::Lost,
        }
    }

    fn idle(&mut self) {
        self.ensure_open();
        if self.checked_at.elapsed() >= CHECK_EVERY {
            self.check();
        }
    }

    fn is_up(&self) -> bool {
        self.state.up()
    }
}

impl Drop for ZenohLink {
    fn drop(&mut self) {
        if let Some(open) = self.open.take() {
            // The token goes with the session: subscribers of the liveliness
            // learn at once that this node is gone.
            let _ = open.session.close().wait();
        }
    }
}

/// Starts a `zenoh:` sink: its configuration is checked now (a bad endpoint
/// is an error), its session is opened on the sink's worker thread and
/// reopened there while it fails.
pub fn spawn(spec: &ZenohSpec, capacity: usize) -> Result<(Sink<Record>, Arc<LinkState>), Error> {
    spawn_with(spec, Topic::EVENTS, capacity)
}

/// Starts a sensor node's `--publish zenoh:` link: detection messages on
/// `KEYEXPR/detections`, the liveliness token `KEYEXPR/alive`.
pub fn spawn_sensor(
    spec: &ZenohSpec,
    capacity: usize,
) -> Result<(Sink<Record>, Arc<LinkState>), Error> {
    spawn_with(spec, Topic::SENSOR, capacity)
}

fn spawn_with(
    spec: &ZenohSpec,
    topics: &'static [Topic],
    capacity: usize,
) -> Result<(Sink<Record>, Arc<LinkState>), Error> {
    let config = session::zenoh_config(spec)?;
    let state = Arc::new(LinkState::default());
    let link = ZenohLink {
        spec: spec.clone(),
        topics,
        config,
        state: Arc::clone(&state),
        open: None,
        retry_at: Instant::now(),
        backoff: BACKOFF.0,
        checked_at: Instant::now(),
        waited: spec.wait.is_zero(),
    };
    let sink = Sink::spawn(&format!("zenoh:{}", spec.key), link, capacity)?;
    Ok((sink, state))
}
