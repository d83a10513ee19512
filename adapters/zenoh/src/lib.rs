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

//!
//! [`detections`] is the remote-sensor message (its codec needs no
//! network, so the fuzz target builds it without the `net` feature), and
//! [`remote`] a fusing node's subscriptions to its sensor nodes.

#[cfg(feature = "net")]
mod connection;
pub mod detections;
#[cfg(feature = "net")]
mod error;
#[cfg(feature = "net")]
mod link;
#[cfg(feature = "net")]
pub mod remote;
#[cfg(feature = "net")]
pub mod ros2;
#[cfg(feature = "net")]
mod session;
#[cfg(feature = "net")]
mod spec;

#[cfg(feature = "net")]
pub use connection::LinkState;
#[cfg(feature = "net")]
pub use error::Error;
#[cfg(feature = "net")]
pub use link::{spawn, spawn_sensor, Record, Topic};
#[cfg(feature = "net")]
pub use ros2::{spawn_ros2, Ros2Spec};
#[cfg(feature = "net")]
pub use session::{open, zenoh_config};
#[cfg(feature = "net")]
pub use spec::{Mode, ZenohSpec};
