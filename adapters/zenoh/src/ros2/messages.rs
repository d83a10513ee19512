//! omnisurf's outputs as ROS 2 messages, CDR-encoded in the field order of
//! `omnisurf_msgs/msg/*.msg` and `diagnostic_msgs/msg/DiagnosticArray`.
//! The tests decode them back with a reader driven by those definitions.

use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::gesture::GestureKind;
use omnisurf_core::wire::{Gesture, Health, Heartbeat, PX_SCALE};

use super::cdr::Writer;

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stamp {
    /// Seconds since the Unix epoch.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Stamp {
    /// The stamp of `ns` nanoseconds since the Unix epoch (saturating).
    pub fn from_ns(ns: u64) -> Self {
        Self {
            sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
}

fn header(w: &mut Writer, stamp: Stamp, frame_id: &str) {
    w.i32(stamp.sec);
    w.u32(stamp.nanosec);
    w.string(frame_id);
}

/// `Touch.PHASE_*`.
pub fn phase_code(p: Phase) -> u8 {
    match p {
        Phase::Start => 0,
        Phase::Move => 1,
        Phase::End => 2,
        Phase::Cancel => 3,
    }
}

/// An `omnisurf_msgs/msg/TouchArray`: the touch events of frame `frame`,
/// `fingers` down after it.
pub fn touch_array(
    stamp: Stamp,
    frame_id: &str,
    frame: u32,
    fingers: u16,
    touches: &[TouchEvent],
) -> Vec<u8> {
    let mut w = Writer::new();
    header(&mut w, stamp, frame_id);
    w.u32(frame);
    w.u16(fingers);
    w.len(touches.len());
    for t in touches {
        w.u16(t.id);
        w.u8(phase_code(t.phase));
        w.u8(t.sensor);
        for v in [t.u, t.v, t.x_mm, t.y_mm, t.height_mm] {
            w.f32(v);
        }
    }
    w.finish()
}

/// The name of gesture kind `kind` (`GestureKind` order), `""` if unknown.
pub fn kind_name(kind: u8) -> &'static str {
    GestureKind::ALL
        .get(usize::from(kind))
        .map_or("", |k| k.as_str())
}

/// An `omnisurf_msgs/msg/Gesture`.
pub fn gesture(stamp: Stamp, frame_id: &str, g: &Gesture) -> Vec<u8> {
    let mut w = Writer::new();
    header(&mut w, stamp, frame_id);
    w.u32(g.frame);
    w.u16(g.id);
    w.u8(g.gesture);
    w.string(kind_name(g.gesture));
    w.u8(g.fingers);
    w.u16(g.command);
    w.u8(g.sensor);
    w.f32(g.u as f32 / PX_SCALE);
    w.f32(g.v as f32 / PX_SCALE);
    w.finish()
}

/// `DiagnosticStatus.level` for a source's health: lost is an error, a
/// recording that ended is stale (no more data, nothing wrong).
pub fn level(h: Health) -> u8 {
    match h {
        Health::Ok => 0,
        Health::Lost => 2,
        Health::Ended => 3,
    }
}

/// The `KeyValue`s of a heartbeat, in order; `sink_dropped` is this sink's
/// own drop count.
pub fn values(hb: &Heartbeat, sink_dropped: u64) -> Vec<(&'static str, String)> {
    vec![
        ("frame", hb.frame.to_string()),
        (
            "fps",
            format!("{}.{:02}", hb.fps_centi / 100, hb.fps_centi % 100),
        ),
        ("calibration_id", format!("{:08x}", hb.calibration_id)),
        ("touches", hb.touches.to_string()),
        ("frames_dropped", hb.frames_dropped.to_string()),
        ("points_dropped", hb.points_dropped.to_string()),
        ("events_dropped", hb.events_dropped.to_string()),
        ("sink_dropped", sink_dropped.to_string()),
        ("interval_ms", hb.interval_ms.to_string()),
    ]
}

/// The status's `name` and `hardware_id` for a sensor of node `node`
/// (`/ns/omnisurf`): `omnisurf: sensor N`, `omnisurf sensor N`.
pub fn status_names(sensor: u8) -> (String, String) {
    (
        format!("omnisurf: sensor {sensor}"),
        format!("omnisurf sensor {sensor}"),
    )
}

/// A `diagnostic_msgs/msg/DiagnosticArray` with one status: the sensor's.
pub fn diagnostics(stamp: Stamp, hb: &Heartbeat, sink_dropped: u64) -> Vec<u8> {
    let mut w = Writer::new();
    header(&mut w, stamp, "");
    w.len(1);
    w.u8(level(hb.health));
    let (name, hardware_id) = status_names(hb.sensor);
    w.string(&name);
    w.string(hb.health.as_str());
    w.string(&hardware_id);
    let values = values(hb, sink_dropped);
    w.len(values.len());
    for (k, v) in &values {
        w.string(k);
        w.string(v);
    }
    w.finish()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use serde_json::{json, Value};

    use super::super::cdr::read::Reader;
    use super::super::msgdef::{
        Base, Prim, Registry, Shape, DIAGNOSTIC_ARRAY, GESTURE, TOUCH_ARRAY,
    };
    use super::*;

    /// Decodes a message of type `name` by its definition, into JSON.
    fn decode(reg: &Registry, name: &str, bytes: &[u8]) -> Value {
        let mut r = Reader::new(bytes).unwrap();
        let v = value(reg, name, &mut r);
        assert!(r.done(), "{name}: bytes left over");
        v
    }

    fn value(reg: &Registry, name: &str, r: &mut Reader) -> Value {
        let mut obj = serde_json::Map::new();
        for f in &reg.get(name).unwrap().fields {
            let one = |r: &mut Reader| -> Value {
                match &f.base {
                    Base::Nested(t) => value(reg, t, r),
                    Base::Prim(p) => prim(*p, r),
                }
            };
            let v = match f.shape {
                Shape::Single => one(r),
                Shape::Sequence => {
                    let n = r.u32().unwrap();
                    Value::Array((0..n).map(|_| one(r)).collect())
                }
                Shape::Array(n) | Shape::Bounded(n) => {
                    Value::Array((0..n).map(|_| one(r)).collect())
                }
            };
            obj.insert(f.name.clone(), v);
        }
        Value::Object(obj)
    }

    fn prim(p: Prim, r: &mut Reader) -> Value {
        let size = match p {
            Prim::Bool | Prim::Byte | Prim::U8 | Prim::I8 => 1,
            Prim::I16 | Prim::U16 => 2,
            Prim::I32 | Prim::U32 | Prim::F32 => 4,
            Prim::I64 | Prim::U64 | Prim::F64 => 8,
            Prim::String => return json!(r.string().unwrap()),
        };
        let mut a = [0u8; 8];
        a[..size].copy_from_slice(r.take(size, size).unwrap());
        let a4 = [a[0], a[1], a[2], a[3]];
        match p {
            Prim::Bool => json!(a[0] != 0),
            Prim::I8 => json!(a[0] as i8),
            Prim::I16 => json!(i16::from_le_bytes([a[0], a[1]])),
            Prim::U16 => json!(u16::from_le_bytes([a[0], a[1]])),
            Prim::I32 => json!(i32::from_le_bytes(a4)),
            Prim::U32 => json!(u32::from_le_bytes(a4)),
            Prim::F32 => json!(f64::from(f32::from_le_bytes(a4))),
            Prim::I64 => json!(i64::from_le_bytes(a)),
            Prim::U64 => json!(u64::from_le_bytes(a)),
            Prim::F64 => json!(f64::from_le_bytes(a)),
            _ => json!(a[0]),
        }
    }

    fn touch(id: u16, phase: Phase, k: f32) -> TouchEvent {
        TouchEvent {
            frame: 9,
            t_us: 300_000,
            sensor: 1,
            id,
            phase,
            u: 100.5 + k,
            v: 50.25,
            x_mm: -12.75,
            y_mm: 80.125 * k,
            height_mm: 1.5,
        }
    }

    #[test]
    fn a_touch_array_decodes_back_by_its_definition() {
        let reg = Registry::new().unwrap();
        let touches = [touch(3, Phase::Start, 1.0), touch(700, Phase::Cancel, 2.0)];
        let stamp = Stamp {
            sec: 1_700_000_000,
            nanosec: 123_456_789,
        };
        let b = touch_array(stamp, "wall/surface", 9, 1, &touches);
        let got = decode(&reg, TOUCH_ARRAY, &b);
        let want = json!({
            "header": {"stamp": {"sec": 1_700_000_000, "nanosec": 123_456_789}, "frame_id": "wall/surface"},
            "frame": 9, "fingers": 1,
            "touches": [
                {"id": 3, "phase": 0, "sensor": 1, "u": 101.5, "v": 50.25, "x_mm": -12.75, "y_mm": 80.125, "height_mm": 1.5},
                {"id": 700, "phase": 3, "sensor": 1, "u": 102.5, "v": 50.25, "x_mm": -12.75, "y_mm": 160.25, "height_mm": 1.5},
            ],
        });
        assert_eq!(got, want);
        // An empty frame is a valid message too.
        let empty = decode(&reg, TOUCH_ARRAY, &touch_array(stamp, "", 0, 0, &[]));
        assert_eq!(empty["touches"], json!([]));
    }

    #[test]
    fn a_gesture_decodes_back_by_its_definition() {
        let reg = Registry::new().unwrap();
        let g = Gesture {
            frame: 40,
            id: 5,
            gesture: 5,
            fingers: 2,
            command: 0x0102,
            sensor: 0,
            u: 16 * 300 + 8,
            v: -16 * 4,
            x: 0,
            y: 0,
        };
        let got = decode(
            &reg,
            GESTURE,
            &gesture(Stamp::from_ns(2_500_000_001), "f", &g),
        );
        let want = json!({
            "header": {"stamp": {"sec": 2, "nanosec": 500_000_001}, "frame_id": "f"},
            "frame": 40, "id": 5, "kind": 5, "kind_name": "swipe", "fingers": 2,
            "command": 258, "sensor": 0, "u": 300.5, "v": -4.0,
        });
        assert_eq!(got, want);
        assert_eq!(kind_name(200), "");
    }

    #[test]
    fn diagnostics_decode_back_by_the_standard_definition() {
        let reg = Registry::new().unwrap();
        let hb = Heartbeat {
            frame: 30,
            sensor: 2,
            health: Health::Lost,
            fps_centi: 2997,
            calibration_id: 0x00C0_FFEE,
            frames_dropped: 3,
            points_dropped: 90,
            events_dropped: 0,
            sink_dropped: 0,
            touches: 1,
            interval_ms: 100,
        };
        let got = decode(
            &reg,
            DIAGNOSTIC_ARRAY,
            &diagnostics(Stamp::default(), &hb, 7),
        );
        let status = &got["status"][0];
        assert_eq!(got["status"].as_array().unwrap().len(), 1);
        assert_eq!(status["level"], 2);
        assert_eq!(status["name"], "omnisurf: sensor 2");
        assert_eq!(status["message"], "lost");
        assert_eq!(status["hardware_id"], "omnisurf sensor 2");
        let kv: Vec<(String, String)> = status["values"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| {
                (
                    v["key"].as_str().unwrap().into(),
                    v["value"].as_str().unwrap().into(),
                )
            })
            .collect();
        assert_eq!(kv[1], ("fps".into(), "29.97".into()));
        assert_eq!(kv[2], ("calibration_id".into(), "00c0ffee".into()));
        assert_eq!(kv[7], ("sink_dropped".into(), "7".into()));
        assert_eq!(kv.len(), 9);
    }
}
