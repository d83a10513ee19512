//! The targets' display points, as `--targets-at` gives them.

/// Parses `--targets-at`: display points `u,v;u,v;...`, or `@FILE`, a
/// file of them (one or more per line, `;` between; `#` starts a comment),
/// for the marks of a robot cell measured once.
pub fn parse_targets(s: &str) -> Result<Vec<(f32, f32)>, TargetsError> {
    let Some(path) = s.strip_prefix('@') else {
        return points(s).map_err(|p| TargetsError::Point(p.to_owned()));
    };
    let text = std::fs::read_to_string(path).map_err(|error| TargetsError::Read {
        path: path.to_owned(),
        error,
    })?;
    let mut all = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("");
        all.extend(points(line).map_err(|p| TargetsError::Line {
            path: path.to_owned(),
            line: i + 1,
            point: p.to_owned(),
        })?);
    }
    if all.is_empty() {
        return Err(TargetsError::Empty(path.to_owned()));
    }
    Ok(all)
}

/// Why [`parse_targets`] refused `--targets-at`.
#[derive(Debug)]
#[non_exhaustive]
pub enum TargetsError {
    /// A point given inline is not `u,v`; the point.
    Point(String),
    /// The file of targets cannot be read.
    Read {
        /// The file, as given.
        path: String,
        /// Why.
        error: std::io::Error,
    },
    /// A point in the file is not `u,v`; displays as
    /// `<path>:<line>: ...`.
    Line {
        /// The file, as given.
        path: String,
        /// The line, from 1.
        line: usize,
        /// The point.
        point: String,
    },
    /// The file holds no targets; the file.
    Empty(String),
}

impl std::fmt::Display for TargetsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Point(p) => write!(f, "--targets-at: `{p}` is not u,v (display pixels)"),
            Self::Read { path, error } => write!(f, "--targets-at: cannot read {path}: {error}"),
            Self::Line { path, line, point } => {
                write!(f, "{path}:{line}: `{point}` is not u,v (display pixels)")
            }
            Self::Empty(path) => write!(f, "{path}: no targets (u,v per line)"),
        }
    }
}

impl std::error::Error for TargetsError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Read { error, .. } => Some(error),
            _ => None,
        }
    }
}

/// `u,v;u,v;...`: display points; the first that is not one is refused.
fn points(s: &str) -> Result<Vec<(f32, f32)>, &str> {
    s.split(';')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .map(|p| {
            let number = |x: &str| {
                x.trim()
                    .parse::<f32>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or(p)
            };
            match p.split(',').collect::<Vec<_>>().as_slice() {
                [u, v] => Ok((number(u)?, number(v)?)),
                _ => Err(p),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_parse_as_points_and_bad_ones_are_named() {
        assert_eq!(
            parse_targets("1,2; 3.5,4;").unwrap(),
            vec![(1.0, 2.0), (3.5, 4.0)]
        );
        for bad in ["1", "1,2,3", "a,2", "1,NaN"] {
            let e = parse_targets(bad).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }

    #[test]
    fn targets_come_from_a_file_and_a_bad_line_is_named() {
        let dir = std::env::temp_dir().join(format!("omnisurf-targets-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("marks.txt");
        std::fs::write(&good, "# cell marks, mm\n100,200\n300,200; 500,200\n\n").unwrap();
        let at = format!("@{}", good.display());
        assert_eq!(
            parse_targets(&at).unwrap(),
            vec![(100.0, 200.0), (300.0, 200.0), (500.0, 200.0)]
        );
        let bad = dir.join("bad.txt");
        std::fs::write(&bad, "100,200\n300;200\n").unwrap();
        let e = parse_targets(&format!("@{}", bad.display()))
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.txt:2") && e.contains("`300`"), "{e}");
        let e = parse_targets(&format!("@{}", dir.join("none.txt").display()))
            .unwrap_err()
            .to_string();
        assert!(e.contains("none.txt"), "{e}");
        std::fs::write(&bad, "# nothing\n").unwrap();
        assert!(parse_targets(&format!("@{}", bad.display())).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
