//! The remote-sensor message: one sensor's detections of one frame, as a
//! sensor node publishes them and a fusing node takes them in. A hand-made
//! little-endian layout (docs/zenoh.md, "Detection message"), about 30 bytes
//! plus 21 per detection, so a frame costs a few hundred bytes at most.

use omnisurf_core::tracker::Detection;
use omnisurf_core::wire::Health;

/// The first two bytes of every message.
pub const MAGIC: [u8; 2] = *b"OD";
/// The layout this crate writes and reads; any other is dropped.
pub const VERSION: u8 = 1;
/// Longest sensor name carried (bytes of UTF-8).
pub const MAX_NAME: usize = 32;
/// Most detections in one message: a sensor's blobs and its lifted ones.
pub const MAX_DETECTIONS: usize =
    omnisurf_core::config::MAX_BLOBS + omnisurf_core::config::MAX_TRACKS;
/// Bytes of one detection.
pub const DETECTION_BYTES: usize = 21;
const HEADER_BYTES: usize = 2 + 1 + 1 + 1 + 1 + 8 + 4 + 8 + 1;

const TOUCHING: u8 = 1;
const LIFTED: u8 = 2;

/// One sensor's detections of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorFrame {
    /// The sensor's number in the calibration (`[[sensor]] id`).
    pub sensor: u8,
    /// The sensor node's name for it (the last chunk of its key), for logs.
    pub name: String,
    /// Counts up by one per message from this node; a receiver drops a
    /// message not newer than the last it took.
    pub seq: u64,
    /// The frame's index at the sensor.
    pub frame: u32,
    /// The frame's time stamp, µs, on the sensor's clock.
    pub t_us: u64,
    /// The source's health at the sensor.
    pub health: Health,
    /// Its detections, in surface and display coordinates, lifted ones last.
    pub detections: Vec<Detection>,
}

/// Why a message was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DecodeError {
    /// Fewer bytes than the layout needs.
    Short {
        /// Bytes needed so far.
        needed: usize,
        /// Bytes there are.
        got: usize,
    },
    /// Bytes left over after the last detection.
    Trailing(usize),
    /// Not a detection message at all.
    Magic([u8; 2]),
    /// A format version this build does not read.
    Version(u8),
    /// A health byte that is no health.
    Health(u8),
    /// A name longer than [`MAX_NAME`] or not UTF-8.
    Name,
    /// More detections than [`MAX_DETECTIONS`].
    Count(u8),
    /// A coordinate that is not a finite number (detection index).
    NotFinite(usize),
    /// Flag bits that mean nothing (detection index).
    Flags(usize),
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Short { needed, got } => write!(f, "{got} bytes, {needed} needed"),
            Self::Trailing(n) => write!(f, "{n} bytes after the last detection"),
            Self::Magic(m) => write!(f, "magic {m:02x?}, expected {MAGIC:02x?}"),
            Self::Version(v) => write!(f, "format version {v}, this build reads {VERSION}"),
            Self::Health(h) => write!(f, "health {h} is none of ok, lost, ended"),
            Self::Name => write!(f, "sensor name longer than {MAX_NAME} bytes or not UTF-8"),
            Self::Count(n) => write!(f, "{n} detections, at most {MAX_DETECTIONS}"),
            Self::NotFinite(k) => write!(f, "detection {k}: a coordinate is not finite"),
            Self::Flags(k) => write!(f, "detection {k}: unknown flag bits"),
        }
    }
}

impl std::error::Error for DecodeError {}

impl SensorFrame {
    /// The message's bytes. Names longer than [`MAX_NAME`] are cut (at a
    /// character boundary) and detections past [`MAX_DETECTIONS`] left out.
    pub fn encode(&self) -> Vec<u8> {
        let mut end = self.name.len().min(MAX_NAME);
        while !self.name.is_char_boundary(end) {
            end -= 1;
        }
        let name = &self.name[..end];
        let detections = &self.detections[..self.detections.len().min(MAX_DETECTIONS)];
        let mut out =
            Vec::with_capacity(HEADER_BYTES + name.len() + detections.len() * DETECTION_BYTES);
        out.extend_from_slice(&MAGIC);
        out.push(VERSION);
        out.push(self.sensor);
        out.push(self.health as u8);
        out.push(name.len() as u8);
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(&self.seq.to_le_bytes());
        out.extend_from_slice(&self.frame.to_le_bytes());
        out.extend_from_slice(&self.t_us.to_le_bytes());
        out.push(detections.len() as u8);
        for d in detections {
            for v in [d.u, d.v, d.x_mm, d.y_mm, d.height_mm] {
                out.extend_from_slice(&v.to_le_bytes());
            }
            let flags = if d.touching { TOUCHING } else { 0 } | if d.lifted { LIFTED } else { 0 };
            out.push(flags);
        }
        out
    }

    /// Reads a message; every detection gets the message's sensor number.
    pub fn decode(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut r = Reader { bytes, at: 0 };
        let magic = [r.u8()?, r.u8()?];
        if magic != MAGIC {
            return Err(DecodeError::Magic(magic));
        }
        let version = r.u8()?;
        if version != VERSION {
            return Err(DecodeError::Version(version));
        }
        let sensor = r.u8()?;
        let health = r.u8()?;
        let health = Health::from_u8(health).ok_or(DecodeError::Health(health))?;
        let len = usize::from(r.u8()?);
        if len > MAX_NAME {
            return Err(DecodeError::Name);
        }
        let name = std::str::from_utf8(r.take(len)?)
            .map_err(|_| DecodeError::Name)?
            .to_owned();
        let seq = u64::from_le_bytes(r.array()?);
        let frame = u32::from_le_bytes(r.array()?);
        let t_us = u64::from_le_bytes(r.array()?);
        let count = r.u8()?;
        if usize::from(count) > MAX_DETECTIONS {
            return Err(DecodeError::Count(count));
        }
        let mut detections = Vec::with_capacity(usize::from(count));
        for k in 0..usize::from(count) {
            let mut v = [0f32; 5];
            for x in &mut v {
                *x = f32::from_le_bytes(r.array()?);
            }
            if !v.iter().all(|x| x.is_finite()) {
                return Err(DecodeError::NotFinite(k));
            }
            let flags = r.u8()?;
            if flags & !(TOUCHING | LIFTED) != 0 {
                return Err(DecodeError::Flags(k));
            }
            let [u, v, x_mm, y_mm, height_mm] = v;
            detections.push(Detection {
                u,
                v,
                x_mm,
                y_mm,
                height_mm,
                touching: flags & TOUCHING != 0,
                lifted: flags & LIFTED != 0,
                sensor,
            });
        }
        if r.at != bytes.len() {
            return Err(DecodeError::Trailing(bytes.len() - r.at));
        }
        Ok(Self {
            sensor,
            name,
            seq,
            frame,
            t_us,
            health,
            detections,
        })
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        let end = self.at + n;
        let got = self.bytes.get(self.at..end).ok_or(DecodeError::Short {
            needed: end,
            got: self.bytes.len(),
        })?;
        self.at = end;
        Ok(got)
    }

    fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.array::<1>()?[0])
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N)?);
        Ok(out)
    }
}

/// Messages a receiver dropped, by reason (shown in the status).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Dropped {
    /// Did not decode (malformed, or another layout).
    pub malformed: u64,
    /// Of another format version.
    pub version: u64,
    /// From a sensor number the calibration does not give this source.
    pub unknown_sensor: u64,
    /// Not newer (by `seq`) than the last one taken.
    pub stale: u64,
}

impl Dropped {
    /// All of them.
    pub fn total(&self) -> u64 {
        self.malformed + self.version + self.unknown_sensor + self.stale
    }
}

/// What a fusing node keeps per remote sensor to judge its messages.
#[derive(Debug, Clone, Default)]
pub struct Gate {
    /// The last `seq` taken.
    last_seq: Option<u64>,
    /// What was dropped.
    pub dropped: Dropped,
}

impl Gate {
    /// Decodes `bytes` and takes the message if it is from `sensor` and newer
    /// than the last taken; otherwise counts why not and gives `None`.
    pub fn admit(&mut self, bytes: &[u8], sensor: u8) -> Option<SensorFrame> {
        let m = match SensorFrame::decode(bytes) {
            Ok(m) => m,
            Err(DecodeError::Version(_)) => {
                self.dropped.version += 1;
                return None;
            }
            Err(_) => {
                self.dropped.malformed += 1;
                return None;
            }
        };
        if m.sensor != sensor {
            self.dropped.unknown_sensor += 1;
            return None;
        }
        if self.last_seq.is_some_and(|last| m.seq <= last) {
            self.dropped.stale += 1;
            return None;
        }
        self.last_seq = Some(m.seq);
        Some(m)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn detection() -> impl Strategy<Value = Detection> {
        let c = -1e6f32..1e6f32;
        (
            (c.clone(), c.clone(), c.clone(), c.clone(), c),
            any::<bool>(),
            any::<bool>(),
        )
            .prop_map(
                |((u, v, x_mm, y_mm, height_mm), touching, lifted)| Detection {
                    u,
                    v,
                    x_mm,
                    y_mm,
                    height_mm,
                    touching,
                    lifted,
                    sensor: 0,
                },
            )
    }

    fn message() -> impl Strategy<Value = SensorFrame> {
        (
            any::<u8>(),
            "[a-z0-9_-]{0,32}",
            any::<u64>(),
            any::<u32>(),
            any::<u64>(),
            0u8..3,
            proptest::collection::vec(detection(), 0..=MAX_DETECTIONS),
        )
            .prop_map(|(sensor, name, seq, frame, t_us, health, mut detections)| {
                for d in &mut detections {
                    d.sensor = sensor;
                }
                SensorFrame {
                    sensor,
                    name,
                    seq,
                    frame,
                    t_us,
                    health: Health::from_u8(health).unwrap(),
                    detections,
                }
            })
    }

    proptest! {
        #[test]
        fn decode_of_encode_is_the_message(m in message()) {
            let bytes = m.encode();
            prop_assert_eq!(bytes.len(), HEADER_BYTES + m.name.len() + m.detections.len() * DETECTION_BYTES);
            prop_assert_eq!(SensorFrame::decode(&bytes), Ok(m));
        }

        #[test]
        fn every_cut_message_is_refused(m in message(), cut in 0usize..1000) {
            let bytes = m.encode();
            let cut = cut % bytes.len();
            prop_assert!(SensorFrame::decode(&bytes[..cut]).is_err());
        }
    }

    fn sample(seq: u64) -> SensorFrame {
        SensorFrame {
            sensor: 1,
            name: "left".into(),
            seq,
            frame: 7,
            t_us: 233_333,
            health: Health::Ok,
            detections: vec![Detection {
                u: 512.0,
                v: 300.5,
                x_mm: 120.25,
                y_mm: 80.0,
                height_mm: 2.5,
                touching: true,
                lifted: false,
                sensor: 1,
            }],
        }
    }

    #[test]
    fn the_layout_is_the_documented_one() {
        let bytes = sample(3).encode();
        assert_eq!(&bytes[..6], b"OD\x01\x01\x00\x04");
        assert_eq!(&bytes[6..10], b"left");
        assert_eq!(bytes[10..18], 3u64.to_le_bytes());
        assert_eq!(bytes[18..22], 7u32.to_le_bytes());
        assert_eq!(bytes[22..30], 233_333u64.to_le_bytes());
        assert_eq!(bytes[30], 1);
        assert_eq!(bytes[31..35], 512.0f32.to_le_bytes());
        assert_eq!(bytes[51], TOUCHING);
        assert_eq!(bytes.len(), 52);
    }

    #[test]
    fn bad_messages_name_what_is_wrong() {
        let good = sample(0).encode();
        let mut other = good.clone();
        other[2] = 2;
        assert_eq!(SensorFrame::decode(&other), Err(DecodeError::Version(2)));
        let mut health = good.clone();
        health[4] = 9;
        assert_eq!(SensorFrame::decode(&health), Err(DecodeError::Health(9)));
        let mut flags = good.clone();
        flags[51] = 4;
        assert_eq!(SensorFrame::decode(&flags), Err(DecodeError::Flags(0)));
        let mut nan = good.clone();
        nan[31..35].copy_from_slice(&f32::NAN.to_le_bytes());
        assert_eq!(SensorFrame::decode(&nan), Err(DecodeError::NotFinite(0)));
        let mut long = good.clone();
        long.push(0);
        assert_eq!(SensorFrame::decode(&long), Err(DecodeError::Trailing(1)));
        assert!(matches!(
            SensorFrame::decode(b"XD"),
            Err(DecodeError::Magic(_))
        ));
    }

    #[test]
    fn the_gate_drops_and_counts() {
        let mut gate = Gate::default();
        assert!(gate.admit(&sample(5).encode(), 1).is_some());
        assert!(gate.admit(&sample(5).encode(), 1).is_none());
        assert!(gate.admit(&sample(4).encode(), 1).is_none());
        assert!(gate.admit(&sample(6).encode(), 2).is_none());
        let mut v2 = sample(7).encode();
        v2[2] = 2;
        assert!(gate.admit(&v2, 1).is_none());
        assert!(gate.admit(b"garbage", 1).is_none());
        assert!(gate.admit(&sample(7).encode(), 1).is_some());
        assert_eq!(
            gate.dropped,
            Dropped {
                malformed: 1,
                version: 1,
                unknown_sensor: 1,
                stale: 2
            }
        );
    }
}
