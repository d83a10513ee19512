//! SLCAN (Lawicel ASCII) lines: `tIIILDD..\r` (11-bit) and
//! `TIIIIIIIILDD..\r` (29-bit), hex digits upper case.
//!
//! [`format`] writes a frame line; [`parse_line`] reads one back and never
//! panics on arbitrary input; [`answer`] is what an adapter replies to a
//! host's command (`C`, `S6`, `O`, `V`, …), so that our sink can sit on the
//! adapter side of a pty as well as talk to a real adapter.

use omnisurf_core::wire::can::{CanFrame, CanId};

/// Why a line is not an SLCAN data frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlcanError {
    /// Empty line.
    Empty,
    /// Not a `t` or `T` frame line (a command, a remote frame, CAN FD…).
    NotAFrame,
    /// Too short or too long for its DLC.
    BadLength,
    /// A non-hex character.
    BadHex,
    /// Identifier out of range.
    BadId,
    /// DLC is not 8 (our frames always carry 8 bytes).
    NotEightBytes,
}

impl core::fmt::Display for SlcanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Empty => "empty line",
            Self::NotAFrame => "not an SLCAN data frame",
            Self::BadLength => "line length does not match its DLC",
            Self::BadHex => "bad hex digit",
            Self::BadId => "identifier out of range",
            Self::NotEightBytes => "DLC is not 8",
        })
    }
}

impl std::error::Error for SlcanError {}

const HEX: &[u8; 16] = b"0123456789ABCDEF";

fn hex_digit(n: u32) -> char {
    char::from(*HEX.get((n & 0xF) as usize).unwrap_or(&b'0'))
}

/// Appends the SLCAN line for `frame`, with its `\r`.
pub fn format(frame: &CanFrame, out: &mut String) {
    let (tag, digits) = match frame.id {
        CanId::Standard(_) => ('t', 3),
        CanId::Extended(_) => ('T', 8),
    };
    out.push(tag);
    let id = frame.id.raw();
    for i in (0..digits).rev() {
        out.push(hex_digit(id >> (4 * i)));
    }
    out.push('8');
    for b in frame.data {
        out.push(hex_digit(u32::from(b) >> 4));
        out.push(hex_digit(u32::from(b)));
    }
    out.push('\r');
}

/// The SLCAN line for `frame` as a string.
pub fn to_line(frame: &CanFrame) -> String {
    let mut s = String::with_capacity(27);
    format(frame, &mut s);
    s
}

fn hex_val(c: u8) -> Result<u32, SlcanError> {
    match c {
        b'0'..=b'9' => Ok(u32::from(c - b'0')),
        b'a'..=b'f' => Ok(u32::from(c - b'a' + 10)),
        b'A'..=b'F' => Ok(u32::from(c - b'A' + 10)),
        _ => Err(SlcanError::BadHex),
    }
}

fn hex_num(s: &[u8]) -> Result<u32, SlcanError> {
    s.iter()
        .try_fold(0u32, |acc, &c| Ok((acc << 4) | hex_val(c)?))
}

/// Parses one SLCAN frame line (with or without `\r`, an optional 4-digit
/// timestamp after the data is accepted). Never panics.
pub fn parse_line(line: &str) -> Result<CanFrame, SlcanError> {
    let b = line.trim_end_matches(['\r', '\n']).as_bytes();
    let (&tag, rest) = b.split_first().ok_or(SlcanError::Empty)?;
    let digits = match tag {
        b't' => 3,
        b'T' => 8,
        _ => return Err(SlcanError::NotAFrame),
    };
    let id_s = rest.get(..digits).ok_or(SlcanError::BadLength)?;
    let raw = hex_num(id_s)?;
    let id = if digits == 3 {
        CanId::standard(raw as u16).ok_or(SlcanError::BadId)?
    } else {
        CanId::extended(raw).ok_or(SlcanError::BadId)?
    };
    let dlc = rest.get(digits).copied().ok_or(SlcanError::BadLength)?;
    let dlc = hex_val(dlc)?;
    let body = rest.get(digits + 1..).ok_or(SlcanError::BadLength)?;
    let n = 2 * dlc as usize;
    if body.len() != n && body.len() != n + 4 {
        return Err(SlcanError::BadLength);
    }
    if let Some(ts) = body.get(n..) {
        hex_num(ts)?;
    }
    if dlc != 8 {
        return Err(SlcanError::NotEightBytes);
    }
    let mut data = [0u8; 8];
    for (i, d) in data.iter_mut().enumerate() {
        let pair = body.get(2 * i..2 * i + 2).ok_or(SlcanError::BadLength)?;
        *d = hex_num(pair)? as u8;
    }
    Ok(CanFrame { id, data })
}

/// The SLCAN bit-rate command for a CAN bit rate (`S0`..`S8`).
pub fn bitrate_command(bitrate: u32) -> Option<&'static str> {
    Some(match bitrate {
        10_000 => "S0",
        20_000 => "S1",
        50_000 => "S2",
        100_000 => "S3",
        125_000 => "S4",
        250_000 => "S5",
        500_000 => "S6",
        800_000 => "S7",
        1_000_000 => "S8",
        _ => return None,
    })
}

/// What an adapter answers to one command line from its host (without the
/// `\r`): `\r` for OK, `\x07` (bell) for an error, a version for `V`, …
pub fn answer(command: &str) -> &'static str {
    let c = command.trim_matches(['\r', '\n']);
    match c.as_bytes().first() {
        // An empty line ("flush") and the open/close/bit-rate/filter commands.
        None => "\r",
        Some(b'C' | b'O' | b'L' | b'S' | b's' | b'Y' | b'M' | b'm' | b'Z' | b'W' | b'X' | b'U') => {
            "\r"
        }
        Some(b'V') => "V1013\r",
        Some(b'v') => "v1013\r",
        Some(b'N') => "NOMNI\r",
        Some(b'F') => "F00\r",
        Some(b't' | b'r') => "z\r",
        Some(b'T' | b'R') => "Z\r",
        Some(_) => "\x07",
    }
}
