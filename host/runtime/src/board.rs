//! Board profiles: one TOML file per small computer beside the sensor
//! (`boards/<name>/board.toml`), holding what `omnisurf run` would otherwise
//! take on its command line, so a deployment is a copy of a file.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::spec::{self, SinkSpec, SourceSpec, SpecError};

/// A board profile.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Board {
    /// What it is.
    pub board: BoardSection,
    /// Where frames come from, as `--source` takes it.
    pub source: String,
    /// The calibration file; relative paths are relative to the profile.
    pub calib: PathBuf,
    /// Where events go, as `--sink` takes them.
    pub sinks: Vec<String>,
    /// Display size `WxH`.
    #[serde(default = "default_display")]
    pub display: String,
    /// Core capacities this board is sized for (documentation of the
    /// build; the host program uses the core's defaults).
    #[serde(default)]
    pub capacities: Option<Capacities>,
}

/// `[board]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoardSection {
    /// Short name.
    pub name: String,
    /// Hardware, camera and link, in words.
    pub description: String,
    /// Rust target triple of the board.
    pub target: String,
}

/// `[capacities]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct Capacities {
    pub points: usize,
    pub blobs: usize,
    pub tracks: usize,
}

fn default_display() -> String {
    "1024x768".into()
}

/// A board profile that cannot be used; displays as `<path>: <why>`.
#[derive(Debug)]
#[non_exhaustive]
pub enum BoardError {
    /// The file cannot be read.
    Read {
        /// The profile.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// The file is not a profile (TOML syntax, a field missing or unknown);
    /// the parser's message on one line.
    Parse {
        /// The profile.
        path: PathBuf,
        /// Why.
        error: toml::de::Error,
    },
    /// A field does not parse; displays as ``<path>: field `<field>`: <why>``.
    Field {
        /// The profile.
        path: PathBuf,
        /// The field: `source`, `sinks` or `display`.
        field: &'static str,
        /// Why.
        error: SpecError,
    },
}

impl std::fmt::Display for BoardError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Read { path, error } => write!(f, "{}: {error}", path.display()),
            Self::Parse { path, error } => write!(
                f,
                "{}: {}",
                path.display(),
                error.to_string().trim_end().replace('\n', " ")
            ),
            Self::Field { path, field, error } => {
                write!(f, "{}: field `{field}`: {error}", path.display())
            }
        }
    }
}

impl std::error::Error for BoardError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Read { error, .. } => Some(error),
            Self::Parse { error, .. } => Some(error),
            Self::Field { error, .. } => Some(error),
        }
    }
}

/// A profile, checked: every source and sink parses.
#[derive(Debug, Clone, PartialEq)]
pub struct Checked {
    /// The profile as written.
    pub board: Board,
    /// Its source.
    pub source: SourceSpec,
    /// Its calibration, resolved against the profile's directory.
    pub calib: PathBuf,
    /// Its sinks.
    pub sinks: Vec<SinkSpec>,
    /// Its display size.
    pub display: (u32, u32),
}

impl Board {
    /// Reads and checks a profile; the error names the file and the field.
    pub fn load(path: &Path) -> Result<Checked, BoardError> {
        let text = std::fs::read_to_string(path).map_err(|error| BoardError::Read {
            path: path.into(),
            error,
        })?;
        let board: Board = toml::from_str(&text).map_err(|error| BoardError::Parse {
            path: path.into(),
            error,
        })?;
        let field = |field: &'static str| {
            move |error: SpecError| BoardError::Field {
                path: path.into(),
                field,
                error,
            }
        };
        let source = board.source.parse().map_err(field("source"))?;
        let sinks = board
            .sinks
            .iter()
            .map(|s| s.parse().map_err(field("sinks")))
            .collect::<Result<_, _>>()?;
        let display = spec::size(&board.display).map_err(field("display"))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let calib = if board.calib.is_absolute() {
            board.calib.clone()
        } else {
            dir.join(&board.calib)
        };
        Ok(Checked {
            board,
            source,
            calib,
            sinks,
            display,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every profile shipped under boards/ loads.
    #[test]
    fn shipped_profiles_load() {
        let boards = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../boards");
        let mut found = 0;
        for entry in std::fs::read_dir(&boards).unwrap() {
            let profile = entry.unwrap().path().join("board.toml");
            if profile.exists() {
                let checked = Board::load(&profile).unwrap_or_else(|e| panic!("{e}"));
                assert!(!checked.sinks.is_empty(), "{}", profile.display());
                found += 1;
            }
        }
        assert!(found >= 3, "{found} profiles");
    }

    #[test]
    fn a_bad_profile_names_the_field() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("board.toml");
        let good = "source = \"replay:rec\"\ncalib = \"calib.toml\"\nsinks = [\"jsonl:-\"]\n[board]\nname = \"x\"\ndescription = \"y\"\ntarget = \"aarch64-unknown-linux-gnu\"\n";
        std::fs::write(&path, good).unwrap();
        assert_eq!(
            Board::load(&path).unwrap().calib,
            dir.path().join("calib.toml")
        );
        std::fs::write(&path, good.replace("jsonl:-", "mqtt:x")).unwrap();
        let e = Board::load(&path).unwrap_err().to_string();
        assert!(
            e.contains("field `sinks`") && e.contains("unknown sink"),
            "{e}"
        );
        std::fs::write(&path, good.replace("name = \"x\"\n", "")).unwrap();
        assert!(Board::load(&path)
            .unwrap_err()
            .to_string()
            .contains("missing field `name`"));
    }
}
