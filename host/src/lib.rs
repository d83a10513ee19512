//! The omnisurf program's library: calibration, running, evaluation, pictures.
pub mod bench;
pub mod board;
pub mod bspline_fit;
pub mod calib_file;
pub mod calibrate;
pub mod cli;
pub mod demo;
pub mod eval;
pub mod eval_gestures;
pub mod fit;
pub mod frames;
pub mod gestures;
pub mod jsonl;
pub mod picture;
pub mod run;
pub mod scenarios;
