//! Running omnisurf: sources and sinks opened from their specs, each
//! sensor's detector, fusion and tracking (`sensors`), the run loop that
//! turns frames into events, gestures and heartbeats (`run`), JSON lines,
//! gesture maps, board profiles, recording, and the simulator's scenarios
//! as sources.
pub mod board;
pub mod gestures;
pub mod jsonl;
pub mod live;
pub mod outputs;
pub mod progress;
pub mod record;
#[cfg(feature = "zenoh")]
pub mod remote;
pub mod run;
pub mod scenarios;
pub mod sensors;
pub mod spec;
#[cfg(feature = "zenoh")]
pub mod zenoh_out;
