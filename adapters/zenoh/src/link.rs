//! The link behind a `zenoh:` sink (and a sensor node's `--publish`): one
//! publisher per topic and a liveliness token on a session that is
//! reopened with backoff while it cannot be opened (`connection.rs`). Records arrive already encoded
//! (the program's JSONL objects, or detection messages).

use std::sync::Arc;

use omnisurf_sinks::{Context, Delivery, Item, Link, Sink};
use zenoh::bytes::Encoding;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::{Session, Wait};

use crate::connection::{Connection, LinkState};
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

/// What a `zenoh:` link declares on its session.
struct Declared {
    publishers: Vec<(Topic, Publisher<'static>)>,
    _token: LivelinessToken,
}

impl Declared {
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
    connection: Connection<Declared>,
}

fn declare(session: &Session, spec: &ZenohSpec, topics: &[Topic]) -> Result<Declared, Error> {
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
            .map_err(|error| Error::Open { key: None, error })?;
        publishers.push((topic, publisher));
    }
    let token = session
        .liveliness()
        .declare_token(spec.below("alive"))
        .wait()
        .map_err(|error| Error::Open { key: None, error })?;
    Ok(Declared {
        publishers,
        _token: token,
    })
}

impl Link<Record> for ZenohLink {
    fn deliver(&mut self, out: &Record, _ctx: &Context) -> Delivery {
        let (spec, topics) = (&self.spec, self.topics);
        // Once, before the first record: a subscriber of the first topic
        // (touches, or detections) may match.
        self.connection.prepare(
            |session| declare(session, spec, topics),
            |d| {
                topics
                    .first()
                    .and_then(|&t| d.publisher(t))
                    .is_some_and(|p| p.matching_status().wait().is_ok_and(|m| m.matching()))
            },
        );
        let Some(publisher) = self
            .connection
            .declared()
            .and_then(|d| d.publisher(out.topic))
        else {
            return Delivery::Lost;
        };
        match publisher.put(out.payload.clone()).wait() {
            Ok(()) => Delivery::Sent,
            Err(_) => Delivery::Lost,
        }
    }

    fn idle(&mut self) {
        let (spec, topics) = (&self.spec, self.topics);
        self.connection
            .idle(|session| declare(session, spec, topics));
    }

    fn is_up(&self) -> bool {
        self.connection.is_up()
    }
}

impl Drop for ZenohLink {
    fn drop(&mut self) {
        self.connection.close();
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
        connection: Connection::new(
            config,
            !spec.connect.is_empty(),
            spec.wait,
            Arc::clone(&state),
        ),
    };
    let sink = Sink::spawn(&format!("zenoh:{}", spec.key), link, capacity)?;
    Ok((sink, state))
}
