//! ROS 2 message definitions (`.msg` text) and their RIHS01 type hashes.
//!
//! omnisurf's own types are defined once, in the ament package under
//! `adapters/zenoh/ros/omnisurf_msgs/msg/`; this crate reads those same
//! files (`include_str!`), so the hash a ROS 2 build computes and the one
//! this sink puts in its key expressions come from one text. The standard
//! types used (`std_msgs/Header`, `diagnostic_msgs/DiagnosticArray`...)
//! are written out below, fields only.
//!
//! The hash is REP-2011's RIHS01: SHA-256 over the JSON of the type's
//! description (its fields, then every type it refers to, sorted by name),
//! in Python's `json.dumps` layout, without constants, comments or default
//! values.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use sha2::{Digest, Sha256};

use crate::Error;

/// `omnisurf_msgs/msg/Touch`.
pub const TOUCH: &str = "omnisurf_msgs/msg/Touch";
/// `omnisurf_msgs/msg/TouchArray`.
pub const TOUCH_ARRAY: &str = "omnisurf_msgs/msg/TouchArray";
/// `omnisurf_msgs/msg/Gesture`.
pub const GESTURE: &str = "omnisurf_msgs/msg/Gesture";
/// `diagnostic_msgs/msg/DiagnosticArray`.
pub const DIAGNOSTIC_ARRAY: &str = "diagnostic_msgs/msg/DiagnosticArray";

/// Every definition this crate knows: (type name, `.msg` text).
const DEFINITIONS: [(&str, &str); 9] = [
    (TOUCH, include_str!("../../ros/omnisurf_msgs/msg/Touch.msg")),
    (
        TOUCH_ARRAY,
        include_str!("../../ros/omnisurf_msgs/msg/TouchArray.msg"),
    ),
    (
        GESTURE,
        include_str!("../../ros/omnisurf_msgs/msg/Gesture.msg"),
    ),
    ("builtin_interfaces/msg/Time", "int32 sec\nuint32 nanosec\n"),
    (
        "std_msgs/msg/Header",
        "builtin_interfaces/Time stamp\nstring frame_id\n",
    ),
    ("std_msgs/msg/String", "string data\n"),
    ("diagnostic_msgs/msg/KeyValue", "string key\nstring value\n"),
    (
        "diagnostic_msgs/msg/DiagnosticStatus",
        "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\n\
         byte level\nstring name\nstring message\nstring hardware_id\nKeyValue[] values\n",
    ),
    (
        DIAGNOSTIC_ARRAY,
        "std_msgs/Header header\nDiagnosticStatus[] status\n",
    ),
];

/// A primitive field type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prim {
    /// `bool`.
    Bool,
    /// `byte` (IDL octet).
    Byte,
    /// `int8`.
    I8,
    /// `uint8`.
    U8,
    /// `int16`.
    I16,
    /// `uint16`.
    U16,
    /// `int32`.
    I32,
    /// `uint32`.
    U32,
    /// `int64`.
    I64,
    /// `uint64`.
    U64,
    /// `float32`.
    F32,
    /// `float64`.
    F64,
    /// `string` (unbounded).
    String,
}

impl Prim {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "bool" => Self::Bool,
            "byte" => Self::Byte,
            "int8" => Self::I8,
            "uint8" => Self::U8,
            "int16" => Self::I16,
            "uint16" => Self::U16,
            "int32" => Self::I32,
            "uint32" => Self::U32,
            "int64" => Self::I64,
            "uint64" => Self::U64,
            "float32" => Self::F32,
            "float64" => Self::F64,
            "string" => Self::String,
            _ => return None,
        })
    }

    /// REP-2011's field type id.
    fn type_id(self) -> u32 {
        match self {
            Self::I8 => 2,
            Self::U8 => 3,
            Self::I16 => 4,
            Self::U16 => 5,
            Self::I32 => 6,
            Self::U32 => 7,
            Self::I64 => 8,
            Self::U64 => 9,
            Self::F32 => 10,
            Self::F64 => 11,
            Self::Bool => 15,
            Self::Byte => 16,
            Self::String => 17,
        }
    }
}

/// What one element of a field is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Base {
    /// A primitive.
    Prim(Prim),
    /// Another message, by full name (`pkg/msg/Name`).
    Nested(String),
}

/// How many elements a field has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// One.
    Single,
    /// `T[N]`.
    Array(u64),
    /// `T[<=N]`.
    Bounded(u64),
    /// `T[]`.
    Sequence,
}

/// One field of a message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// Its name.
    pub name: String,
    /// Its element type.
    pub base: Base,
    /// Its shape.
    pub shape: Shape,
}

/// One parsed `.msg`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MsgDef {
    /// `pkg/msg/Name`.
    pub name: String,
    /// The fields in order (constants left out).
    pub fields: Vec<Field>,
}

fn def_error(name: &str, reason: String) -> Error {
    Error::MsgDef {
        type_name: name.to_owned(),
        reason,
    }
}

/// Parses the `.msg` text of `name` (`pkg/msg/Name`): fields, with
/// comments, constants and default values dropped.
pub fn parse(name: &str, text: &str) -> Result<MsgDef, Error> {
    let package = name
        .split('/')
        .next()
        .filter(|p| !p.is_empty() && name.split('/').count() == 3)
        .ok_or_else(|| def_error(name, "expected a name pkg/msg/Name".into()))?;
    let mut fields = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or_default().trim();
        if line.is_empty() {
            continue;
        }
        let mut words = line.split_whitespace();
        let (Some(ty), Some(field)) = (words.next(), words.next()) else {
            return Err(def_error(name, format!("line {}: `{line}`", n + 1)));
        };
        let rest = words.next();
        if field.contains('=') || rest.is_some_and(|r| r.starts_with('=')) {
            continue; // a constant
        }
        let (elem, shape) = match ty.split_once('[') {
            None => (ty, Shape::Single),
            Some((elem, dims)) => {
                let dims = dims
                    .strip_suffix(']')
                    .ok_or_else(|| def_error(name, format!("line {}: `{ty}`", n + 1)))?;
                let count = |s: &str| {
                    s.parse::<u64>()
                        .map_err(|_| def_error(name, format!("line {}: `{ty}`", n + 1)))
                };
                let shape = if dims.is_empty() {
                    Shape::Sequence
                } else if let Some(bound) = dims.strip_prefix("<=") {
                    Shape::Bounded(count(bound)?)
                } else {
                    Shape::Array(count(dims)?)
                };
                (elem, shape)
            }
        };
        let base = match Prim::parse(elem) {
            Some(p) => Base::Prim(p),
            None if elem.contains("<=") || elem.starts_with("wstring") || elem == "char" => {
                return Err(def_error(
                    name,
                    format!("line {}: type `{elem}` is not supported here", n + 1),
                ))
            }
            None => Base::Nested(match elem.split('/').collect::<Vec<_>>()[..] {
                [t] => format!("{package}/msg/{t}"),
                [p, t] => format!("{p}/msg/{t}"),
                [_, "msg", _] => elem.to_owned(),
                _ => return Err(def_error(name, format!("line {}: type `{elem}`", n + 1))),
            }),
        };
        fields.push(Field {
            name: field.to_owned(),
            base,
            shape,
        });
    }
    Ok(MsgDef {
        name: name.to_owned(),
        fields,
    })
}

/// The definitions this crate knows, by name.
#[derive(Debug, Clone)]
pub struct Registry {
    defs: BTreeMap<String, MsgDef>,
}

impl Registry {
    /// omnisurf's types and the standard ones they use.
    pub fn new() -> Result<Self, Error> {
        let mut defs = BTreeMap::new();
        for (name, text) in DEFINITIONS {
            defs.insert(name.to_owned(), parse(name, text)?);
        }
        Ok(Self { defs })
    }

    /// The definition of `name`.
    pub fn get(&self, name: &str) -> Result<&MsgDef, Error> {
        self.defs
            .get(name)
            .ok_or_else(|| def_error(name, "unknown type".into()))
    }

    /// Every type `name` refers to, itself excluded, sorted by name.
    fn referenced(&self, name: &str) -> Result<BTreeMap<&str, &MsgDef>, Error> {
        let mut seen = BTreeMap::new();
        let mut todo = vec![name];
        while let Some(n) = todo.pop() {
            for f in &self.get(n)?.fields {
                if let Base::Nested(t) = &f.base {
                    if t != name && !seen.contains_key(t.as_str()) {
                        seen.insert(t.as_str(), self.get(t)?);
                        todo.push(t);
                    }
                }
            }
        }
        Ok(seen)
    }

    /// The JSON that REP-2011 hashes for `name`.
    pub fn hashed_json(&self, name: &str) -> Result<String, Error> {
        let mut out = String::from("{\"type_description\": ");
        describe(&mut out, self.get(name)?);
        out.push_str(", \"referenced_type_descriptions\": [");
        for (i, def) in self.referenced(name)?.values().enumerate() {
            if i > 0 {
                out.push_str(", ");
            }
            describe(&mut out, def);
        }
        out.push_str("]}");
        Ok(out)
    }

    /// `RIHS01_<sha-256 in hex>` of `name`.
    pub fn type_hash(&self, name: &str) -> Result<String, Error> {
        let digest = Sha256::digest(self.hashed_json(name)?.as_bytes());
        let mut hex = String::with_capacity(7 + 64);
        hex.push_str("RIHS01_");
        for b in digest {
            let _ = write!(hex, "{b:02x}");
        }
        Ok(hex)
    }
}

/// Appends one `IndividualTypeDescription` as JSON. Names are ROS names
/// (ASCII letters, digits, `_`, `/`), which JSON needs no escapes for.
fn describe(out: &mut String, def: &MsgDef) {
    let _ = write!(out, "{{\"type_name\": \"{}\", \"fields\": [", def.name);
    // An empty message gets rosidl's placeholder member.
    let placeholder = [Field {
        name: "structure_needs_at_least_one_member".into(),
        base: Base::Prim(Prim::U8),
        shape: Shape::Single,
    }];
    let fields = if def.fields.is_empty() {
        &placeholder[..]
    } else {
        &def.fields[..]
    };
    for (i, f) in fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        let (base_id, nested) = match &f.base {
            Base::Prim(p) => (p.type_id(), ""),
            Base::Nested(t) => (1, t.as_str()),
        };
        let (offset, capacity) = match f.shape {
            Shape::Single => (0, 0),
            Shape::Array(n) => (48, n),
            Shape::Bounded(n) => (96, n),
            Shape::Sequence => (144, 0),
        };
        let _ = write!(
            out,
            "{{\"name\": \"{}\", \"type\": {{\"type_id\": {}, \"capacity\": {capacity}, \
             \"string_capacity\": 0, \"nested_type_name\": \"{nested}\"}}}}",
            f.name,
            base_id + offset,
        );
    }
    out.push_str("]}");
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn std_msgs_string_has_its_published_hash() {
        // The hash ROS 2 (Iron and later) publishes for std_msgs/msg/String,
        // as seen in rmw_zenoh key expressions.
        let r = Registry::new().unwrap();
        assert_eq!(
            r.type_hash("std_msgs/msg/String").unwrap(),
            "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
    }

    #[test]
    fn diagnostic_array_has_its_published_hash() {
        // What `ros2 topic info -v` shows for /diagnostics on ROS 2 Jazzy
        // (and what rosbags computes from its Jazzy type store).
        let r = Registry::new().unwrap();
        assert_eq!(
            r.type_hash(DIAGNOSTIC_ARRAY).unwrap(),
            "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e"
        );
    }

    #[test]
    fn our_files_parse_into_fields_without_constants() {
        let r = Registry::new().unwrap();
        let touch = r.get(TOUCH).unwrap();
        let names: Vec<&str> = touch.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "id",
                "phase",
                "sensor",
                "u",
                "v",
                "x_mm",
                "y_mm",
                "height_mm"
            ]
        );
        let array = r.get(TOUCH_ARRAY).unwrap();
        assert_eq!(
            array.fields[0].base,
            Base::Nested("std_msgs/msg/Header".into())
        );
        assert_eq!(array.fields[3].base, Base::Nested(TOUCH.into()));
        assert_eq!(array.fields[3].shape, Shape::Sequence);
        // The references are complete and sorted.
        let refs: Vec<&str> = r.referenced(TOUCH_ARRAY).unwrap().into_keys().collect();
        assert_eq!(
            refs,
            ["builtin_interfaces/msg/Time", TOUCH, "std_msgs/msg/Header"]
        );
    }

    #[test]
    fn shapes_and_bad_lines() {
        let d = parse(
            "p/msg/T",
            "int32[4] a\nfloat64[<=3] b # c\nstring c \"x\"\nQ[] d\n",
        )
        .unwrap();
        assert_eq!(d.fields[0].shape, Shape::Array(4));
        assert_eq!(d.fields[1].shape, Shape::Bounded(3));
        assert_eq!(d.fields[2].base, Base::Prim(Prim::String));
        assert_eq!(d.fields[3].base, Base::Nested("p/msg/Q".into()));
        for bad in ["int32", "int32[x] a", "string<=5 s", "a/b/c/d e"] {
            assert!(parse("p/msg/T", bad).is_err(), "{bad}");
        }
        assert!(parse("T", "int32 a").is_err());
    }
}
