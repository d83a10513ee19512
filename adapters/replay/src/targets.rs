//! Targets files: which display point a fingertip touches in which frames,
//! the input from which calibration fits the homography to display
//! coordinates.
//!
//! ```text
//! frame_start,frame_end,u,v
//! 30,59,100.0,80.0
//! ```
//! `frame_end` is inclusive; the header line is optional.

use std::fs;
use std::path::Path;

use crate::csv;
use crate::error::{ReplayError, ReplayErrorKind};

/// In frames `frame_start..=frame_end` one fingertip touches the point whose
/// display coordinates are (`u`, `v`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// First frame of the touch.
    pub frame_start: u32,
    /// Last frame of the touch (inclusive).
    pub frame_end: u32,
    /// Display x coordinate.
    pub u: f32,
    /// Display y coordinate.
    pub v: f32,
}

const HEADER: &str = "frame_start,frame_end,u,v";

/// Reads a targets CSV. Each row needs `frame_end >= frame_start` and finite
/// `u`, `v`; an error names the file, the line and the field.
pub fn read_targets(path: &Path) -> Result<Vec<Target>, ReplayError> {
    let text = fs::read_to_string(path).map_err(|e| ReplayError::io(path, e))?;
    parse(&text).map_err(|kind| ReplayError::new(path, kind))
}

/// Writes a targets CSV (with a header line) that [`read_targets`] reads
/// back exactly. Refuses targets that `read_targets` would refuse.
pub fn write_targets(path: &Path, targets: &[Target]) -> Result<(), ReplayError> {
    let mut out = format!("{HEADER}\n");
    for (i, t) in targets.iter().enumerate() {
        check(i + 1, t).map_err(|kind| ReplayError::new(path, kind))?;
        // `{}` of an f32 is its shortest form that parses back to the same value.
        out.push_str(&format!(
            "{},{},{},{}\n",
            t.frame_start, t.frame_end, t.u, t.v
        ));
    }
    fs::write(path, out).map_err(|e| ReplayError::io(path, e))
}

fn parse(text: &str) -> Result<Vec<Target>, ReplayErrorKind> {
    let mut targets = Vec::new();
    for (line, row) in csv::data_lines(text) {
        let [start, end, u, v] = csv::fields::<4>(line, row, HEADER)?;
        let target = Target {
            frame_start: csv::integer(line, "frame_start", start)?,
            frame_end: csv::integer(line, "frame_end", end)?,
            u: csv::finite(line, "u", u)?,
            v: csv::finite(line, "v", v)?,
        };
        check(line, &target)?;
        targets.push(target);
    }
    Ok(targets)
}

/// The rules of a target; `line` is its line in the file (or its 1-based
/// position in the list when writing).
fn check(line: usize, t: &Target) -> Result<(), ReplayErrorKind> {
    let fail = |field, reason| {
        Err(ReplayErrorKind::Line {
            line,
            field: Some(field),
            reason,
        })
    };
    if t.frame_end < t.frame_start {
        return fail(
            "frame_end",
            format!("{} is before frame_start {}", t.frame_end, t.frame_start),
        );
    }
    if !t.u.is_finite() {
        return fail("u", format!("not a finite number: {}", t.u));
    }
    if !t.v.is_finite() {
        return fail("v", format!("not a finite number: {}", t.v));
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("targets.csv");
        let targets = [
            Target {
                frame_start: 0,
                frame_end: 29,
                u: 100.0,
                v: 80.5,
            },
            Target {
                frame_start: 30,
                frame_end: 30,
                u: 0.1,
                v: 1919.999,
            },
        ];
        write_targets(&path, &targets).unwrap();
        assert_eq!(read_targets(&path).unwrap(), targets);
    }

    #[test]
    fn header_is_optional() {
        assert_eq!(parse("5,9,1,2\n").unwrap().len(), 1);
        assert_eq!(
            parse("frame_start,frame_end,u,v\n5,9,1,2\n").unwrap().len(),
            1
        );
    }

    #[test]
    fn end_before_start_names_file_line_and_field() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        fs::write(&path, "frame_start,frame_end,u,v\n0,3,1,1\n9,4,10,20\n").unwrap();
        let e = read_targets(&path).err().unwrap();
        assert_eq!(
            e.to_string(),
            format!(
                "{}: line 3, field `frame_end`: 4 is before frame_start 9",
                path.display()
            )
        );
    }

    #[test]
    fn bad_fields_are_errors() {
        let e = |t: &str| parse(t).err().map(|e| e.to_string()).unwrap_or_default();
        assert_eq!(
            e("0,1,nan,2\n"),
            "line 1, field `u`: not a finite number: \"nan\""
        );
        assert_eq!(
            e("0,1,2,x\n"),
            "line 1, field `v`: not a finite number: \"x\""
        );
        assert_eq!(
            e("-1,1,2,3\n"),
            "line 1, field `frame_start`: not a non-negative integer: \"-1\""
        );
        assert_eq!(
            e("0,1,2\n"),
            "line 1: expected 4 fields (frame_start,frame_end,u,v), found 3"
        );
    }

    #[test]
    fn writing_refuses_bad_targets() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let bad = [Target {
            frame_start: 5,
            frame_end: 4,
            u: 0.0,
            v: 0.0,
        }];
        assert!(write_targets(&path, &bad).is_err());
        assert!(!path.exists());
    }
}
