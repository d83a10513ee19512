//! The JSONL event format (docs/formats.md, "Events"): one JSON object per line.

use std::fmt::Write as _;
use std::io::Write;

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

/// Writes events and status lines, numbering them with one sequence counter.
pub struct JsonlWriter<W: Write> {
    out: W,
    seq: u64,
    line: String,
}

impl<W: Write> JsonlWriter<W> {
    /// A writer over `out`.
    pub fn new(out: W) -> Self {
        Self {
            out,
            seq: 0,
            line: String::with_capacity(256),
        }
    }

    /// Lines written so far.
    pub fn written(&self) -> u64 {
        self.seq
    }

    /// Writes one touch event; `fingers` is the number of touches down.
    pub fn event(&mut self, e: &TouchEvent, fingers: u16) -> std::io::Result<()> {
        self.line.clear();
        touch_object(&mut self.line, self.seq, e, fingers);
        self.finish_line()
    }

    /// Writes one status line.
    pub fn status(&mut self, s: &Status) -> std::io::Result<()> {
        self.line.clear();
        status_object(&mut self.line, self.seq, s, "");
        self.finish_line()
    }

    /// Writes a line made elsewhere (gesture and command lines), numbered
    /// with this writer's sequence counter.
    pub fn line(&mut self, make: impl FnOnce(u64) -> String) -> std::io::Result<()> {
        self.line = make(self.seq);
        self.finish_line()
    }

    fn finish_line(&mut self) -> std::io::Result<()> {
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())?;
        self.seq += 1;
        Ok(())
    }

    /// Flushes the output.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// Appends a touch event's JSON object (no newline) to `line`.
pub fn touch_object(line: &mut String, seq: u64, e: &TouchEvent, fingers: u16) {
    let _ = write!(
        line,
        r#"{{"seq":{},"t_us":{},"frame":{},"sensor":{},"kind":"touch","id":{},"phase":"{}","u":{},"v":{},"x_mm":{},"y_mm":{},"height_mm":{},"fingers":{}}}"#,
        seq,
        e.t_us,
        e.frame,
        e.sensor,
        e.id,
        e.phase.as_str(),
        Num(e.u),
        Num(e.v),
        Num(e.x_mm),
        Num(e.y_mm),
        Num(e.height_mm),
        fingers
    );
}

/// Appends a status JSON object (no newline) to `line`; `extra` is more
/// members (`,"name":value...`) a link adds about itself, or empty.
pub fn status_object(line: &mut String, seq: u64, s: &Status, extra: &str) {
    let _ = write!(
        line,
        r#"{{"seq":{},"t_us":{},"frame":{},"sensor":{},"kind":"status","health":"{}","fps":{},"frames_dropped":{},"points_dropped":{},"events_dropped":{},"touches":{}{extra}}}"#,
        seq,
        s.t_us,
        s.frame,
        s.sensor,
        s.health.as_str(),
        Num(s.fps),
        s.frames_dropped,
        s.points_dropped,
        s.events_dropped,
        s.touches
    );
}

/// A float as JSON: two decimals, and `null` for what JSON cannot hold.
struct Num(f32);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0.is_finite() {
            write!(f, "{:.2}", self.0)
        } else {
            f.write_str("null")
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
}
