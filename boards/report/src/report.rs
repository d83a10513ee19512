//! The firmware's text output: one line per event, the counters summed over
//! the run, and a digest of the events. The host fixture writes the same
//! lines from the host pipeline; `run-test.sh` compares them.

use core::fmt;

use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::stats::FrameStats;

/// `round(v * 100)` shown as a decimal with two places: one f32 multiply and
/// a rounding half away from zero, exact on the host and on the Cortex-M.
pub struct Hundredths(pub f32);

impl fmt::Display for Hundredths {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = libm::roundf(self.0 * 100.0) as i64;
        let sign = if n < 0 { "-" } else { "" };
        let a = n.unsigned_abs();
        write!(f, "{sign}{}.{:02}", a / 100, a % 100)
    }
}

/// One event, as the line the host writes too.
pub struct EventLine<'a>(pub &'a TouchEvent);

impl fmt::Display for EventLine<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let e = self.0;
        write!(
            f,
            "event frame={} t_us={} sensor={} id={} phase={} u={} v={} x_mm={} y_mm={} h_mm={}",
            e.frame,
            e.t_us,
            e.sensor,
            e.id,
            e.phase.as_str(),
            Hundredths(e.u),
            Hundredths(e.v),
            Hundredths(e.x_mm),
            Hundredths(e.y_mm),
            Hundredths(e.height_mm)
        )
    }
}

/// FNV-1a (64 bits) over every event's fields, floats by their bits: equal
/// digests mean bit-exact equal events.
pub struct Digest(pub u64);

impl Default for Digest {
    fn default() -> Self {
        Self::new()
    }
}

impl Digest {
    pub const fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    pub fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }

    pub fn event(&mut self, e: &TouchEvent) {
        self.bytes(&e.frame.to_le_bytes());
        self.bytes(&e.t_us.to_le_bytes());
        self.bytes(&[e.sensor]);
        self.bytes(&e.id.to_le_bytes());
        self.bytes(&[match e.phase {
            Phase::Start => 0,
            Phase::Move => 1,
            Phase::End => 2,
            Phase::Cancel => 3,
        }]);
        for v in [e.u, e.v, e.x_mm, e.y_mm, e.height_mm] {
            self.bytes(&v.to_bits().to_le_bytes());
        }
    }
}

/// Frame counters summed over the run.
#[derive(Default)]
pub struct Totals {
    pub frames: u32,
    pub pixels_read: u64,
    pub in_range: u64,
    pub points_kept: u64,
    pub points_dropped: u64,
    pub blobs_found: u64,
    pub blobs_dropped: u64,
    pub contacts: u64,
    pub tracks_refused: u64,
    pub events_dropped: u64,
}

impl Totals {
    /// Adds a processed frame's counters.
    pub fn frame(&mut self, s: &FrameStats) {
        self.frames += 1;
        self.pixels_read += u64::from(s.pixels_read);
        self.in_range += u64::from(s.in_range);
        self.points_kept += u64::from(s.points_kept);
        self.points_dropped += u64::from(s.points_dropped);
        self.blobs_found += u64::from(s.blobs_found);
        self.blobs_dropped += u64::from(s.blobs_dropped);
        self.contacts += u64::from(s.contacts);
        self.tracks_refused += u64::from(s.tracks_refused);
        self.events_dropped += u64::from(s.events_dropped);
    }

    /// Adds the end of the source's counters (only events can be dropped there).
    pub fn lost(&mut self, s: &FrameStats) {
        self.events_dropped += u64::from(s.events_dropped);
    }
}

impl fmt::Display for Totals {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "stats frames={} pixels_read={} in_range={} points_kept={} points_dropped={} blobs_found={} blobs_dropped={} contacts={} tracks_refused={} events_dropped={}",
            self.frames,
            self.pixels_read,
            self.in_range,
            self.points_kept,
            self.points_dropped,
            self.blobs_found,
            self.blobs_dropped,
            self.contacts,
            self.tracks_refused,
            self.events_dropped
        )
    }
}
