//! omnisurf-core: touch detection on depth images, in fixed memory.
//!
//! The per-frame path is a chain of plain functions over borrowed data
//! (see `docs/architecture.md`): [`frame`] → `zone` → `ccl` → `blob` →
//! [`tracker`] → [`event`]. `pipeline::Pipeline` ties them together with
//! const-generic capacities whose defaults live in [`config`].
//!
//! The crate is `no_std`, never allocates and never panics: every input is
//! validated once at the edge (`new_checked`), capacities that are reached are
//! counted in [`stats::FrameStats`] and the frame goes on.
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]
#![deny(clippy::indexing_slicing)] // no index that could panic: get() and checked lengths

#[macro_use]
mod log; // trace!/debug!/warn! (defmt, log or nothing); first, for textual scope
mod assign;
pub mod blob;
pub mod bspline;
pub mod calib;
pub mod camera;
pub mod ccl;
mod check;
pub mod config;
pub mod event;
pub mod frame;
pub mod fusion;
pub mod geometry;
pub mod gesture;
pub mod io;
pub mod kalman;
pub mod pipeline;
pub mod stats;
pub mod surface;
pub mod surface_pipeline;
pub mod tracker;
pub mod tuning;
pub mod wire;
pub mod zone;

pub use nalgebra;
