//! The evaluations, benchmarks and demo: simulated sessions with ground
//! truth run through calibration and the run loop, scored, and drawn.
pub mod bench;
pub mod bench_serial;
pub mod bench_surface;
#[cfg(feature = "zenoh")]
pub mod bench_zenoh;
pub mod demo;
mod error;
pub mod eval;
pub mod eval_fusion;
pub mod eval_gestures;
pub mod eval_robustness;
pub mod eval_surface;

pub use error::EvalError;
