//! omnisurf-sim: synthetic depth scenes with ground truth for omnisurf.
//!
//! An analytic, deterministic renderer of *lateral* scenes (TR-459): a depth
//! camera looks along a flat surface (z = 0 of the world frame) on which
//! fingers touch, hover and drag. Hands are round cones (fingers, forearm)
//! and an ellipsoid (palm), intersected exactly; the surface and the
//! background are closed-form planes. A Kinect v1 / Xtion sensor model
//! ([`Noise`]) adds depth-dependent noise, disparity quantisation, dropout,
//! grazing-angle losses (the surface itself is mostly missing, as the paper
//! reports), projector shadows and mixed pixels at edges.
//!
//! [`Rig::wall`] and [`Rig::bench`] are the setups of the paper's
//! experiments; [`scenario`] builds the recordings (calibration, the
//! 160-target grid, sensitivity heights, touch episodes, hovering,
//! multi-finger, the Fig. 4 case, a demo) with per-frame ground truth.
//! Frames are rendered lazily ([`Scenario::render_frame`]) or all at once
//! ([`Scenario::record`]).
//!
//! Everything is deterministic from the seed: the same seed gives the same
//! frames, bit for bit, on any number of threads.
//!
//! ```
//! use omnisurf_sim::{calibration, Rig};
//!
//! let rig = Rig::bench();
//! let scen = calibration(&rig, 7);
//! let mut depth = vec![0u16; scen.frame_len()];
//! let hold = scen.targets[0];
//! scen.render_frame(hold.frame_start, &mut depth);
//! let truth = scen.truth(hold.frame_start);
//! assert!(truth.contacts[0].touching);
//! // The lead's zone: τh rows above the horizon L.
//! let [(c0, r0), (c1, r1)] = rig.horizon_line();
//! let tau_h = rig.zone_rows();
//! # let _ = (c0, r0, c1, r1, tau_h);
//! ```
//!
//! World frame = surface frame: the surface is z = 0, +z away from it towards
//! the camera side, mm. Depth is z in the camera frame (x right, y down, z
//! forward), in depth units of 1 mm, 0 = no reading. A finger touches when
//! its lowest point is at most [`TOUCH_HEIGHT_MM`] (0.5 mm) above the surface.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

// Layers: each module uses only modules on the lines above it (tests aside),
// so the modules form no cycle; `grep -n "crate::" src/*.rs` shows the arrows.
//   math
//   geom               solids: round cones, ellipsoids
//   hand
//   relief             the surface: its extent and its height field
//   room
//   rig
//   render, visibility
//   sensor, array
//   scenario
//   surface, gestures, write
//   random

pub mod array;
pub use array::SensorArray;
mod geom;
pub mod gestures;
pub mod hand;
mod math;
pub mod random;
pub mod relief;
pub mod render;
pub mod rig;
pub mod room;
pub mod scenario;
pub mod sensor;
pub mod surface;
#[cfg(test)]
mod tests;
pub mod visibility;
#[cfg(feature = "replay")]
pub mod write;

pub use hand::{FingerPose, Hand, HandShape, Scene, TOUCH_HEIGHT_MM};
pub use relief::{Relief, SurfaceExtent};
pub use render::{render, render_depth, Disparity, EdgeMix, Grazing, Noise, Scratch};
pub use rig::{xtion_intrinsics, CameraPose, Display, Rig, XTION_FOCAL_PX};
pub use scenario::{
    calibration, crossings, demo, episodes, fig4, frame_time_us, grid, grid_on, hover, multi2,
    multi3, sensitivity, sensitivity_on, ContactTruth, FrameTruth, Scenario, SimRecording,
    TargetSpan, FPS, SENSITIVITY_HEIGHTS_MM,
};
pub use surface::{surface_calibration, surface_rig, surface_session, SurfaceKind, View};
#[cfg(feature = "replay")]
pub use write::{write_recording, write_scenario, write_scenario_with_progress};
