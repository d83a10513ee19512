//! `truth.jsonl`: the ground truth the simulator writes beside its frames,
//! one JSON object per frame:
//! `{"frame":N,"contacts":[{"u":..,"v":..,"height_mm":..,"touching":bool,"finger":K}]}`.

use std::fs;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{ReplayError, ReplayErrorKind};

/// One fingertip in one frame, as the simulator placed it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthContact {
    /// Display x coordinate of the fingertip.
    pub u: f32,
    /// Display y coordinate of the fingertip.
    pub v: f32,
    /// Height of the fingertip above the surface, mm.
    pub height_mm: f32,
    /// Whether the fingertip counts as touching.
    pub touching: bool,
    /// A ground-truth id of the finger, stable over a recording.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finger: Option<u32>,
}

/// The ground truth of one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthFrame {
    /// 0-based frame index in the recording.
    pub frame: u32,
    /// Every fingertip in view, touching or not.
    pub contacts: Vec<TruthContact>,
}

impl TruthFrame {
    /// Refuses non-finite numbers, which JSON cannot hold (serde_json would
    /// write `null` and the line would not read back).
    pub(crate) fn check(&self) -> Result<(), ReplayErrorKind> {
        for (i, c) in self.contacts.iter().enumerate() {
            for (name, x) in [("u", c.u), ("v", c.v), ("height_mm", c.height_mm)] {
                if !x.is_finite() {
                    return Err(ReplayErrorKind::BadField {
                        field: format!("contacts[{i}].{name}"),
                        reason: format!("of frame {} must be finite, found {x}", self.frame),
                    });
                }
            }
        }
        Ok(())
    }
}

/// Reads a `truth.jsonl`; blank lines are ignored, any other line that is
/// not a [`TruthFrame`] is an error naming the file and line.
pub fn read_truth(path: &Path) -> Result<Vec<TruthFrame>, ReplayError> {
    let text = fs::read_to_string(path).map_err(|e| ReplayError::io(path, e))?;
    parse(&text).map_err(|kind| ReplayError::new(path, kind))
}

fn parse(text: &str) -> Result<Vec<TruthFrame>, ReplayErrorKind> {
    let mut frames = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let frame = serde_json::from_str(line).map_err(|e| ReplayErrorKind::Line {
            line: i + 1,
            field: None,
            reason: json_reason(&e),
        })?;
        frames.push(frame);
    }
    Ok(frames)
}

/// serde_json's message without its "at line 1 column N" (the line is
/// always 1 within a JSONL line, so only the column is worth keeping).
fn json_reason(e: &serde_json::Error) -> String {
    let full = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    match full.strip_suffix(&suffix) {
        Some(message) => format!("{message} (column {})", e.column()),
        None => full,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn finger_is_optional_on_read() {
        let frames = parse(
            "{\"frame\":3,\"contacts\":[{\"u\":1.5,\"v\":2,\"height_mm\":0.5,\"touching\":true}]}\n\n",
        )
        .unwrap();
        assert_eq!(frames.len(), 1);
        assert_eq!(frames[0].frame, 3);
        assert_eq!(frames[0].contacts[0].finger, None);
        assert_eq!(frames[0].contacts[0].v, 2.0);
    }

    #[test]
    fn finger_absent_is_not_written() {
        let c = TruthContact {
            u: 1.0,
            v: 2.0,
            height_mm: 3.0,
            touching: false,
            finger: None,
        };
        assert!(!serde_json::to_string(&c).unwrap().contains("finger"));
    }

    #[test]
    fn bad_line_names_line_and_what() {
        let e = parse("{\"frame\":0,\"contacts\":[]}\n{\"frame\":1}\n")
            .err()
            .unwrap();
        assert_eq!(
            e.to_string(),
            "line 2: missing field `contacts` (column 11)"
        );
    }

    #[test]
    fn non_finite_values_are_refused_for_writing() {
        let c = TruthContact {
            u: f32::NAN,
            v: 2.0,
            height_mm: 3.0,
            touching: false,
            finger: None,
        };
        let f = TruthFrame {
            frame: 4,
            contacts: vec![c],
        };
        let e = f.check().err().unwrap();
        assert_eq!(
            e.to_string(),
            "field `contacts[0].u` of frame 4 must be finite, found NaN"
        );
    }
}
