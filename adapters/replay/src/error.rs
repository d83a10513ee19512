//! The one error type of this crate: which file, and what is wrong with it.
//!
//! Every failure names the file (or directory) it is about, because the
//! person reading the message has to go and fix that file; the kind says
//! which field or line is wrong, with the value that was found.

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};

use omnisurf_core::camera::IntrinsicsError;
use omnisurf_core::frame::FrameError;
use omnisurf_core::io::SourceError;

/// A problem with one file of a recording or dump.
///
/// Displays as `<path>: <what>`, e.g.
/// `rec/camera.toml: field `fx` is missing`.
#[derive(Debug)]
pub struct ReplayError {
    /// The file or directory the problem is in.
    pub path: PathBuf,
    /// What is wrong with it.
    pub kind: ReplayErrorKind,
}

/// What is wrong with a file.
#[derive(Debug)]
#[non_exhaustive]
pub enum ReplayErrorKind {
    /// The file or directory does not exist.
    NotFound,
    /// Reading or writing failed for another reason (permissions, disk full...).
    Io(io::Error),
    /// The file is not valid TOML.
    Toml {
        /// 1-based line of the syntax error, when known.
        line: Option<usize>,
        /// The parser's message.
        message: String,
    },
    /// A required TOML table (`[camera]`) is absent.
    MissingTable(&'static str),
    /// A required field is absent.
    MissingField(&'static str),
    /// A field has the wrong type or an out-of-range value.
    BadField {
        /// The field's name.
        field: String,
        /// What is wrong, with the value found (`must be positive, found -1`).
        reason: String,
    },
    /// A field that the format does not have (most likely a typo).
    UnknownField(String),
    /// The intrinsics were refused by `Intrinsics::new_checked`.
    Intrinsics(IntrinsicsError),
    /// One line of a CSV, JSONL or index file is wrong.
    Line {
        /// 1-based line number in the file.
        line: usize,
        /// The column at fault, when one is.
        field: Option<&'static str>,
        /// What is wrong, with the value found.
        reason: String,
    },
    /// `frames.csv` gives no time for this frame.
    MissingRow(usize),
    /// A recording directory has no `frames/` subdirectory.
    NoFramesDir,
    /// `frames/` holds no `.png` file, or `INDEX.txt` lists no `d-*.pgm` file.
    NoFrames,
    /// The file does not start with the PNG signature.
    NotPng,
    /// The PNG is not 16-bit grayscale.
    NotGray16 {
        /// Bits per sample found.
        bit_depth: u8,
        /// Colour type found (`RGB`, `grayscale`, ...).
        color: &'static str,
    },
    /// The image size differs from the camera's.
    WrongSize {
        /// (width, height) from `camera.toml` or the defaults.
        expected: (u32, u32),
        /// (width, height) found in the file.
        found: (u32, u32),
    },
    /// The image data is truncated or corrupt (what was found short).
    Corrupt(&'static str),
    /// The PNG decoder found the image data truncated or corrupt.
    Decode(png::DecodingError),
    /// A fakenect PGM header is not `P5 <w> <h> 65535`.
    BadHeader(String),
    /// A fakenect PGM holds the wrong number of pixel bytes.
    DataLength {
        /// Bytes that width x height x 2 needs.
        expected: u64,
        /// Bytes found after the header.
        found: u64,
    },
    /// A frame index past the end of the source.
    NoSuchFrame {
        /// The index asked for.
        index: usize,
        /// How many frames the source has.
        len: usize,
    },
    /// A buffer handed in for writing has the wrong number of pixels.
    PixelCount {
        /// width x height.
        expected: usize,
        /// `pixels.len()`.
        found: usize,
    },
    /// The recording directory already holds frames; refusing to mix them.
    AlreadyRecorded,
    /// The recording is full (six-digit frame names).
    TooManyFrames,
    /// The PNG encoder failed.
    Encode(png::EncodingError),
    /// The decoded frame was refused by `DepthFrame::new_checked`.
    Frame(FrameError),
}

impl ReplayError {
    /// An error about `path`.
    pub fn new(path: impl Into<PathBuf>, kind: ReplayErrorKind) -> Self {
        Self {
            path: path.into(),
            kind,
        }
    }

    /// An I/O error about `path`; "not found" gets its own kind so that the
    /// message is short and callers can tell an absent optional file.
    pub fn io(path: &Path, error: io::Error) -> Self {
        let kind = if error.kind() == io::ErrorKind::NotFound {
            ReplayErrorKind::NotFound
        } else {
            ReplayErrorKind::Io(error)
        };
        Self::new(path, kind)
    }

    /// The nearest error of core's small enum, for [`omnisurf_core::io::DepthSource`]:
    /// a size mismatch is `BadFrame(WrongSize)`, anything else wrong with a
    /// frame is `BadFrame(TooShort)`. The full text stays in this error.
    pub fn to_source_error(&self) -> SourceError {
        match self.kind {
            ReplayErrorKind::WrongSize { .. } | ReplayErrorKind::PixelCount { .. } => {
                SourceError::BadFrame(FrameError::WrongSize)
            }
            ReplayErrorKind::Frame(e) => SourceError::BadFrame(e),
            _ => SourceError::BadFrame(FrameError::TooShort),
        }
    }
}

impl fmt::Display for ReplayError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.kind)
    }
}

impl std::error::Error for ReplayError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            ReplayErrorKind::Io(e) => Some(e),
            ReplayErrorKind::Intrinsics(e) => Some(e),
            ReplayErrorKind::Frame(e) => Some(e),
            ReplayErrorKind::Decode(e) => Some(e),
            ReplayErrorKind::Encode(e) => Some(e),
            _ => None,
        }
    }
}

impl fmt::Display for ReplayErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotFound => f.write_str("not found"),
            Self::Io(e) => write!(f, "{e}"),
            Self::Toml {
                line: Some(line),
                message,
            } => {
                write!(f, "not valid TOML at line {line}: {message}")
            }
            Self::Toml {
                line: None,
                message,
            } => write!(f, "not valid TOML: {message}"),
            Self::MissingTable(table) => write!(f, "table `[{table}]` is missing"),
            Self::MissingField(field) => write!(f, "field `{field}` is missing"),
            Self::BadField { field, reason } => write!(f, "field `{field}` {reason}"),
            Self::UnknownField(field) => write!(f, "unknown field `{field}`"),
            Self::Intrinsics(e) => write!(f, "bad intrinsics: {e}"),
            Self::Line {
                line,
                field: Some(field),
                reason,
            } => {
                write!(f, "line {line}, field `{field}`: {reason}")
            }
            Self::Line {
                line,
                field: None,
                reason,
            } => write!(f, "line {line}: {reason}"),
            Self::MissingRow(index) => write!(f, "no row for frame {index}"),
            Self::NoFramesDir => f.write_str("no frames/ directory"),
            Self::NoFrames => f.write_str("holds no frames"),
            Self::NotPng => f.write_str("not a PNG file"),
            Self::NotGray16 { bit_depth, color } => {
                write!(f, "not 16-bit grayscale ({bit_depth}-bit {color})")
            }
            Self::WrongSize { expected, found } => write!(
                f,
                "expected {}x{}, found {}x{}",
                expected.0, expected.1, found.0, found.1
            ),
            Self::Corrupt(why) => write!(f, "truncated or corrupt: {why}"),
            Self::Decode(e) => write!(f, "truncated or corrupt: {e}"),
            Self::BadHeader(why) => write!(f, "not a fakenect depth PGM: {why}"),
            Self::DataLength { expected, found } => {
                write!(
                    f,
                    "expected {expected} bytes of pixels after the header, found {found}"
                )
            }
            Self::NoSuchFrame { index, len } => {
                write!(f, "no frame {index} (the source has {len})")
            }
            Self::PixelCount { expected, found } => {
                write!(
                    f,
                    "expected {expected} pixels (width x height), got {found}"
                )
            }
            Self::AlreadyRecorded => {
                f.write_str("frames/ already holds PNG files; record into an empty directory")
            }
            Self::TooManyFrames => f.write_str("a recording holds at most 1000000 frames"),
            Self::Encode(e) => write!(f, "cannot encode PNG: {e}"),
            Self::Frame(e) => write!(f, "bad frame: {e}"),
        }
    }
}
