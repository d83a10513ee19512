//! The `zenoh:` sinks of a run (feature `zenoh`). Each record is the JSON
//! object the JSONL stream has for it, made by the same encoders
//! (`jsonl.rs`, `gestures.rs`), numbered with a counter of the Zenoh stream
//! (it holds a status at every heartbeat, which the JSONL stream does not),
//! and queued in front of each Zenoh link like any sink's output.

use std::sync::Arc;
use std::time::Duration;

use omnisurf_core::event::TouchEvent;
use omnisurf_sinks::{Sink, SinkStats};
use omnisurf_zenoh::{LinkState, Record, Topic, ZenohSpec};

use crate::jsonl::{status_json, touch_json, LinkStatus, Status};

/// A `zenoh:` sink that cannot be started.
#[derive(Debug)]
#[non_exhaustive]
pub enum ZenohSinkError {
    /// Its settings do not parse.
    Spec(omnisurf_zenoh::Error),
    /// Its link could not start; displays as `zenoh:<text>: <why>`.
    Start {
        /// What follows `zenoh:`.
        text: String,
        /// Why.
        error: omnisurf_zenoh::Error,
    },
}

impl std::fmt::Display for ZenohSinkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Spec(e) => write!(f, "{e}"),
            Self::Start { text, error } => write!(f, "zenoh:{text}: {error}"),
        }
    }
}

impl std::error::Error for ZenohSinkError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Spec(e) | Self::Start { error: e, .. } => Some(e),
        }
    }
}

/// Every `zenoh:` sink of a run and the sequence counter they share.
#[derive(Default)]
pub struct ZenohOutputs {
    sinks: Vec<(Sink<Record>, Arc<LinkState>)>,
    seq: u64,
    /// A fusing node's remote detection messages dropped so far (status
    /// `"remote_dropped"`).
    pub remote_dropped: u64,
}

impl ZenohOutputs {
    /// Starts the sink `zenoh:{text}`.
    pub fn add(&mut self, text: &str) -> Result<(), ZenohSinkError> {
        let spec = ZenohSpec::parse(text).map_err(ZenohSinkError::Spec)?;
        let sink =
            omnisurf_zenoh::spawn(&spec, omnisurf_sinks::DEFAULT_CAPACITY).map_err(|error| {
                ZenohSinkError::Start {
                    text: text.into(),
                    error,
                }
            })?;
        self.sinks.push(sink);
        Ok(())
    }

    /// Whether every link is up (open and, given `connect=`, connected).
    pub fn up(&self) -> bool {
        self.sinks.iter().all(|(_, state)| state.up())
    }

    /// Queues a touch event.
    pub fn touch(&mut self, e: &TouchEvent, fingers: u16) {
        let json = touch_json(self.seq, e, fingers);
        self.push(Topic::Touches, json);
    }

    /// Queues a gesture or command object, made by `make` from its number.
    pub fn gesture(&mut self, make: impl FnOnce(u64) -> String) {
        let json = make(self.seq);
        self.push(Topic::Gestures, json);
    }

    /// Queues a status (at the heartbeat rate), each link's with its own
    /// state: `"link_up"`, `"link_failures"` (sessions that failed to open
    /// and connections lost) and `"sink_dropped"` (records its queue or link
    /// lost), and `"remote_dropped"` (a fusing node's detection messages
    /// dropped: malformed, another version, unknown sensor or stale).
    pub fn status(&mut self, s: &Status) {
        if self.sinks.is_empty() {
            return;
        }
        for (sink, state) in &self.sinks {
            let link = LinkStatus {
                link_up: state.up(),
                link_failures: state.failures(),
                sink_dropped: sink.stats().dropped(),
                remote_dropped: self.remote_dropped,
            };
            let json = status_json(self.seq, s, Some(link));
            sink.push(Record {
                topic: Topic::Status,
                payload: json.into_bytes(),
            });
        }
        self.seq += 1;
    }

    fn push(&mut self, topic: Topic, json: String) {
        if let Some(((last, _), rest)) = self.sinks.split_last() {
            for (sink, _) in rest {
                sink.push(Record {
                    topic,
                    payload: json.clone().into_bytes(),
                });
            }
            last.push(Record {
                topic,
                payload: json.into_bytes(),
            });
            self.seq += 1;
        }
    }

    /// Flushes each sink for at most `timeout` and stops it.
    pub fn close(&mut self, timeout: Duration) -> Vec<(String, SinkStats)> {
        self.sinks
            .drain(..)
            .map(|(sink, _)| (sink.name().to_owned(), sink.close(timeout)))
            .collect()
    }
}
