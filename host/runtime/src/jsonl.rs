//! The JSONL event format (docs/formats.md, "Events"): one JSON object per
//! line, each made by serde from a struct of the line's members in order.

use std::io::Write;

use serde::{Serialize, Serializer};

use omnisurf_core::event::TouchEvent;
use omnisurf_core::wire::Health;

/// A status line's contents.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Status {
    /// Frame index of the last frame.
    pub frame: u32,
    /// Time of the last frame.
    pub t_us: u64,
    /// Sensor.
    pub sensor: u8,
    /// Frames per second over the last status interval.
    pub fps: f32,
    /// Source health.
    pub health: Health,
    /// Frames dropped as bad so far.
    pub frames_dropped: u64,
    /// Zone points dropped for capacity so far.
    pub points_dropped: u64,
    /// Events dropped for capacity so far.
    pub events_dropped: u64,
    /// Touches down now.
    pub touches: u16,
}

/// What a network link adds to the status lines it carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct LinkStatus {
    /// The link is connected.
    pub link_up: bool,
    /// Sessions that failed to open and connections lost.
    pub link_failures: u64,
    /// Records its queue or link lost.
    pub sink_dropped: u64,
    /// A fusing node's remote detection messages dropped (malformed,
    /// another version, unknown sensor or stale).
    pub remote_dropped: u64,
}

/// Writes events and status lines, numbering them with one sequence counter.
pub struct JsonlWriter<W: Write> {
    out: W,
    seq: u64,
    /// The line being written with its newline: one write per line, so a
    /// reader never sees half of one.
    line: Vec<u8>,
}

impl<W: Write> JsonlWriter<W> {
    /// A writer over `out`.
    pub fn new(out: W) -> Self {
        Self {
            out,
            seq: 0,
            line: Vec::with_capacity(320),
        }
    }

    /// Lines written so far.
    pub fn written(&self) -> u64 {
        self.seq
    }

    /// Writes one touch event; `fingers` is the number of touches down.
    pub fn event(&mut self, e: &TouchEvent, fingers: u16) -> std::io::Result<()> {
        let line = touch_json(self.seq, e, fingers);
        self.finish_line(&line)
    }

    /// Writes one status line.
    pub fn status(&mut self, s: &Status) -> std::io::Result<()> {
        let line = status_json(self.seq, s, None);
        self.finish_line(&line)
    }

    /// Writes a line made elsewhere (gesture and command lines), numbered
    /// with this writer's sequence counter.
    pub fn line(&mut self, make: impl FnOnce(u64) -> String) -> std::io::Result<()> {
        let line = make(self.seq);
        self.finish_line(&line)
    }

    fn finish_line(&mut self, line: &str) -> std::io::Result<()> {
        self.line.clear();
        self.line.extend_from_slice(line.as_bytes());
        self.line.push(b'\n');
        self.out.write_all(&self.line)?;
        self.seq += 1;
        Ok(())
    }

    /// Flushes the output.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// The members every line starts with.
#[derive(Serialize)]
pub(crate) struct Head {
    pub seq: u64,
    pub t_us: u64,
    pub frame: u32,
    pub sensor: u8,
    pub kind: &'static str,
}

#[derive(Serialize)]
struct TouchLine {
    #[serde(flatten)]
    head: Head,
    id: u16,
    phase: &'static str,
    u: Num,
    v: Num,
    x_mm: Num,
    y_mm: Num,
    height_mm: Num,
    fingers: u16,
}

#[derive(Serialize)]
struct StatusLine {
    #[serde(flatten)]
    head: Head,
    health: &'static str,
    fps: Num,
    frames_dropped: u64,
    points_dropped: u64,
    events_dropped: u64,
    touches: u16,
    #[serde(flatten)]
    link: Option<LinkStatus>,
}

/// A touch event's JSON object (no newline), numbered `seq`.
pub fn touch_json(seq: u64, e: &TouchEvent, fingers: u16) -> String {
    to_json(&TouchLine {
        head: Head {
            seq,
            t_us: e.t_us,
            frame: e.frame,
            sensor: e.sensor,
            kind: "touch",
        },
        id: e.id,
        phase: e.phase.as_str(),
        u: Num(e.u),
        v: Num(e.v),
        x_mm: Num(e.x_mm),
        y_mm: Num(e.y_mm),
        height_mm: Num(e.height_mm),
        fingers,
    })
}

/// A status JSON object (no newline), numbered `seq`, with the members of
/// the link that carries it if any.
pub fn status_json(seq: u64, s: &Status, link: Option<LinkStatus>) -> String {
    to_json(&StatusLine {
        head: Head {
            seq,
            t_us: s.t_us,
            frame: s.frame,
            sensor: s.sensor,
            kind: "status",
        },
        health: s.health.as_str(),
        fps: Num(s.fps),
        frames_dropped: s.frames_dropped,
        points_dropped: s.points_dropped,
        events_dropped: s.events_dropped,
        touches: s.touches,
        link,
    })
}

/// One line's JSON. Serialising these structs cannot fail (no maps with
/// non-string keys, no I/O), so the empty object stands in for the
/// impossible error rather than a panic.
pub(crate) fn to_json(line: &impl Serialize) -> String {
    serde_json::to_string(line).unwrap_or_else(|_| String::from("{}"))
}

/// A float as JSON: rounded to two decimals (the sensors measure no finer),
/// and `null` for what JSON cannot hold.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Num(pub f32);

impl Serialize for Num {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if self.0.is_finite() {
            // `+ 0.0` writes a rounded -0.004 as 0.0, not -0.0.
            s.serialize_f64((f64::from(self.0) * 100.0).round() / 100.0 + 0.0)
        } else {
            s.serialize_none()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use omnisurf_core::event::Phase;

    #[test]
    fn event_line_is_the_documented_json() {
        let mut w = JsonlWriter::new(Vec::new());
        let e = TouchEvent {
            frame: 7,
            t_us: 233_333,
            sensor: 0,
            id: 3,
            phase: Phase::Start,
            u: 412.5,
            v: 96.0,
            x_mm: 1.0,
            y_mm: 2.0,
            height_mm: f32::NAN,
        };
        w.event(&e, 1).unwrap();
        let text = String::from_utf8(w.out).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["phase"], "start");
        assert_eq!(v["u"], 412.5);
        assert_eq!(v["kind"], "touch");
        assert!(v["height_mm"].is_null());
        assert_eq!(v["seq"], 0);
    }

    #[test]
    fn lines_keep_the_documented_order_and_two_decimals() {
        let e = TouchEvent {
            frame: 7,
            t_us: 233_333,
            sensor: 1,
            id: 3,
            phase: Phase::End,
            u: 1.006,
            v: -0.004,
            x_mm: 2.5,
            y_mm: 1e9,
            height_mm: 0.0,
        };
        assert_eq!(
            touch_json(4, &e, 2),
            r#"{"seq":4,"t_us":233333,"frame":7,"sensor":1,"kind":"touch","id":3,"phase":"end","u":1.01,"v":0.0,"x_mm":2.5,"y_mm":1000000000.0,"height_mm":0.0,"fingers":2}"#
        );
        let s = Status {
            frame: 9,
            t_us: 300_000,
            sensor: 0,
            fps: f32::INFINITY,
            health: Health::Ok,
            frames_dropped: 1,
            points_dropped: 2,
            events_dropped: 3,
            touches: 0,
        };
        let plain = status_json(5, &s, None);
        assert_eq!(
            plain,
            r#"{"seq":5,"t_us":300000,"frame":9,"sensor":0,"kind":"status","health":"ok","fps":null,"frames_dropped":1,"points_dropped":2,"events_dropped":3,"touches":0}"#
        );
        let link = LinkStatus {
            link_up: true,
            link_failures: 4,
            sink_dropped: 5,
            remote_dropped: 6,
        };
        assert_eq!(
            status_json(5, &s, Some(link)),
            plain.replace(
                '}',
                r#","link_up":true,"link_failures":4,"sink_dropped":5,"remote_dropped":6}"#
            )
        );
    }
}
