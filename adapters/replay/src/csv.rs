//! The little CSV dialect of `frames.csv` and targets files: comma
//! separated, fields trimmed, blank lines ignored, and an optional header
//! line (the first line, when none of its fields is a number).

use std::str::FromStr;

use crate::error::ReplayErrorKind;

/// The data lines of `text` as (1-based line number, trimmed line).
pub(crate) fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut first = true;
    text.lines().enumerate().filter_map(move |(i, line)| {
        let line = line.trim();
        if line.is_empty() {
            return None;
        }
        let is_first = std::mem::replace(&mut first, false);
        if is_first && line.split(',').all(|f| f.trim().parse::<f64>().is_err()) {
            return None;
        }
        Some((i + 1, line))
    })
}

/// Splits `line` into exactly `N` trimmed fields; `names` is the expected
/// header, for the error message.
pub(crate) fn fields<'a, const N: usize>(
    line_no: usize,
    line: &'a str,
    names: &str,
) -> Result<[&'a str; N], ReplayErrorKind> {
    let mut out = [""; N];
    let mut count = 0;
    for field in line.split(',') {
        if let Some(slot) = out.get_mut(count) {
            *slot = field.trim();
        }
        count += 1;
    }
    if count == N {
        Ok(out)
    } else {
        Err(ReplayErrorKind::Line {
            line: line_no,
            field: None,
            reason: format!("expected {N} fields ({names}), found {count}"),
        })
    }
}

/// A non-negative integer field.
pub(crate) fn integer<T: FromStr>(
    line: usize,
    field: &'static str,
    text: &str,
) -> Result<T, ReplayErrorKind> {
    text.parse().map_err(|_| ReplayErrorKind::Line {
        line,
        field: Some(field),
        reason: format!("not a non-negative integer: {text:?}"),
    })
}

/// A finite number field.
pub(crate) fn finite(line: usize, field: &'static str, text: &str) -> Result<f32, ReplayErrorKind> {
    match text.parse::<f32>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(ReplayErrorKind::Line {
            line,
            field: Some(field),
            reason: format!("not a finite number: {text:?}"),
        }),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn header_and_blank_lines_are_skipped() {
        let lines: Vec<_> = data_lines("\u{feff}index,t_us\r\n\n0,5\r\n 1 , 9\n").collect();
        assert_eq!(lines, vec![(3, "0,5"), (4, "1 , 9")]);
    }

    #[test]
    fn a_numeric_first_line_is_data() {
        let lines: Vec<_> = data_lines("0,5\nx,y\n").collect();
        assert_eq!(lines, vec![(1, "0,5"), (2, "x,y")]);
    }

    #[test]
    fn field_count_is_checked() {
        assert_eq!(fields::<2>(1, "1 , 2", "a,b").unwrap(), ["1", "2"]);
        let e = fields::<2>(7, "1,2,3", "a,b").err().unwrap();
        assert_eq!(e.to_string(), "line 7: expected 2 fields (a,b), found 3");
    }
}
