//! `camera.toml`: the intrinsics and depth unit of a recording, an
//! [`omnisurf_camera::CameraInfo`].
//!
//! ```toml
//! [camera]
//! name = "xtion"          # optional
//! width = 640
//! height = 480
//! fx = 570.3
//! fy = 570.3
//! cx = 319.5
//! cy = 239.5
//! depth_unit_mm = 1.0
//! k1 = 0.1                # optional Brown-Conrady k1 k2 p1 p2 k3;
//! k2 = -0.2               # any one present means distortion, the
//!                         # others then default to 0
//! ```
//!
//! The fields are read one by one rather than through serde so that every
//! error names the field and shows the value found. Unknown keys in
//! `[camera]` are refused: a misspelt `k1` would otherwise silently mean
//! "no distortion".

use std::fs;
use std::path::Path;

use omnisurf_camera::CameraInfo;
use omnisurf_core::camera::{Distortion, Intrinsics};
use toml::{Table, Value};

use crate::error::{ReplayError, ReplayErrorKind};

const KNOWN_KEYS: [&str; 13] = [
    "name",
    "width",
    "height",
    "fx",
    "fy",
    "cx",
    "cy",
    "depth_unit_mm",
    "k1",
    "k2",
    "p1",
    "p2",
    "k3",
];

/// Reads and validates a `camera.toml`.
pub fn read_camera(path: &Path) -> Result<CameraInfo, ReplayError> {
    let text = fs::read_to_string(path).map_err(|e| ReplayError::io(path, e))?;
    parse(&text).map_err(|kind| ReplayError::new(path, kind))
}

/// Writes a `camera.toml` that [`read_camera`] reads back exactly.
///
/// Refuses values `read_camera` would refuse, so that a bad camera is
/// caught when the recording is made rather than when it is replayed.
pub fn write_camera(camera: &CameraInfo, path: &Path) -> Result<(), ReplayError> {
    let text = to_toml(camera).map_err(|kind| ReplayError::new(path, kind))?;
    fs::write(path, text).map_err(|e| ReplayError::io(path, e))
}

/// Checks the values that [`read_camera`] checks.
pub fn validate_camera(camera: &CameraInfo) -> Result<(), ReplayErrorKind> {
    camera
        .intrinsics
        .new_checked()
        .map_err(ReplayErrorKind::Intrinsics)?;
    if !(camera.depth_unit_mm.is_finite() && camera.depth_unit_mm > 0.0) {
        return Err(bad(
            "depth_unit_mm",
            format!("must be positive, found {}", camera.depth_unit_mm),
        ));
    }
    Ok(())
}

fn parse(text: &str) -> Result<CameraInfo, ReplayErrorKind> {
    let root: Table = toml::from_str(text).map_err(|e| ReplayErrorKind::Toml {
        line: e.span().map(|s| line_of(text, s.start)),
        message: e.message().to_owned(),
    })?;
    let cam = match root.get("camera") {
        None => return Err(ReplayErrorKind::MissingTable("camera")),
        Some(Value::Table(t)) => t,
        Some(v) => {
            return Err(bad(
                "camera",
                format!("must be a table, found {}", v.type_str()),
            ))
        }
    };
    if let Some(key) = cam.keys().find(|k| !KNOWN_KEYS.contains(&k.as_str())) {
        return Err(ReplayErrorKind::UnknownField(key.clone()));
    }

    let width = dimension(cam, "width")?;
    let height = dimension(cam, "height")?;
    let fx = positive(cam, "fx")?;
    let fy = positive(cam, "fy")?;
    let cx = required(cam, "cx")?;
    let cy = required(cam, "cy")?;
    let depth_unit_mm = positive(cam, "depth_unit_mm")?;
    let name = match cam.get("name") {
        None => None,
        Some(Value::String(s)) => Some(s.clone()),
        Some(v) => {
            return Err(bad(
                "name",
                format!("must be a string, found {}", describe(v)),
            ))
        }
    };

    let coefficients = [
        number(cam, "k1")?,
        number(cam, "k2")?,
        number(cam, "p1")?,
        number(cam, "p2")?,
        number(cam, "k3")?,
    ];
    let distortion = if coefficients.iter().any(Option::is_some) {
        let [k1, k2, p1, p2, k3] = coefficients.map(|c| c.unwrap_or(0.0));
        Some(Distortion { k1, k2, p1, p2, k3 })
    } else {
        None
    };

    let intrinsics = Intrinsics {
        width,
        height,
        fx,
        fy,
        cx,
        cy,
        distortion,
    }
    .new_checked()
    .map_err(ReplayErrorKind::Intrinsics)?;
    Ok(CameraInfo {
        intrinsics,
        depth_unit_mm,
        name,
    })
}

fn to_toml(camera: &CameraInfo) -> Result<String, ReplayErrorKind> {
    validate_camera(camera)?;
    let i = &camera.intrinsics;
    let mut out = String::from("[camera]\n");
    if let Some(name) = &camera.name {
        // Value's Display quotes and escapes the string as TOML needs.
        out.push_str(&format!("name = {}\n", Value::String(name.clone())));
    }
    out.push_str(&format!("width = {}\nheight = {}\n", i.width, i.height));
    for (key, value) in [
        ("fx", i.fx),
        ("fy", i.fy),
        ("cx", i.cx),
        ("cy", i.cy),
        ("depth_unit_mm", camera.depth_unit_mm),
    ] {
        out.push_str(&format!("{key} = {}\n", toml_float(value)));
    }
    if let Some(d) = i.distortion {
        for (key, value) in [
            ("k1", d.k1),
            ("k2", d.k2),
            ("p1", d.p1),
            ("p2", d.p2),
            ("k3", d.k3),
        ] {
            out.push_str(&format!("{key} = {}\n", toml_float(value)));
        }
    }
    Ok(out)
}

/// `{:?}` of an f32 is its shortest round-trip form and always has a `.` or
/// an exponent (`1.0`, `594.21`, `1e-7`), which is what a TOML float needs.
/// Callers pass finite values only (checked by `validate_camera`).
fn toml_float(x: f32) -> String {
    format!("{x:?}")
}

fn line_of(text: &str, byte: usize) -> usize {
    text.get(..byte).map_or(0, |s| s.matches('\n').count()) + 1
}

fn bad(field: &str, reason: String) -> ReplayErrorKind {
    ReplayErrorKind::BadField {
        field: field.to_owned(),
        reason,
    }
}

/// A value as it appeared in the file, with its type when that is the problem.
fn describe(v: &Value) -> String {
    format!("{} {v}", v.type_str())
}

/// An optional number (integer or float), as f32; must be finite.
fn number(t: &Table, key: &'static str) -> Result<Option<f32>, ReplayErrorKind> {
    let x = match t.get(key) {
        None => return Ok(None),
        Some(Value::Float(x)) => *x,
        // Integers above 2^53 lose precision here, which is irrelevant for
        // camera parameters.
        Some(Value::Integer(n)) => *n as f64,
        Some(v) => return Err(bad(key, format!("must be a number, found {}", describe(v)))),
    };
    let x32 = x as f32;
    if !x32.is_finite() {
        return Err(bad(key, format!("must be a finite number, found {x:?}")));
    }
    Ok(Some(x32))
}

fn required(t: &Table, key: &'static str) -> Result<f32, ReplayErrorKind> {
    number(t, key)?.ok_or(ReplayErrorKind::MissingField(key))
}

fn positive(t: &Table, key: &'static str) -> Result<f32, ReplayErrorKind> {
    let x = required(t, key)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(bad(key, format!("must be positive, found {x}")))
    }
}

fn dimension(t: &Table, key: &'static str) -> Result<u16, ReplayErrorKind> {
    match t.get(key) {
        None => Err(ReplayErrorKind::MissingField(key)),
        Some(Value::Integer(n)) => u16::try_from(*n).ok().filter(|&n| n > 0).ok_or_else(|| {
            bad(
                key,
                format!("must be an integer from 1 to 65535, found {n}"),
            )
        }),
        Some(v) => Err(bad(
            key,
            format!("must be an integer, found {}", describe(v)),
        )),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    const XTION: &str = "[camera]\nwidth = 640\nheight = 480\nfx = 570.3\nfy = 570.3\n\
                         cx = 319.5\ncy = 239.5\ndepth_unit_mm = 1.0\n";

    fn err(text: &str) -> String {
        parse(text).err().map(|e| e.to_string()).unwrap_or_default()
    }

    #[test]
    fn parses_without_distortion() {
        let cam = parse(XTION).unwrap();
        assert_eq!(
            cam.intrinsics,
            Intrinsics::pinhole(640, 480, 570.3, 570.3, 319.5, 239.5)
        );
        assert_eq!(cam.depth_unit_mm, 1.0);
        assert_eq!(cam.name, None);
    }

    #[test]
    fn integers_are_numbers() {
        let cam = parse(&XTION.replace("fx = 570.3", "fx = 570")).unwrap();
        assert_eq!(cam.intrinsics.fx, 570.0);
    }

    #[test]
    fn one_coefficient_means_distortion_with_zeros() {
        let cam = parse(&format!("{XTION}k2 = -0.25\n")).unwrap();
        let d = Distortion {
            k2: -0.25,
            ..Distortion::default()
        };
        assert_eq!(cam.intrinsics.distortion, Some(d));
    }

    #[test]
    fn errors_name_the_field() {
        assert_eq!(
            err(&XTION.replace("fx = 570.3\n", "")),
            "field `fx` is missing"
        );
        assert_eq!(
            err(&XTION.replace("fx = 570.3", "fx = -1")),
            "field `fx` must be positive, found -1"
        );
        assert_eq!(
            err(&XTION.replace("fy = 570.3", "fy = 0.0")),
            "field `fy` must be positive, found 0"
        );
        assert_eq!(
            err(&XTION.replace("fx = 570.3", "fx = \"big\"")),
            "field `fx` must be a number, found string \"big\""
        );
        assert_eq!(
            err(&XTION.replace("width = 640", "width = 640.0")),
            "field `width` must be an integer, found float 640.0"
        );
        assert_eq!(
            err(&XTION.replace("height = 480", "height = 0")),
            "field `height` must be an integer from 1 to 65535, found 0"
        );
        assert_eq!(
            err(&XTION.replace("depth_unit_mm = 1.0", "depth_unit_mm = 0.0")),
            "field `depth_unit_mm` must be positive, found 0"
        );
        assert_eq!(err(&format!("{XTION}kk1 = 0.1\n")), "unknown field `kk1`");
        assert_eq!(err("[cam]\nwidth = 1\n"), "table `[camera]` is missing");
        assert_eq!(
            err(&XTION.replace("cx = 319.5", "cx = nan")),
            "field `cx` must be a finite number, found NaN"
        );
        assert_eq!(
            err(&XTION.replace("fx = 570.3", "fx = 1e300")),
            "field `fx` must be a finite number, found 1e300"
        );
    }

    #[test]
    fn syntax_errors_give_the_line() {
        let e = err("[camera]\nwidth = 640\nheight = = 3\n");
        assert!(e.starts_with("not valid TOML at line 3:"), "{e}");
    }

    #[test]
    fn saved_text_reads_back_exactly() {
        let mut cam = parse(XTION).unwrap();
        cam.name = Some("desk \"A\"".to_owned());
        cam.depth_unit_mm = 0.125;
        cam.intrinsics.distortion = Some(Distortion {
            k1: 0.12,
            k2: -0.2,
            p1: 1e-7,
            p2: -0.002,
            k3: 0.05,
        });
        let text = to_toml(&cam).unwrap();
        assert_eq!(parse(&text).unwrap(), cam);
    }

    #[test]
    fn save_refuses_what_load_would_refuse() {
        let mut cam = parse(XTION).unwrap();
        cam.depth_unit_mm = f32::NAN;
        assert!(to_toml(&cam).is_err());
        cam.depth_unit_mm = 1.0;
        cam.intrinsics.fx = 0.0;
        assert!(to_toml(&cam).is_err());
    }
}
