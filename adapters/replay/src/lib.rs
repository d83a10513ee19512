//! Depth recordings on disk: the recording directory of `docs/formats.md`
//! (read with [`Recording`], written with [`RecordingWriter`]), libfreenect
//! "fakenect" dumps ([`Fakenect`]), the simulator's ground truth
//! ([`read_truth`]) and calibration targets ([`read_targets`]).
//!
//! [`ReplaySource`] turns either kind of recording into an
//! [`omnisurf_core::io::DepthSource`]; both are [`omnisurf_frames::Frames`]
//! too, read by index.
//!
//! Every error is a [`ReplayError`] that names the file and says what is
//! wrong with it (`rec/camera.toml: field `fx` is missing`), because the
//! reader of the message has a file to fix. Nothing here panics on bad
//! input.
//!
//! ```no_run
//! use omnisurf_core::io::{DepthSource, SourceError};
//! use omnisurf_replay::{Recording, ReplaySource};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let recording = Recording::open(std::path::Path::new("rec"))?;
//! let mut source = ReplaySource::new(recording, false);
//! loop {
//!     match source.next_frame() {
//!         Ok((frame, info)) => println!("frame {} at {} us: {}x{}", info.index, info.t_us, frame.width(), frame.height()),
//!         Err(SourceError::End) => break,
//!         Err(e) => return Err(e.into()),
//!     }
//! }
//! if let Some(e) = source.last_error() {
//!     eprintln!("skipped {} bad frames, the last: {e}", source.skipped());
//! }
//! # Ok(())
//! # }
//! ```

mod camera;
mod csv;
mod error;
mod fakenect;
mod frames;
mod png16;
mod recording;
mod source;
mod targets;
mod truth;
mod writer;

pub use camera::{read_camera, validate_camera, write_camera};
pub use error::{ReplayError, ReplayErrorKind};
pub use fakenect::{disparity_to_mm, kinect_v1_camera, Fakenect, KINECT_NO_READING};
pub use png16::write_png16;
pub use recording::{default_t_us, Recording};
pub use source::{Reader, ReplaySource};
pub use targets::{read_targets, write_targets, Target};
pub use truth::{read_truth, TruthContact, TruthFrame};
pub use writer::RecordingWriter;
