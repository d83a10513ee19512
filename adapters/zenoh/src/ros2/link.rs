//! The link behind a `ros2:` sink: a Zenoh session that looks like one
//! rmw_zenoh node (`/NAMESPACE/omnisurf`) with three publishers, each
//! sample CDR-encoded and carrying rmw_zenoh's attachment. Touch events are
//! gathered until their frame ends and go out as one `TouchArray`: in the
//! sink's counters a touch event is "ignored" and its frame's message is
//! sent or lost.

use std::sync::Arc;
use std::time::{SystemTime, UNIX_EPOCH};

use omnisurf_core::event::TouchEvent;
use omnisurf_sinks::{Context, Delivery, Link, Output, Sink};
use zenoh::bytes::Encoding;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::{Session, Wait};

use super::keyexpr::{self, Node};
use super::messages::{self, Stamp};
use super::msgdef::{Registry, DIAGNOSTIC_ARRAY, GESTURE, TOUCH_ARRAY};
use super::Ros2Spec;
use crate::connection::{Connection, LinkState};
use crate::{session, Error};

/// One of the sink's topics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ros2Topic {
    /// `<ns>/touches`: `omnisurf_msgs/msg/TouchArray`, one per frame with touch events.
    Touches,
    /// `<ns>/gestures`: `omnisurf_msgs/msg/Gesture`, one per gesture event.
    Gestures,
    /// `<ns>/diagnostics`: `diagnostic_msgs/msg/DiagnosticArray`, one per heartbeat.
    Diagnostics,
}

impl Ros2Topic {
    /// Every topic, in publisher order (entity ids 1, 2, 3).
    pub const ALL: [Self; 3] = [Self::Touches, Self::Gestures, Self::Diagnostics];

    /// The topic's last name.
    pub fn leaf(self) -> &'static str {
        match self {
            Self::Touches => "touches",
            Self::Gestures => "gestures",
            Self::Diagnostics => "diagnostics",
        }
    }

    /// Its message type, `pkg/msg/Name`.
    pub fn ros_type(self) -> &'static str {
        match self {
            Self::Touches => TOUCH_ARRAY,
            Self::Gestures => GESTURE,
            Self::Diagnostics => DIAGNOSTIC_ARRAY,
        }
    }
}

/// What a topic is on the wire, for the program to print and for tests.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// Which topic.
    pub topic: Ros2Topic,
    /// Its fully qualified name (`/ns/touches`).
    pub name: String,
    /// Its type, `pkg/msg/Name`.
    pub ros_type: &'static str,
    /// Its RIHS01 type hash.
    pub type_hash: String,
    /// The key expression its samples are put on.
    pub key: String,
}

/// The topics of `spec` with their types, hashes and keys.
pub fn topics(spec: &Ros2Spec) -> Result<Vec<TopicInfo>, Error> {
    let registry = Registry::new()?;
    Ros2Topic::ALL
        .iter()
        .map(|&topic| {
            let name = spec.topic(topic.leaf());
            let type_hash = registry.type_hash(topic.ros_type())?;
            let key = keyexpr::topic_key(spec.domain, &name, topic.ros_type(), &type_hash);
            Ok(TopicInfo {
                topic,
                name,
                ros_type: topic.ros_type(),
                type_hash,
                key,
            })
        })
        .collect()
}

struct Pub {
    publisher: Publisher<'static>,
    gid: [u8; 16],
    seq: i64,
}

/// What a `ros2:` link declares on its session.
struct Declared {
    pubs: Vec<Pub>,
    _tokens: Vec<LivelinessToken>,
}

impl Declared {
    /// Whether every topic has a subscriber.
    fn matched(&self) -> bool {
        self.pubs.iter().all(|p| {
            p.publisher
                .matching_status()
                .wait()
                .is_ok_and(|m| m.matching())
        })
    }
}

/// The touch events of the frame being gathered.
#[derive(Default)]
struct Frame {
    frame: u32,
    t_us: u64,
    fingers: u16,
    touches: Vec<TouchEvent>,
}

struct Ros2Link {
    spec: Ros2Spec,
    topics: Vec<TopicInfo>,
    connection: Connection<Declared>,
    frame_id: String,
    /// Unix time in ns of the source's t = 0, fixed by the first output.
    epoch_ns: Option<u64>,
    pending: Frame,
}

fn unix_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

fn declare(session: &Session, spec: &Ros2Spec, topics: &[TopicInfo]) -> Result<Declared, Error> {
    let node = Node {
        domain: spec.domain,
        zid: session.zid().to_string(),
        namespace: spec.namespace.clone(),
    };
    let e = |error: zenoh::Error| Error::Open { key: None, error };
    let liveliness = session.liveliness();
    let mut tokens = vec![liveliness.declare_token(node.token()).wait().map_err(e)?];
    let mut pubs = Vec::with_capacity(topics.len());
    for (entity, t) in (1u32..).zip(topics) {
        // As in the `zenoh:` sink: Zenoh's own queues block, the sink's
        // drop-oldest queue in front of this worker drops and counts.
        let publisher = session
            .declare_publisher(t.key.clone())
            .encoding(Encoding::APPLICATION_CDR)
            .congestion_control(CongestionControl::Block)
            .express(true)
            .wait()
            .map_err(e)?;
        let token = node.publisher_token(entity, &t.name, t.ros_type, &t.type_hash);
        pubs.push(Pub {
            publisher,
            gid: keyexpr::gid(&token),
            seq: 0,
        });
        tokens.push(liveliness.declare_token(token).wait().map_err(e)?);
    }
    Ok(Declared {
        pubs,
        _tokens: tokens,
    })
}

impl Ros2Link {
    fn stamp(&mut self, t_us: u64) -> Stamp {
        let t_ns = t_us.saturating_mul(1000);
        let epoch = *self
            .epoch_ns
            .get_or_insert_with(|| unix_ns().saturating_sub(t_ns));
        Stamp::from_ns(epoch.saturating_add(t_ns))
    }

    fn publish(&mut self, topic: Ros2Topic, cdr: Vec<u8>) -> Delivery {
        let Some(declared) = self.connection.declared() else {
            return Delivery::Lost;
        };
        let Some(p) = Ros2Topic::ALL
            .iter()
            .position(|&t| t == topic)
            .and_then(|i| declared.pubs.get_mut(i))
        else {
            return Delivery::Lost;
        };
        // rmw_zenoh numbers a publisher's samples from 1.
        p.seq += 1;
        let now = i64::try_from(unix_ns()).unwrap_or(i64::MAX);
        let attachment = keyexpr::attachment(p.seq, now, &p.gid);
        match p.publisher.put(cdr).attachment(attachment.to_vec()).wait() {
            Ok(()) => Delivery::Sent,
            Err(_) => Delivery::Lost,
        }
    }

    /// Publishes the gathered frame, if it has touch events.
    fn end_frame(&mut self) -> Delivery {
        let frame = std::mem::take(&mut self.pending);
        if frame.touches.is_empty() {
            return Delivery::Ignored;
        }
        let stamp = self.stamp(frame.t_us);
        let cdr = messages::touch_array(
            stamp,
            &self.frame_id,
            frame.frame,
            frame.fingers,
            &frame.touches,
        );
        self.publish(Ros2Topic::Touches, cdr)
    }
}

impl Link<Output> for Ros2Link {
    fn deliver(&mut self, out: &Output, ctx: &Context) -> Delivery {
        let (spec, topics) = (&self.spec, &self.topics);
        // Once, before the first message: every topic may get a subscriber.
        self.connection
            .prepare(|session| declare(session, spec, topics), Declared::matched);
        match out {
            Output::Touch { event, fingers } => {
                // A frame whose end was not seen (dropped from the queue)
                // goes out when the next frame's events start.
                let mut sent = Delivery::Ignored;
                if !self.pending.touches.is_empty() && self.pending.frame != event.frame {
                    sent = self.end_frame();
                }
                self.pending.frame = event.frame;
                self.pending.t_us = event.t_us;
                self.pending.fingers = *fingers;
                self.pending.touches.push(*event);
                sent
            }
            Output::FrameEnd { .. } => self.end_frame(),
            Output::Gesture { t_us, gesture } => {
                let stamp = self.stamp(*t_us);
                let cdr = messages::gesture(stamp, &self.frame_id, gesture);
                self.publish(Ros2Topic::Gestures, cdr)
            }
            Output::Heartbeat { t_us, heartbeat } => {
                let stamp = self.stamp(*t_us);
                let cdr = messages::diagnostics(stamp, heartbeat, ctx.dropped);
                self.publish(Ros2Topic::Diagnostics, cdr)
            }
        }
    }

    fn idle(&mut self) {
        let (spec, topics) = (&self.spec, &self.topics);
        self.connection
            .idle(|session| declare(session, spec, topics));
    }

    fn is_up(&self) -> bool {
        self.connection.is_up()
    }
}

impl Drop for Ros2Link {
    fn drop(&mut self) {
        // A last frame whose end never came still goes out.
        self.end_frame();
        // The node leaves the ROS graph.
        self.connection.close();
    }
}

/// The `frame_id` of the touches and gestures: the surface frame below the
/// namespace (`lab/wall/surface`; `surface` in the root namespace).
pub fn frame_id(spec: &Ros2Spec) -> String {
    let ns = spec.namespace.trim_matches('/');
    if ns.is_empty() {
        "surface".to_owned()
    } else {
        format!("{ns}/surface")
    }
}

/// Starts a `ros2:` sink: its configuration and its topics' type hashes are
/// made now (errors here), its session is opened on the sink's worker thread
/// and reopened there while it fails.
pub fn spawn_ros2(spec: &Ros2Spec, capacity: usize) -> Result<(Sink, Arc<LinkState>), Error> {
    let config = session::config_for(spec.mode, &spec.connect, &spec.listen)?;
    let topics = topics(spec)?;
    let state = Arc::new(LinkState::default());
    let link = Ros2Link {
        frame_id: frame_id(spec),
        spec: spec.clone(),
        topics,
        connection: Connection::new(
            config,
            !spec.connect.is_empty(),
            spec.wait,
            Arc::clone(&state),
        ),
        epoch_ns: None,
        pending: Frame::default(),
    };
    let sink = Sink::spawn(&format!("ros2:{}", spec.namespace), link, capacity)?;
    Ok((sink, state))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn by_default_the_node_listens_on_loopback_only_and_does_not_scout() {
        let spec = Ros2Spec::parse("/wall").unwrap();
        let config = session::config_for(spec.mode, &spec.connect, &spec.listen).unwrap();
        let listen: Vec<String> =
            serde_json::from_str(&config.get_json("listen/endpoints").unwrap()).unwrap();
        assert_eq!(listen, ["tcp/127.0.0.1:0"]);
        assert_eq!(
            config.get_json("scouting/multicast/enabled").unwrap(),
            "false"
        );
    }

    #[test]
    fn topics_keys_and_frame_ids() {
        let spec = Ros2Spec::parse("/lab/wall,domain=3").unwrap();
        let t = topics(&spec).unwrap();
        let names: Vec<&str> = t.iter().map(|i| i.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "/lab/wall/touches",
                "/lab/wall/gestures",
                "/lab/wall/diagnostics"
            ]
        );
        assert_eq!(
            t[2].key,
            format!(
                "3/lab/wall/diagnostics/diagnostic_msgs::msg::dds_::DiagnosticArray_/{}",
                t[2].type_hash
            )
        );
        assert_eq!(frame_id(&spec), "lab/wall/surface");
        assert_eq!(frame_id(&Ros2Spec::parse("/").unwrap()), "surface");
    }
}
