//! Gesture → robot command mapping, and the JSONL lines of gestures and
//! commands.
//!
//! A mapping file (TOML) binds gestures to command codes, optionally only
//! for given finger counts and inside named workspace regions (polygons in
//! display coordinates):
//!
//! ```toml
//! [region.tray]
//! polygon = [[100, 100], [300, 100], [300, 250], [100, 250]]
//!
//! [[binding]]
//! gesture = "tap"       # see below
//! fingers = 3           # optional: any number of fingers if absent
//! region = "tray"       # optional: anywhere if absent
//! command = 12          # 0–65535
//!
//! [[binding]]
//! gesture = "swipe_left"
//! command = 20
//! ```
//!
//! `gesture` is a kind (`tap`, `double_tap`, `long_press`, `touch`, `drag`,
//! `swipe`, `pinch`, `rotate`, `pan`) or a kind with its direction
//! (`swipe_left`, `swipe_right`, `swipe_up`, `swipe_down`, `pinch_in`,
//! `pinch_out`, `rotate_cw`, `rotate_ccw`; clockwise as seen on the display,
//! v pointing down). A gesture is in a region when its position
//! ([`GestureEvent`]'s u, v) is inside the polygon. The first binding in file
//! order that matches gives the command; a gesture that matches none gives
//! none.

use std::collections::BTreeMap;
use std::path::Path;

use omnisurf_core::gesture::{Gesture, GestureEvent, GestureKind, SwipeDirection, MAX_FINGERS};
use serde::{Deserialize, Serialize};

use crate::jsonl::{to_json, Head, Num};

/// What a binding matches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GestureMatch {
    /// Any gesture of this kind.
    Kind(GestureKind),
    /// A swipe in this direction.
    Swipe(SwipeDirection),
    /// A pinch with `scale < 1` (`false`) or `> 1` (`true`).
    Pinch {
        /// Spreading.
        out: bool,
    },
    /// A rotation clockwise on the display (`angle_deg > 0`) or not.
    Rotate {
        /// Clockwise.
        clockwise: bool,
    },
}

impl GestureMatch {
    /// Every name a mapping file accepts.
    pub const NAMES: &'static str =
        "tap, double_tap, long_press, touch, drag, swipe, pinch, rotate, pan, \
         swipe_left, swipe_right, swipe_up, swipe_down, pinch_in, pinch_out, rotate_cw, rotate_ccw";

    /// The match named `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        if let Some(k) = GestureKind::from_name(name) {
            return Some(Self::Kind(k));
        }
        Some(match name {
            "swipe_left" => Self::Swipe(SwipeDirection::Left),
            "swipe_right" => Self::Swipe(SwipeDirection::Right),
            "swipe_up" => Self::Swipe(SwipeDirection::Up),
            "swipe_down" => Self::Swipe(SwipeDirection::Down),
            "pinch_in" => Self::Pinch { out: false },
            "pinch_out" => Self::Pinch { out: true },
            "rotate_cw" => Self::Rotate { clockwise: true },
            "rotate_ccw" => Self::Rotate { clockwise: false },
            _ => return None,
        })
    }

    /// Whether `g` is matched.
    pub fn matches(&self, g: &Gesture) -> bool {
        match (*self, *g) {
            (Self::Kind(k), g) => g.kind() == k,
            (Self::Swipe(d), Gesture::Swipe { direction, .. }) => d == direction,
            (Self::Pinch { out }, Gesture::Pinch { scale }) => (scale > 1.0) == out,
            (Self::Rotate { clockwise }, Gesture::Rotate { angle_deg }) => {
                (angle_deg > 0.0) == clockwise
            }
            _ => false,
        }
    }
}

/// A named region of the display.
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    /// Its name in the mapping file.
    pub name: String,
    /// Vertices in display coordinates (any simple polygon, either winding).
    pub polygon: Vec<[f32; 2]>,
}

impl Region {
    /// Whether (u, v) is inside (even–odd rule).
    pub fn contains(&self, u: f32, v: f32) -> bool {
        let n = self.polygon.len();
        let mut inside = false;
        for i in 0..n {
            let (Some(a), Some(b)) = (self.polygon.get(i), self.polygon.get((i + 1) % n)) else {
                continue;
            };
            if (a[1] > v) != (b[1] > v) {
                let x = a[0] + (v - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                if u < x {
                    inside = !inside;
                }
            }
        }
        inside
    }
}

/// One binding of a mapping file.
#[derive(Debug, Clone, PartialEq)]
pub struct Binding {
    /// Which gestures.
    pub gesture: GestureMatch,
    /// Only with this many fingers.
    pub fingers: Option<u8>,
    /// Only inside this region (an index into [`GestureMap::regions`]).
    pub region: Option<usize>,
    /// The robot command code.
    pub command: u16,
}

/// A command that a gesture produced: its own event kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandEvent {
    /// The robot command code.
    pub command: u16,
    /// Index of the binding that matched.
    pub binding: usize,
    /// Index of its region, if it has one.
    pub region: Option<usize>,
    /// The gesture it came from.
    pub gesture: GestureEvent,
}

/// A loaded mapping file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GestureMap {
    /// Regions, in name order.
    pub regions: Vec<Region>,
    /// Bindings, in file order.
    pub bindings: Vec<Binding>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileRegion {
    polygon: Vec<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileBinding {
    gesture: String,
    fingers: Option<i64>,
    region: Option<String>,
    command: i64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    region: BTreeMap<String, FileRegion>,
    #[serde(default)]
    binding: Vec<FileBinding>,
}

/// A gesture mapping file that cannot be used.
///
/// Displays as `<file>: <field>: <what>`, e.g.
/// `robot.toml: binding[0].fingers: 6 is not a finger count from 1 to 5`.
#[derive(Debug)]
pub struct GestureMapError {
    /// The file (or the name the text was given as).
    pub origin: String,
    /// What is wrong, naming the field.
    pub kind: GestureMapErrorKind,
}

/// What is wrong with a gesture mapping file.
#[derive(Debug)]
#[non_exhaustive]
pub enum GestureMapErrorKind {
    /// The file could not be read.
    Read(std::io::Error),
    /// The text is not valid TOML or does not fit the format.
    Toml(toml::de::Error),
    /// `region.NAME.polygon` has fewer than three vertices.
    FewVertices {
        /// The region.
        region: String,
        /// Vertices found.
        found: usize,
    },
    /// A vertex of `region.NAME.polygon` is not finite.
    NotFinite {
        /// The region.
        region: String,
        /// The vertex (0-based).
        vertex: usize,
    },
    /// `region.NAME.polygon` encloses no area.
    NoArea {
        /// The region.
        region: String,
    },
    /// `binding[i].gesture` is not a gesture's name.
    UnknownGesture {
        /// The binding (0-based).
        binding: usize,
        /// The name found.
        name: String,
    },
    /// `binding[i].fingers` is not a finger count.
    Fingers {
        /// The binding (0-based).
        binding: usize,
        /// The count found.
        found: i64,
    },
    /// `binding[i].region` names no region of the file.
    NoRegion {
        /// The binding (0-based).
        binding: usize,
        /// The name found.
        name: String,
    },
    /// `binding[i].command` is not a command code.
    Command {
        /// The binding (0-based).
        binding: usize,
        /// The code found.
        found: i64,
        /// Why it does not fit.
        error: std::num::TryFromIntError,
    },
}

impl std::fmt::Display for GestureMapError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.origin, self.kind)
    }
}

impl std::error::Error for GestureMapError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            GestureMapErrorKind::Read(e) => Some(e),
            GestureMapErrorKind::Toml(e) => Some(e),
            GestureMapErrorKind::Command { error, .. } => Some(error),
            _ => None,
        }
    }
}

impl std::fmt::Display for GestureMapErrorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Read(e) => write!(f, "{e}"),
            Self::Toml(e) => write!(f, "{e}"),
            Self::FewVertices { region, found } => write!(
                f,
                "region.{region}.polygon: needs at least 3 vertices, has {found}"
            ),
            Self::NotFinite { region, vertex } => {
                write!(f, "region.{region}.polygon[{vertex}]: not a finite [u, v]")
            }
            Self::NoArea { region } => write!(f, "region.{region}.polygon: has no area"),
            Self::UnknownGesture { binding, name } => write!(
                f,
                "binding[{binding}].gesture: unknown gesture `{name}` (expected one of {})",
                GestureMatch::NAMES
            ),
            Self::Fingers { binding, found } => write!(
                f,
                "binding[{binding}].fingers: {found} is not a finger count from 1 to {MAX_FINGERS}"
            ),
            Self::NoRegion { binding, name } => write!(
                f,
                "binding[{binding}].region: no region `{name}` (define it as [region.{name}])"
            ),
            Self::Command { binding, found, .. } => write!(
                f,
                "binding[{binding}].command: {found} is not a command code from 0 to 65535"
            ),
        }
    }
}

impl GestureMap {
    /// Reads and checks a mapping file; errors name the file and the field.
    pub fn load(path: &Path) -> Result<Self, GestureMapError> {
        let text = std::fs::read_to_string(path).map_err(|e| GestureMapError {
            origin: path.display().to_string(),
            kind: GestureMapErrorKind::Read(e),
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses mapping-file text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, GestureMapError> {
        let fail = |kind| GestureMapError {
            origin: origin.into(),
            kind,
        };
        let file: File = toml::from_str(text).map_err(|e| fail(GestureMapErrorKind::Toml(e)))?;
        let mut regions = Vec::new();
        for (name, r) in &file.region {
            let region = || name.clone();
            if r.polygon.len() < 3 {
                return Err(fail(GestureMapErrorKind::FewVertices {
                    region: region(),
                    found: r.polygon.len(),
                }));
            }
            let mut polygon = Vec::with_capacity(r.polygon.len());
            for (i, p) in r.polygon.iter().enumerate() {
                if !p.iter().all(|c| c.is_finite()) {
                    return Err(fail(GestureMapErrorKind::NotFinite {
                        region: region(),
                        vertex: i,
                    }));
                }
                polygon.push([p[0] as f32, p[1] as f32]);
            }
            let twice_area: f32 = (0..polygon.len())
                .map(|i| {
                    let a = polygon[i];
                    let b = polygon[(i + 1) % polygon.len()];
                    a[0] * b[1] - b[0] * a[1]
                })
                .sum();
            if twice_area.abs() < 1e-3 {
                return Err(fail(GestureMapErrorKind::NoArea { region: region() }));
            }
            regions.push(Region {
                name: name.clone(),
                polygon,
            });
        }
        let mut bindings = Vec::new();
        for (i, b) in file.binding.iter().enumerate() {
            let gesture = GestureMatch::from_name(&b.gesture).ok_or_else(|| {
                fail(GestureMapErrorKind::UnknownGesture {
                    binding: i,
                    name: b.gesture.clone(),
                })
            })?;
            let fingers = match b.fingers {
                None => None,
                Some(n) if (1..=MAX_FINGERS as i64).contains(&n) => Some(n as u8),
                Some(n) => {
                    return Err(fail(GestureMapErrorKind::Fingers {
                        binding: i,
                        found: n,
                    }))
                }
            };
            let region = match &b.region {
                None => None,
                Some(name) => Some(regions.iter().position(|r| &r.name == name).ok_or_else(
                    || {
                        fail(GestureMapErrorKind::NoRegion {
                            binding: i,
                            name: name.clone(),
                        })
                    },
                )?),
            };
            let command = u16::try_from(b.command).map_err(|error| {
                fail(GestureMapErrorKind::Command {
                    binding: i,
                    found: b.command,
                    error,
                })
            })?;
            bindings.push(Binding {
                gesture,
                fingers,
                region,
                command,
            });
        }
        Ok(Self { regions, bindings })
    }

    /// The command of the first binding that `e` matches.
    pub fn command_for(&self, e: &GestureEvent) -> Option<CommandEvent> {
        self.bindings.iter().enumerate().find_map(|(i, b)| {
            let fingers = b.fingers.is_none_or(|n| n == e.fingers.count);
            let inside = b.region.is_none_or(|r| {
                self.regions
                    .get(r)
                    .is_some_and(|region| region.contains(e.u, e.v))
            });
            (fingers && inside && b.gesture.matches(&e.gesture)).then_some(CommandEvent {
                command: b.command,
                binding: i,
                region: b.region,
                gesture: *e,
            })
        })
    }

    /// The name of region `index`.
    pub fn region_name(&self, index: usize) -> Option<&str> {
        self.regions.get(index).map(|r| r.name.as_str())
    }
}

/// Members that follow `start_us`, by gesture (flattened into the line).
#[derive(Serialize)]
#[serde(untagged)]
enum Params {
    None,
    Held {
        held_us: u64,
    },
    Drag {
        start_u: Num,
        start_v: Num,
        end_u: Num,
        end_v: Num,
        length_px: Num,
        duration_us: u64,
    },
    Swipe {
        direction: &'static str,
        distance_px: Num,
        speed_px_s: Num,
    },
    Pinch {
        scale: Num,
        direction: &'static str,
    },
    Rotate {
        angle_deg: Num,
    },
    Pan {
        du: Num,
        dv: Num,
    },
}

impl Params {
    fn of(g: Gesture) -> Self {
        match g {
            Gesture::Tap | Gesture::DoubleTap => Self::None,
            Gesture::LongPress { held_us } | Gesture::Touch { held_us } => Self::Held { held_us },
            Gesture::Drag {
                start,
                end,
                length_px,
                duration_us,
            } => Self::Drag {
                start_u: Num(start[0]),
                start_v: Num(start[1]),
                end_u: Num(end[0]),
                end_v: Num(end[1]),
                length_px: Num(length_px),
                duration_us,
            },
            Gesture::Swipe {
                direction,
                distance_px,
                speed_px_s,
            } => Self::Swipe {
                direction: direction.as_str(),
                distance_px: Num(distance_px),
                speed_px_s: Num(speed_px_s),
            },
            Gesture::Pinch { scale } => Self::Pinch {
                scale: Num(scale),
                direction: if scale > 1.0 { "out" } else { "in" },
            },
            Gesture::Rotate { angle_deg } => Self::Rotate {
                angle_deg: Num(angle_deg),
            },
            Gesture::Pan { du, dv } => Self::Pan {
                du: Num(du),
                dv: Num(dv),
            },
        }
    }
}

#[derive(Serialize)]
struct GestureLine<'a> {
    #[serde(flatten)]
    head: Head,
    gesture: &'static str,
    u: Num,
    v: Num,
    fingers: u8,
    ids: &'a [u16],
    start_us: u64,
    #[serde(flatten)]
    params: Params,
}

#[derive(Serialize)]
struct CommandLine<'a> {
    #[serde(flatten)]
    head: Head,
    command: u16,
    gesture: &'static str,
    fingers: u8,
    ids: &'a [u16],
    region: Option<&'a str>,
    binding: usize,
    u: Num,
    v: Num,
}

fn head(seq: u64, e: &GestureEvent, kind: &'static str) -> Head {
    Head {
        seq,
        t_us: e.t_us,
        frame: e.frame,
        sensor: e.sensor,
        kind,
    }
}

/// The JSONL line of a gesture (no newline), numbered `seq`:
///
/// ```text
/// {"seq":9,"t_us":1200000,"frame":36,"sensor":0,"kind":"gesture","gesture":"swipe",
///  "u":412.5,"v":96.0,"fingers":1,"ids":[3],"start_us":1000000,
///  "direction":"left","distance_px":180.0,"speed_px_s":900.0}
/// ```
///
/// Parameters by gesture: `long_press`, `touch`: `held_us`; `drag`:
/// `start_u`, `start_v`, `end_u`, `end_v`, `length_px`, `duration_us`;
/// `swipe`: `direction`, `distance_px`, `speed_px_s`; `pinch`: `scale`,
/// `direction` (`in`/`out`); `rotate`: `angle_deg`; `pan`: `du`, `dv`.
pub fn gesture_line(seq: u64, e: &GestureEvent) -> String {
    to_json(&GestureLine {
        head: head(seq, e, "gesture"),
        gesture: e.kind().as_str(),
        u: Num(e.u),
        v: Num(e.v),
        fingers: e.fingers.count,
        ids: e.fingers.ids(),
        start_us: e.start_us,
        params: Params::of(e.gesture),
    })
}

/// The JSONL line of a command (no newline), numbered `seq`:
///
/// ```text
/// {"seq":10,"t_us":1200000,"frame":36,"sensor":0,"kind":"command","command":12,
///  "gesture":"tap","fingers":3,"ids":[4,5,6],"region":"tray","binding":0,"u":..,"v":..}
/// ```
///
/// `region` is `null` for a binding without one.
pub fn command_line(seq: u64, c: &CommandEvent, map: &GestureMap) -> String {
    let e = &c.gesture;
    to_json(&CommandLine {
        head: head(seq, e, "command"),
        command: c.command,
        gesture: e.kind().as_str(),
        fingers: e.fingers.count,
        ids: e.fingers.ids(),
        region: c.region.and_then(|r| map.region_name(r)),
        binding: c.binding,
        u: Num(e.u),
        v: Num(e.v),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use omnisurf_core::gesture::Fingers;

    const MAP: &str = r#"
[region.tray]
polygon = [[100, 100], [300, 100], [300, 250], [100, 250]]

[region.bin]
polygon = [[500, 0], [700, 0], [600, 200]]

[[binding]]
gesture = "tap"
fingers = 3
region = "tray"
command = 12

[[binding]]
gesture = "tap"
command = 1

[[binding]]
gesture = "swipe_left"
command = 20

[[binding]]
gesture = "pinch_out"
region = "bin"
command = 30
"#;

    fn event(gesture: Gesture, u: f32, v: f32, count: u8) -> GestureEvent {
        GestureEvent {
            gesture,
            frame: 36,
            t_us: 1_200_000,
            start_us: 1_000_000,
            sensor: 0,
            u,
            v,
            fingers: Fingers {
                count,
                ids: [4, 5, 6, 0, 0],
            },
        }
    }

    #[test]
    fn bindings_match_by_gesture_fingers_and_region_first_wins() {
        let map = GestureMap::parse(MAP, "map.toml").unwrap();
        assert_eq!(map.regions.len(), 2);
        let c = map
            .command_for(&event(Gesture::Tap, 200.0, 200.0, 3))
            .unwrap();
        assert_eq!(
            (c.command, c.binding, map.region_name(c.region.unwrap())),
            (12, 0, Some("tray"))
        );
        // Outside the tray, or with two fingers: the catch-all tap.
        assert_eq!(
            map.command_for(&event(Gesture::Tap, 400.0, 200.0, 3))
                .unwrap()
                .command,
            1
        );
        assert_eq!(
            map.command_for(&event(Gesture::Tap, 200.0, 200.0, 2))
                .unwrap()
                .command,
            1
        );
        let left = Gesture::Swipe {
            direction: SwipeDirection::Left,
            distance_px: 200.0,
            speed_px_s: 900.0,
        };
        let right = Gesture::Swipe {
            direction: SwipeDirection::Right,
            distance_px: 200.0,
            speed_px_s: 900.0,
        };
        assert_eq!(
            map.command_for(&event(left, 0.0, 0.0, 1)).unwrap().command,
            20
        );
        assert!(map.command_for(&event(right, 0.0, 0.0, 1)).is_none());
        let out = Gesture::Pinch { scale: 1.6 };
        assert_eq!(
            map.command_for(&event(out, 600.0, 50.0, 2))
                .unwrap()
                .command,
            30
        );
        assert!(
            map.command_for(&event(out, 680.0, 190.0, 2)).is_none(),
            "outside the triangle"
        );
        assert!(map
            .command_for(&event(Gesture::Pinch { scale: 0.5 }, 600.0, 50.0, 2))
            .is_none());
    }

    #[test]
    fn errors_name_the_file_and_the_field() {
        let err = |text: &str| {
            GestureMap::parse(text, "robot.toml")
                .unwrap_err()
                .to_string()
        };
        let e = err("[[binding]]\ngesture = \"wave\"\ncommand = 1\n");
        assert!(
            e.starts_with("robot.toml: binding[0].gesture: unknown gesture `wave`"),
            "{e}"
        );
        let e = err("[[binding]]\ngesture = \"tap\"\nfingers = 6\ncommand = 1\n");
        assert!(e.contains("binding[0].fingers"), "{e}");
        let e = err("[[binding]]\ngesture = \"tap\"\ncommand = 70000\n");
        assert!(e.contains("binding[0].command"), "{e}");
        let e = err("[[binding]]\ngesture = \"tap\"\nregion = \"shelf\"\ncommand = 1\n");
        assert!(e.contains("binding[0].region: no region `shelf`"), "{e}");
        let e = err("[region.a]\npolygon = [[0, 0], [1, 1]]\n");
        assert!(e.contains("region.a.polygon: needs at least 3"), "{e}");
        let e = err("[region.a]\npolygon = [[0, 0], [1, 1], [2, 2]]\n");
        assert!(e.contains("region.a.polygon: has no area"), "{e}");
        let e = err("[[binding]]\ngesture = \"tap\"\n");
        assert!(e.starts_with("robot.toml:") && e.contains("command"), "{e}");
        let e = err("[[binding]]\ngesture = \"tap\"\ncommand = 1\ncolour = 3\n");
        assert!(e.contains("colour"), "{e}");
        let e = GestureMap::load(Path::new("/nonexistent/map.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("/nonexistent/map.toml:"), "{e}");
    }

    #[test]
    fn every_documented_name_parses() {
        for name in GestureMatch::NAMES.split(", ") {
            assert!(GestureMatch::from_name(name.trim()).is_some(), "{name}");
        }
    }

    #[test]
    fn gesture_and_command_lines_are_json() {
        let map = GestureMap::parse(MAP, "map.toml").unwrap();
        let gestures = [
            Gesture::Tap,
            Gesture::DoubleTap,
            Gesture::LongPress { held_us: 1_500_000 },
            Gesture::Touch { held_us: 800_000 },
            Gesture::Drag {
                start: [1.0, 2.0],
                end: [3.0, 4.0],
                length_px: 5.0,
                duration_us: 6,
            },
            Gesture::Swipe {
                direction: SwipeDirection::Up,
                distance_px: 100.0,
                speed_px_s: f32::INFINITY,
            },
            Gesture::Pinch { scale: 0.5 },
            Gesture::Rotate { angle_deg: -30.0 },
            Gesture::Pan { du: 1.0, dv: -2.0 },
        ];
        for (k, g) in gestures.into_iter().enumerate() {
            let e = event(g, 200.0, 200.0, 3);
            let line = gesture_line(k as u64, &e);
            let v: serde_json::Value = serde_json::from_str(&line).unwrap();
            assert_eq!(v["kind"], "gesture");
            assert_eq!(v["gesture"], g.kind().as_str());
            assert_eq!(v["seq"], k as u64);
            assert_eq!(v["fingers"], 3);
            assert_eq!(v["ids"], serde_json::json!([4, 5, 6]));
            assert_eq!(v["u"], 200.0);
        }
        let v: serde_json::Value = serde_json::from_str(&gesture_line(
            0,
            &event(
                Gesture::Swipe {
                    direction: SwipeDirection::Up,
                    distance_px: 100.0,
                    speed_px_s: f32::NAN,
                },
                0.0,
                0.0,
                1,
            ),
        ))
        .unwrap();
        assert_eq!(v["direction"], "up");
        assert!(v["speed_px_s"].is_null());
        let c = map
            .command_for(&event(Gesture::Tap, 200.0, 200.0, 3))
            .unwrap();
        let v: serde_json::Value = serde_json::from_str(&command_line(7, &c, &map)).unwrap();
        assert_eq!(v["kind"], "command");
        assert_eq!(v["command"], 12);
        assert_eq!(v["region"], "tray");
        assert_eq!(v["gesture"], "tap");
        let c = map
            .command_for(&event(Gesture::Tap, 900.0, 200.0, 1))
            .unwrap();
        let v: serde_json::Value = serde_json::from_str(&command_line(8, &c, &map)).unwrap();
        assert!(v["region"].is_null());
    }
}
