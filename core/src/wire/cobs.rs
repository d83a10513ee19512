//! Consistent Overhead Byte Stuffing (Cheshire & Baker, 1999).
//!
//! COBS removes every zero byte from a frame, so that a single `0x00` can
//! delimit frames on a byte stream (a serial line). The overhead is one byte
//! per started 254 bytes of input, plus one.
//!
//! Both functions work on caller-supplied buffers, never allocate and never
//! panic: a destination that is too small is an error, as is malformed input.
//! The encoded form does not include the trailing `0x00` delimiter; the
//! caller writes it (see [`super::encode_frame`]).

/// Why COBS encoding or decoding failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CobsError {
    /// The destination buffer is too small.
    BufferTooSmall,
    /// The input contains a zero byte (not allowed in an encoded frame).
    ZeroInInput,
    /// A code byte points past the end of the input.
    Truncated,
}

impl core::fmt::Display for CobsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::BufferTooSmall => "COBS: destination buffer too small",
            Self::ZeroInInput => "COBS: zero byte inside an encoded frame",
            Self::Truncated => "COBS: code byte runs past the end of the frame",
        })
    }
}

impl core::error::Error for CobsError {}

/// The largest encoded length of `n` input bytes (without the delimiter).
pub const fn max_encoded_len(n: usize) -> usize {
    n + n / 254 + 1
}

/// Encodes `src` into `dst`; returns the number of bytes written. The output
/// contains no zero byte.
pub fn encode(src: &[u8], dst: &mut [u8]) -> Result<usize, CobsError> {
    let mut code_at = 0usize; // where the current block's code byte goes
    let mut out = 1usize; // next output position
    let mut code: u8 = 1;
    for &b in src {
        if b == 0 {
            put(dst, code_at, code)?;
            code_at = out;
            out += 1;
            code = 1;
        } else {
            put(dst, out, b)?;
            out += 1;
            code += 1;
            if code == 0xFF {
                put(dst, code_at, code)?;
                code_at = out;
                out += 1;
                code = 1;
            }
        }
    }
    put(dst, code_at, code)?;
    Ok(out)
}

/// Decodes one encoded frame `src` (without its delimiter) into `dst`;
/// returns the number of bytes written.
pub fn decode(src: &[u8], dst: &mut [u8]) -> Result<usize, CobsError> {
    let mut i = 0usize;
    let mut out = 0usize;
    while let Some(&code) = src.get(i) {
        if code == 0 {
            return Err(CobsError::ZeroInInput);
        }
        i += 1;
        let run = usize::from(code) - 1;
        let block = src.get(i..i + run).ok_or(CobsError::Truncated)?;
        if block.contains(&0) {
            return Err(CobsError::ZeroInInput);
        }
        dst.get_mut(out..out + run)
            .ok_or(CobsError::BufferTooSmall)?
            .copy_from_slice(block);
        out += run;
        i += run;
        // A block shorter than 254 bytes stands for "data, then a zero",
        // except at the very end of the frame.
        if code != 0xFF && i < src.len() {
            put(dst, out, 0)?;
            out += 1;
        }
    }
    Ok(out)
}

fn put(dst: &mut [u8], at: usize, b: u8) -> Result<(), CobsError> {
    *dst.get_mut(at).ok_or(CobsError::BufferTooSmall)? = b;
    Ok(())
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn roundtrip(data: &[u8]) {
        let mut enc = [0u8; 1200];
        let n = encode(data, &mut enc).unwrap();
        assert!(n <= max_encoded_len(data.len()));
        assert!(!enc[..n].contains(&0));
        let mut dec = [0u8; 1200];
        let m = decode(&enc[..n], &mut dec).unwrap();
        assert_eq!(&dec[..m], data);
    }

    #[test]
    fn known_vectors() {
        // From the Wikipedia article on COBS.
        let cases: &[(&[u8], &[u8])] = &[
            (&[0x00], &[0x01, 0x01]),
            (&[0x00, 0x00], &[0x01, 0x01, 0x01]),
            (&[0x00, 0x11, 0x00], &[0x01, 0x02, 0x11, 0x01]),
            (&[0x11, 0x22, 0x00, 0x33], &[0x03, 0x11, 0x22, 0x02, 0x33]),
            (&[0x11, 0x22, 0x33, 0x44], &[0x05, 0x11, 0x22, 0x33, 0x44]),
            (&[0x11, 0x00, 0x00, 0x00], &[0x02, 0x11, 0x01, 0x01, 0x01]),
            (&[], &[0x01]),
        ];
        for (raw, coded) in cases {
            let mut enc = [0u8; 16];
            let n = encode(raw, &mut enc).unwrap();
            assert_eq!(&enc[..n], *coded, "encoding {raw:02x?}");
            roundtrip(raw);
        }
        let long: [u8; 254] = core::array::from_fn(|i| (i % 255 + 1) as u8);
        roundtrip(&long);
        let mut enc = [0u8; 300];
        let n = encode(&long, &mut enc).unwrap();
        assert_eq!(enc[0], 0xFF);
        assert_eq!(n, 256);
    }

    #[test]
    fn small_buffers_are_errors() {
        let mut enc = [0u8; 3];
        assert_eq!(encode(&[1, 2, 3], &mut enc), Err(CobsError::BufferTooSmall));
        let mut dec = [0u8; 1];
        assert_eq!(decode(&[3, 1, 2], &mut dec), Err(CobsError::BufferTooSmall));
        assert_eq!(decode(&[5, 1, 2], &mut dec), Err(CobsError::Truncated));
        assert_eq!(decode(&[2, 0], &mut dec), Err(CobsError::ZeroInInput));
    }

    proptest! {
        #[test]
        fn encode_decode_roundtrip(data in proptest::collection::vec(any::<u8>(), 0..1000)) {
            roundtrip(&data);
        }

        #[test]
        fn decode_never_panics(data in proptest::collection::vec(any::<u8>(), 0..600),
                               cap in 0usize..700) {
            let mut dst = [0u8; 700];
            let _ = decode(&data, &mut dst[..cap]);
            let mut enc = [0u8; 700];
            let _ = encode(&data, &mut enc[..cap]);
        }
    }
}
