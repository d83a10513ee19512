//! Decoding CAN captures: SLCAN text (one `t`/`T` line per frame, `\r` or
//! `\n` separated) and candump logs. Each frame is checked (identifier, CRC,
//! alive counter) and heartbeat gaps are flagged when the capture has
//! timestamps (candump).

use std::fmt::Write as _;

use omnisurf_core::wire::can::{AliveCheck, CanConfig, CanError, CanFrame, CanMessage, Checker};

use crate::{candump, slcan};

/// Why a line of a capture is not a good frame of ours.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum LineError {
    /// The SLCAN line does not parse.
    Slcan(slcan::SlcanError),
    /// The candump line does not parse.
    Candump(candump::CandumpError),
    /// The frame is refused by the check (identifier, CRC, alive counter).
    Check(CanError),
}

impl std::fmt::Display for LineError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Slcan(e) => write!(f, "{e}"),
            Self::Candump(e) => write!(f, "{e}"),
            Self::Check(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for LineError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(match self {
            Self::Slcan(e) => e,
            Self::Candump(e) => e,
            Self::Check(e) => e,
        })
    }
}

/// One decoded line.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    /// 1-based line number in the capture.
    pub line: usize,
    /// Capture time, seconds, if known.
    pub t_s: Option<f64>,
    /// The frame, if the line held one.
    pub frame: Option<CanFrame>,
    /// The check's verdict, or why the line is not a good frame.
    pub result: Result<(CanMessage, AliveCheck), LineError>,
    /// Seconds since the previous heartbeat, when that is more than twice
    /// its announced interval.
    pub stale_s: Option<f64>,
}

/// Counts over a capture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Summary {
    /// Good frames.
    pub frames: u64,
    /// Lines that are not good frames of ours.
    pub bad: u64,
    /// Of those, bad CRCs.
    pub bad_crc: u64,
    /// Frames missing by alive counters.
    pub lost: u64,
    /// Repeated frames.
    pub repeated: u64,
    /// Stale heartbeats.
    pub stale: u64,
}

#[derive(Default)]
struct Staleness {
    last_hb: Option<(f64, f64)>, // time, interval s
}

impl Staleness {
    fn check(&mut self, t: Option<f64>, msg: &CanMessage) -> Option<f64> {
        let t = t?;
        let stale = match self.last_hb {
            Some((last, interval)) if t - last > 2.0 * interval => Some(t - last),
            _ => None,
        };
        if let CanMessage::Heartbeat(h) = msg {
            let interval = f64::from(h.interval_10ms.max(1)) / 100.0;
            self.last_hb = Some((t, interval));
        }
        stale
    }
}

fn decode_lines<'a, F>(text: &'a str, cfg: CanConfig, split: &[char], parse: F) -> Vec<Decoded>
where
    F: Fn(&'a str) -> Option<Result<(Option<f64>, CanFrame), LineError>>,
{
    let mut checker = Checker::new(cfg);
    let mut stale = Staleness::default();
    let mut out = Vec::new();
    for (i, line) in text.split(split).enumerate() {
        let Some(parsed) = parse(line) else { continue };
        let d = match parsed {
            Err(e) => Decoded {
                line: i + 1,
                t_s: None,
                frame: None,
                result: Err(e),
                stale_s: None,
            },
            Ok((t_s, frame)) => {
                let result = checker.check(&frame).map_err(LineError::Check);
                let stale_s = match &result {
                    Ok((m, _)) => stale.check(t_s, m),
                    Err(_) => None,
                };
                Decoded {
                    line: i + 1,
                    t_s,
                    frame: Some(frame),
                    result,
                    stale_s,
                }
            }
        };
        out.push(d);
    }
    out
}

/// Decodes SLCAN text. Lines that are not frames (commands, acks) are
/// skipped; malformed frame lines are reported.
pub fn decode_slcan(text: &str, cfg: CanConfig) -> Vec<Decoded> {
    decode_lines(text, cfg, &['\r', '\n'], |line| {
        let l = line.trim_matches(|c: char| c.is_whitespace() || c == '\x07');
        if !l.starts_with(['t', 'T']) {
            return None;
        }
        Some(
            slcan::parse_line(l)
                .map(|f| (None, f))
                .map_err(LineError::Slcan),
        )
    })
}

/// Decodes a candump log (`-l`/`-L` format). Empty and comment lines are
/// skipped.
pub fn decode_candump(text: &str, cfg: CanConfig) -> Vec<Decoded> {
    decode_lines(text, cfg, &['\n'], |line| match candump::parse_line(line) {
        Err(candump::CandumpError::Empty) => None,
        Err(e) => Some(Err(LineError::Candump(e))),
        Ok(l) => Some(Ok((l.t_s, l.frame))),
    })
}

/// Tallies decoded lines.
pub fn summarize(lines: &[Decoded]) -> Summary {
    let mut s = Summary::default();
    for d in lines {
        match &d.result {
            Ok((_, a)) => {
                s.frames += 1;
                match a {
                    AliveCheck::Lost(n) => s.lost += u64::from(*n),
                    AliveCheck::Repeated => s.repeated += 1,
                    _ => {}
                }
            }
            Err(e) => {
                s.bad += 1;
                if *e == LineError::Check(CanError::BadCrc) {
                    s.bad_crc += 1;
                }
            }
        }
        if d.stale_s.is_some() {
            s.stale += 1;
        }
    }
    s
}

/// One human-readable line.
pub fn format_line(d: &Decoded) -> String {
    let mut s = String::new();
    if let Some(t) = d.t_s {
        let _ = write!(s, "({t:.6}) ");
    }
    if let Some(f) = &d.frame {
        let _ = write!(s, "{:>8X} ", f.id.raw());
    }
    match &d.result {
        Err(e) => {
            let _ = write!(s, "line {}: BAD {e}", d.line);
        }
        Ok((m, alive)) => {
            match m {
                CanMessage::Heartbeat(h) => {
                    let _ = write!(
                        s,
                        "heartbeat {} sensor={} touches={} fps={:.2} calib={:#06x} every={}ms",
                        h.health.as_str(),
                        h.sensor,
                        h.touches,
                        f32::from(h.fps_centi) / 100.0,
                        h.calibration_id,
                        u32::from(h.interval_10ms) * 10
                    );
                }
                CanMessage::Touch(t) => {
                    let _ = write!(
                        s,
                        "touch id={} {} fingers={} sensor={} u={:.3} v={:.3}",
                        t.id,
                        t.phase.as_str(),
                        t.fingers,
                        t.sensor,
                        t.u_px(),
                        t.v_px()
                    );
                }
                CanMessage::TouchSurface(t) => {
                    let _ = write!(
                        s,
                        "touch-surface id={} x_mm={:.1} y_mm={:.1} h_mm={:.1}",
                        t.id,
                        f32::from(t.x) / 10.0,
                        f32::from(t.y) / 10.0,
                        f32::from(t.height) / 2.0
                    );
                }
                CanMessage::Drops(x) => {
                    let _ = write!(
                        s,
                        "drops frames={} points={} events={} sink={}",
                        x.frames, x.points, x.events, x.sink
                    );
                }
                CanMessage::Gesture(g) => {
                    let _ = write!(
                        s,
                        "gesture id={} kind={} fingers={} command={}",
                        g.id, g.gesture, g.fingers, g.command
                    );
                }
            }
            match alive {
                AliveCheck::Lost(n) => {
                    let _ = write!(s, "  !! LOST {n}");
                }
                AliveCheck::Repeated => s.push_str("  !! REPEATED"),
                _ => {}
            }
        }
    }
    if let Some(gap) = d.stale_s {
        let _ = write!(s, "  !! STALE heartbeat ({gap:.3} s since the last)");
    }
    s
}

/// Writes one line per decoded line and a summary.
pub fn write_report<W: std::io::Write>(lines: &[Decoded], mut out: W) -> std::io::Result<Summary> {
    for d in lines {
        writeln!(out, "{}", format_line(d))?;
    }
    let s = summarize(lines);
    writeln!(
        out,
        "summary: {} frames, {} bad ({} bad CRC), {} lost, {} repeated, {} stale",
        s.frames, s.bad, s.bad_crc, s.lost, s.repeated, s.stale
    )?;
    Ok(s)
}
