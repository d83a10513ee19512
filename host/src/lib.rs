//! The omnisurf program's library: calibration, running, evaluation.
pub mod fit;
