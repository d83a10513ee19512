//! A fusing node's side of remote sensors: for each `--source zenoh:KEY`,
//! a subscriber of `KEY/detections` and of the liveliness token
//! `KEY/alive`, both feeding one channel the run loop reads. Sources with
//! the same endpoints share one session (so two sources can name one
//! `listen=` port). [`Listener`]: everything below a key, for the
//! subscriber process of `omnisurf bench`.

use std::sync::mpsc::Sender;

use zenoh::pubsub::Subscriber;
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

use crate::{session, Error, ZenohSpec};

/// What arrives for a remote source.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Remote {
    /// A detection message's bytes (not yet decoded).
    Message(Vec<u8>),
    /// Its sensor node's liveliness token went (the node died or left).
    Gone,
}

/// The open subscriptions; dropping it closes them.
pub struct Subscriptions {
    sessions: Vec<(ZenohSpec, Session)>,
    _subscribers: Vec<Subscriber<()>>,
}

impl Subscriptions {
    /// Subscribes to every source in `specs`; what arrives for source `k`
    /// is sent as `(k, Remote)` to `tx`.
    pub fn open(specs: &[ZenohSpec], tx: &Sender<(usize, Remote)>) -> Result<Self, Error> {
        let mut me = Self {
            sessions: Vec::new(),
            _subscribers: Vec::new(),
        };
        for (k, spec) in specs.iter().enumerate() {
            let session = me.session_for(spec)?;
            let key = spec.below("detections");
            let to = tx.clone();
            let subscriber = session
                .declare_subscriber(key.as_str())
                .callback(move |sample| {
                    let _ = to.send((k, Remote::Message(sample.payload().to_bytes().into_owned())));
                })
                .wait()
                .map_err(|error| Error::Open {
                    key: Some(key.to_string()),
                    error,
                })?;
            let alive = spec.below("alive");
            let to = tx.clone();
            let liveliness = session
                .liveliness()
                .declare_subscriber(alive.as_str())
                .callback(move |sample| {
                    if sample.kind() == SampleKind::Delete {
                        let _ = to.send((k, Remote::Gone));
                    }
                })
                .wait()
                .map_err(|error| Error::Open {
                    key: Some(alive.to_string()),
                    error,
                })?;
            me._subscribers.push(subscriber);
            me._subscribers.push(liveliness);
        }
        Ok(me)
    }

    fn session_for(&mut self, spec: &ZenohSpec) -> Result<Session, Error> {
        let same = |s: &ZenohSpec| {
            s.mode == spec.mode && s.connect == spec.connect && s.listen == spec.listen
        };
        if let Some((_, session)) = self.sessions.iter().find(|(s, _)| same(s)) {
            return Ok(session.clone());
        }
        let session = session::open(session::zenoh_config(spec)?)?;
        self.sessions.push((spec.clone(), session.clone()));
        Ok(session)
    }
}

impl Drop for Subscriptions {
    fn drop(&mut self) {
        for (_, session) in self.sessions.drain(..) {
            let _ = session.close().wait();
        }
    }
}

/// A subscriber of everything published below a key (`KEY/**`), on a
/// session of its own; dropping it closes the session.
pub struct Listener {
    session: Session,
    _subscriber: Subscriber<()>,
}

impl Listener {
    /// Subscribes to `KEY/**` of `spec`; each sample's key and payload go
    /// to `on_sample`, on Zenoh's thread, as it arrives.
    pub fn open(
        spec: &ZenohSpec,
        on_sample: impl Fn(&str, Vec<u8>) + Send + Sync + 'static,
    ) -> Result<Self, Error> {
        let session = session::open(session::zenoh_config(spec)?)?;
        let key = spec.below("**");
        let subscriber = session
            .declare_subscriber(key.as_str())
            .callback(move |sample| {
                on_sample(
                    sample.key_expr().as_str(),
                    sample.payload().to_bytes().into_owned(),
                );
            })
            .wait()
            .map_err(|error| Error::Open {
                key: Some(key.to_string()),
                error,
            })?;
        Ok(Self {
            session,
            _subscriber: subscriber,
        })
    }
}

impl Drop for Listener {
    fn drop(&mut self) {
        let _ = self.session.close().wait();
    }
}
