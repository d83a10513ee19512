//! The CDR that ROS 2 puts on the wire: XCDR1 (plain CDR), little-endian,
//! behind the 4-byte encapsulation header `00 01 00 00`. Each primitive is
//! aligned to its size (at most 8) counted from the end of that header;
//! strings are a `u32` length that counts the closing NUL, then the bytes
//! and the NUL; sequences are a `u32` element count, then the elements.

/// The encapsulation header: CDR_LE, no options.
pub const HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Writes one message.
#[derive(Debug, Clone)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Default for Writer {
    fn default() -> Self {
        Self::new()
    }
}

impl Writer {
    /// An empty message: just the header.
    pub fn new() -> Self {
        let mut buf = Vec::with_capacity(256);
        buf.extend_from_slice(&HEADER);
        Self { buf }
    }

    fn align(&mut self, n: usize) {
        let pos = self.buf.len() - HEADER.len();
        let pad = (n - pos % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    /// `uint8`, `byte`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// `uint16`.
    pub fn u16(&mut self, v: u16) {
        self.align(2);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// `float32`.
    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// `string`: its length with the NUL, its bytes, the NUL.
    pub fn string(&mut self, s: &str) {
        self.len(s.len() + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    /// A sequence's element count (saturating at `u32::MAX`, which no
    /// message of this crate comes near).
    pub fn len(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }
    /// The encoded message.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads a message back (the tests' decode-back).
#[cfg(test)]
pub mod read {
    use super::HEADER;

    /// What is wrong with a message.
    #[derive(Debug, PartialEq, Eq)]
    pub enum ReadError {
        /// Not the CDR_LE header.
        Header,
        /// It ends before the value at this offset.
        Short(usize),
        /// A string without its NUL or not UTF-8.
        BadString(usize),
    }

    /// A cursor over one message.
    pub struct Reader<'a> {
        data: &'a [u8],
        pos: usize,
    }

    impl<'a> Reader<'a> {
        /// Checks the header.
        pub fn new(bytes: &'a [u8]) -> Result<Self, ReadError> {
            match bytes.split_at_checked(HEADER.len()) {
                Some((h, data)) if h == HEADER => Ok(Self { data, pos: 0 }),
                _ => Err(ReadError::Header),
            }
        }
        /// Takes `n` bytes after aligning to `align`.
        pub fn take(&mut self, n: usize, align: usize) -> Result<&'a [u8], ReadError> {
            self.pos += (align - self.pos % align) % align;
            let s = self
                .data
                .get(self.pos..self.pos + n)
                .ok_or(ReadError::Short(self.pos))?;
            self.pos += n;
            Ok(s)
        }
        /// A `u32`.
        pub fn u32(&mut self) -> Result<u32, ReadError> {
            let b = self.take(4, 4)?;
            Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        }
        /// A string.
        pub fn string(&mut self) -> Result<String, ReadError> {
            let n = self.u32()? as usize;
            let at = self.pos;
            let b = self.take(n, 1)?;
            match b.split_last() {
                Some((0, s)) => String::from_utf8(s.to_vec()).map_err(|_| ReadError::BadString(at)),
                _ => Err(ReadError::BadString(at)),
            }
        }
        /// Whether every byte was read.
        pub fn done(&self) -> bool {
            self.pos == self.data.len()
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::read::{ReadError, Reader};
    use super::*;

    #[test]
    fn alignment_counts_from_after_the_header() {
        let mut w = Writer::new();
        w.u8(7);
        w.u16(0x0102);
        w.u8(9);
        w.u32(0xAABBCCDD);
        w.string("hi");
        w.f32(1.5);
        let b = w.finish();
        assert_eq!(
            b,
            [
                0, 1, 0, 0, // header
                7, 0, 2, 1, // u8, pad, u16
                9, 0, 0, 0, // u8, pad to 4
                0xDD, 0xCC, 0xBB, 0xAA, // u32
                3, 0, 0, 0, b'h', b'i', 0, 0, // "hi", its NUL, pad
                0, 0, 0xC0, 0x3F, // 1.5f32
            ]
            .as_slice()
        );
        let mut r = Reader::new(&b).unwrap();
        assert_eq!(r.take(1, 1).unwrap(), [7]);
        assert_eq!(r.take(2, 2).unwrap(), [2, 1]);
        r.take(1, 1).unwrap();
        assert_eq!(r.u32().unwrap(), 0xAABBCCDD);
        assert_eq!(r.string().unwrap(), "hi");
        assert_eq!(r.take(4, 4).unwrap(), 1.5f32.to_le_bytes());
        assert!(r.done());
        assert_eq!(r.u32(), Err(ReadError::Short(24)));
        assert!(Reader::new(&[0, 0, 0, 0]).is_err());
    }

    #[test]
    fn an_empty_string_is_its_nul() {
        let mut w = Writer::new();
        w.string("");
        assert_eq!(w.finish(), [0, 1, 0, 0, 1, 0, 0, 0, 0]);
    }
}
