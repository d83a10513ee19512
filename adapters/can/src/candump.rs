//! candump log lines (`candump -l` and `candump -L`):
//! `(1700000000.123456) can0 301#0102030405060708`, 29-bit identifiers with
//! 8 hex digits. Never panics on arbitrary input.

use omnisurf_core::wire::can::{CanFrame, CanId};

/// One candump line.
#[derive(Debug, Clone, PartialEq)]
pub struct CandumpLine<'a> {
    /// The timestamp in seconds, if the line has one.
    pub t_s: Option<f64>,
    /// The interface name.
    pub iface: &'a str,
    /// The frame.
    pub frame: CanFrame,
}

/// Why a line is not a candump frame line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CandumpError {
    /// Empty or comment line.
    Empty,
    /// Not `(ts) iface ID#DATA`.
    Syntax,
    /// Bad hex digits.
    BadHex,
    /// Identifier out of range.
    BadId,
    /// Not 8 data bytes (a remote frame, CAN FD, or short frame).
    NotEightBytes,
}

impl core::fmt::Display for CandumpError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Empty => "empty line",
            Self::Syntax => "not a candump line",
            Self::BadHex => "bad hex digit",
            Self::BadId => "identifier out of range",
            Self::NotEightBytes => "not 8 data bytes",
        })
    }
}

impl std::error::Error for CandumpError {}

fn hex_bytes<const N: usize>(s: &str) -> Option<[u8; N]> {
    if s.len() != 2 * N || !s.is_ascii() {
        return None;
    }
    let mut out = [0u8; N];
    for (i, o) in out.iter_mut().enumerate() {
        *o = u8::from_str_radix(s.get(2 * i..2 * i + 2)?, 16).ok()?;
    }
    Some(out)
}

/// Parses one line.
pub fn parse_line(line: &str) -> Result<CandumpLine<'_>, CandumpError> {
    let line = line.trim();
    if line.is_empty() || line.starts_with('#') {
        return Err(CandumpError::Empty);
    }
    let mut parts = line.split_whitespace();
    let mut first = parts.next().ok_or(CandumpError::Empty)?;
    let mut t_s = None;
    if let Some(ts) = first.strip_prefix('(') {
        let ts = ts.strip_suffix(')').ok_or(CandumpError::Syntax)?;
        t_s = Some(ts.parse::<f64>().map_err(|_| CandumpError::Syntax)?);
        first = parts.next().ok_or(CandumpError::Syntax)?;
    }
    let iface = first;
    let frame_s = parts.next().ok_or(CandumpError::Syntax)?;
    let (id_s, data_s) = frame_s.split_once('#').ok_or(CandumpError::Syntax)?;
    if data_s.starts_with(['#', 'R', 'r']) {
        return Err(CandumpError::NotEightBytes);
    }
    if id_s.is_empty() || !id_s.bytes().all(|c| c.is_ascii_hexdigit()) {
        return Err(CandumpError::BadHex);
    }
    let raw = u32::from_str_radix(id_s, 16).map_err(|_| CandumpError::BadId)?;
    let id = match id_s.len() {
        3 => CanId::standard(raw as u16),
        8 => CanId::extended(raw),
        _ => None,
    }
    .ok_or(CandumpError::BadId)?;
    let data_s: String = data_s.chars().filter(|&c| c != '.').collect();
    if !data_s.bytes().all(|c| c.is_ascii_hexdigit()) {
        return Err(CandumpError::BadHex);
    }
    let data = hex_bytes::<8>(&data_s).ok_or(CandumpError::NotEightBytes)?;
    Ok(CandumpLine {
        t_s,
        iface,
        frame: CanFrame { id, data },
    })
}

/// The candump `-L` line for a frame.
pub fn to_line(t_s: f64, iface: &str, frame: &CanFrame) -> String {
    let id = match frame.id {
        CanId::Standard(i) => format!("{i:03X}"),
        CanId::Extended(i) => format!("{i:08X}"),
    };
    let data: String = frame.data.iter().map(|b| format!("{b:02X}")).collect();
    format!("({t_s:.6}) {iface} {id}#{data}")
}
