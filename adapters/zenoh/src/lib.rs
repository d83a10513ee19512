//! Zenoh for omnisurf: a sink that publishes the JSONL stream's objects
//! (touches, gestures and commands, status) under a key expression, behind
//! the same drop-oldest queue as every other link.
//!
//! The JSON is made by the program (its one JSONL encoder); this crate only
//! carries it: the session's configuration (loopback only, no multicast
//! scouting, unless told otherwise), the publishers, the liveliness token,
//! and reconnection with backoff when the peer or router is not there.
//!
//! [`ros2`] is the same for ROS 2: a sink that publishes CDR messages the
//! way rmw_zenoh does, so ROS 2 nodes see omnisurf as a node of their graph.

mod error;
mod link;
pub mod ros2;
mod session;
mod spec;

pub use error::Error;
pub use link::{spawn, LinkState, Record, Topic};
pub use ros2::{spawn_ros2, Ros2Spec};
pub use session::{open, zenoh_config};
pub use spec::{Mode, ZenohSpec};
