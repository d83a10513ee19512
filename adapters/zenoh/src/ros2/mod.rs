//! ROS 2 over rmw_zenoh: a `ros2:/NAMESPACE` sink whose Zenoh session
//! looks to ROS 2 nodes running rmw_zenoh like one more node,
//! `/NAMESPACE/omnisurf`, publishing `omnisurf_msgs/msg/TouchArray` on
//! `touches`, `omnisurf_msgs/msg/Gesture` on `gestures` and
//! `diagnostic_msgs/msg/DiagnosticArray` on `diagnostics` (docs/ros2.md).
//!
//! No ROS 2 installation is needed to build or run it: the CDR encoding,
//! the RIHS01 type hashes, the key expressions, attachments and liveliness
//! tokens are made here.

pub mod cdr;
pub mod keyexpr;
mod link;
pub mod messages;
pub mod msgdef;
mod spec;

pub use link::{frame_id, spawn_ros2, topics, Ros2Topic, TopicInfo};
pub use spec::{Ros2Spec, MAX_DOMAIN};
