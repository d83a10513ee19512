//! Kinect v1 motor device (045e:02b0): tilt motor, LED and accelerometer,
//! all through vendor control transfers. The messages are plain values
//! ([`ControlRequest`]) so that they can be checked byte for byte without
//! a Kinect; [`KinectMotor`] sends them.
//!
//! Protocol as libfreenect implements it (src/tilt.c): set tilt
//! `0x40, 0x31, value = 2 x degrees, index 0`, no data, within ±31°;
//! set LED `0x40, 0x06, value = LED option, index 0`, no data; read state
//! `0xC0, 0x32, 0, 0`, 10 bytes: accelerometer x, y, z as big-endian i16
//! at bytes 2..8 (819 counts per g), tilt angle in half degrees (i8) at
//! byte 8, motor status at byte 9.

use std::time::Duration;

use rusb::UsbContext;

use crate::known::{PID_KINECT_V1_MOTOR, VID_MICROSOFT};

/// A control transfer's setup fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControlRequest {
    /// bmRequestType: direction, type (vendor), recipient (device).
    pub request_type: u8,
    /// bRequest.
    pub request: u8,
    /// wValue.
    pub value: u16,
    /// wIndex.
    pub index: u16,
    /// wLength: bytes of data in the data stage.
    pub length: u16,
}

impl ControlRequest {
    /// The 8-byte SETUP packet as it goes on the wire (little-endian words).
    pub fn setup_packet(&self) -> [u8; 8] {
        let [v0, v1] = self.value.to_le_bytes();
        let [i0, i1] = self.index.to_le_bytes();
        let [l0, l1] = self.length.to_le_bytes();
        [self.request_type, self.request, v0, v1, i0, i1, l0, l1]
    }
}

/// Host-to-device, vendor, device.
const VENDOR_OUT: u8 = 0x40;
/// Device-to-host, vendor, device.
const VENDOR_IN: u8 = 0xc0;
/// The motor's mechanical range, degrees either way.
pub const MAX_TILT_DEG: f32 = 31.0;
/// Accelerometer counts per g (Kionix KXSD9, as libfreenect uses).
pub const COUNTS_PER_G: f32 = 819.0;
/// Bytes of the state reply.
pub const STATE_LEN: usize = 10;

/// Asks the motor for `degrees` of tilt (clamped to ±31°; the motor
/// takes half-degree steps).
pub fn set_tilt(degrees: f32) -> ControlRequest {
    let clamped = if degrees.is_finite() {
        degrees.clamp(-MAX_TILT_DEG, MAX_TILT_DEG)
    } else {
        0.0
    };
    let half_degrees = (clamped * 2.0).round() as i16;
    ControlRequest {
        request_type: VENDOR_OUT,
        request: 0x31,
        value: half_degrees as u16,
        index: 0,
        length: 0,
    }
}

/// The LED's states.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum Led {
    /// Off.
    Off = 0,
    /// Green.
    Green = 1,
    /// Red.
    Red = 2,
    /// Yellow.
    Yellow = 3,
    /// Blinking green.
    BlinkGreen = 4,
    /// Blinking red and yellow.
    BlinkRedYellow = 6,
}

/// Sets the LED.
pub fn set_led(led: Led) -> ControlRequest {
    ControlRequest {
        request_type: VENDOR_OUT,
        request: 0x06,
        value: led as u16,
        index: 0,
        length: 0,
    }
}

/// Reads accelerometer, tilt angle and motor status.
pub fn read_state() -> ControlRequest {
    ControlRequest {
        request_type: VENDOR_IN,
        request: 0x32,
        value: 0,
        index: 0,
        length: STATE_LEN as u16,
    }
}

/// What the motor is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotorStatus {
    /// Standing still.
    Stopped,
    /// At the end of its range.
    Limit,
    /// Moving.
    Moving,
    /// A code libfreenect does not name.
    Other(u8),
}

/// The motor device's state reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MotorState {
    /// Raw accelerometer x, y, z (counts; [`COUNTS_PER_G`] per g).
    pub accel: [i16; 3],
    /// The motor's tilt, half degrees (`-128` while it cannot tell).
    pub tilt_half_deg: i8,
    /// Motor status.
    pub status: MotorStatus,
}

/// A state reply of the wrong length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BadStateReply {
    /// Bytes received.
    pub len: usize,
}

impl std::fmt::Display for BadStateReply {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Kinect state reply has {} bytes, expected {STATE_LEN}",
            self.len
        )
    }
}

impl std::error::Error for BadStateReply {}

/// Decodes a state reply.
pub fn parse_state(reply: &[u8]) -> Result<MotorState, BadStateReply> {
    let bytes: &[u8; STATE_LEN] = reply
        .try_into()
        .map_err(|_| BadStateReply { len: reply.len() })?;
    let [_, _, x0, x1, y0, y1, z0, z1, tilt, status] = *bytes;
    Ok(MotorState {
        accel: [
            i16::from_be_bytes([x0, x1]),
            i16::from_be_bytes([y0, y1]),
            i16::from_be_bytes([z0, z1]),
        ],
        tilt_half_deg: tilt as i8,
        status: match status {
            0 => MotorStatus::Stopped,
            1 => MotorStatus::Limit,
            4 => MotorStatus::Moving,
            other => MotorStatus::Other(other),
        },
    })
}

impl MotorState {
    /// The motor's tilt in degrees.
    pub fn tilt_deg(&self) -> f32 {
        f32::from(self.tilt_half_deg) / 2.0
    }

    /// Acceleration in g along x, y, z.
    pub fn accel_g(&self) -> [f32; 3] {
        self.accel.map(|c| f32::from(c) / COUNTS_PER_G)
    }
}

/// The camera's tilt against gravity, from an accelerometer reading at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tilt {
    /// Rotation about the x axis (the camera nodding), degrees: 0 when the
    /// reading lies along +y, positive as it leans toward +z.
    pub pitch_deg: f32,
    /// Rotation about the z axis (the camera rolling), degrees: positive
    /// as the reading leans toward +x.
    pub roll_deg: f32,
    /// The reading's direction as a unit vector in the sensor's axes: the
    /// vertical, which the lateral calibration can take as a prior for the
    /// normal of a level table.
    pub vertical: [f32; 3],
    /// Magnitude in g; far from 1 means the camera was moving.
    pub magnitude_g: f32,
}

/// Tilt against gravity from raw accelerometer counts; `None` for a zero
/// reading. A Kinect standing level reads about +1 g along y.
pub fn tilt_against_gravity(accel: [i16; 3]) -> Option<Tilt> {
    let [x, y, z] = accel.map(|c| f32::from(c) / COUNTS_PER_G);
    let norm = (x * x + y * y + z * z).sqrt();
    if norm.is_nan() || norm <= 1e-3 {
        return None;
    }
    Some(Tilt {
        pitch_deg: z.atan2(y).to_degrees(),
        roll_deg: x.atan2(y).to_degrees(),
        vertical: [x / norm, y / norm, z / norm],
        magnitude_g: norm,
    })
}

/// An open Kinect v1 motor device.
pub struct KinectMotor {
    handle: rusb::DeviceHandle<rusb::Context>,
}

const TIMEOUT: Duration = Duration::from_millis(500);

impl KinectMotor {
    /// Opens the first Kinect v1 motor device on `context`.
    pub fn open(context: &rusb::Context) -> Result<Self, rusb::Error> {
        let handle = context
            .open_device_with_vid_pid(VID_MICROSOFT, PID_KINECT_V1_MOTOR)
            .ok_or(rusb::Error::NoDevice)?;
        Ok(Self { handle })
    }

    fn send(&self, r: ControlRequest) -> Result<(), rusb::Error> {
        self.handle
            .write_control(r.request_type, r.request, r.value, r.index, &[], TIMEOUT)
            .map(|_| ())
    }

    /// Tilts the camera (±31°).
    pub fn set_tilt(&self, degrees: f32) -> Result<(), rusb::Error> {
        self.send(set_tilt(degrees))
    }

    /// Sets the LED.
    pub fn set_led(&self, led: Led) -> Result<(), rusb::Error> {
        self.send(set_led(led))
    }

    /// Reads accelerometer, tilt and motor status.
    pub fn state(&self) -> Result<MotorState, rusb::Error> {
        let r = read_state();
        let mut buf = [0u8; STATE_LEN];
        let n = self.handle.read_control(
            r.request_type,
            r.request,
            r.value,
            r.index,
            &mut buf,
            TIMEOUT,
        )?;
        parse_state(buf.get(..n).unwrap_or(&[])).map_err(|_| rusb::Error::Io)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn tilt_messages_byte_for_byte() {
        // +15°: 30 half degrees.
        assert_eq!(
            set_tilt(15.0).setup_packet(),
            [0x40, 0x31, 0x1e, 0x00, 0, 0, 0, 0]
        );
        // -20°: -40 = 0xffd8 as a 16-bit word, little-endian.
        assert_eq!(
            set_tilt(-20.0).setup_packet(),
            [0x40, 0x31, 0xd8, 0xff, 0, 0, 0, 0]
        );
        // Out of range is clamped to ±31° (62 = 0x3e).
        assert_eq!(
            set_tilt(45.0).setup_packet(),
            [0x40, 0x31, 0x3e, 0x00, 0, 0, 0, 0]
        );
        assert_eq!(
            set_tilt(-90.0).setup_packet(),
            [0x40, 0x31, 0xc2, 0xff, 0, 0, 0, 0]
        );
        // Half degrees are kept; NaN means level.
        assert_eq!(set_tilt(0.5).value, 1);
        assert_eq!(set_tilt(f32::NAN).value, 0);
    }

    #[test]
    fn led_messages_byte_for_byte() {
        assert_eq!(
            set_led(Led::Off).setup_packet(),
            [0x40, 0x06, 0, 0, 0, 0, 0, 0]
        );
        assert_eq!(
            set_led(Led::Green).setup_packet(),
            [0x40, 0x06, 1, 0, 0, 0, 0, 0]
        );
        assert_eq!(
            set_led(Led::Yellow).setup_packet(),
            [0x40, 0x06, 3, 0, 0, 0, 0, 0]
        );
        assert_eq!(
            set_led(Led::BlinkRedYellow).setup_packet(),
            [0x40, 0x06, 6, 0, 0, 0, 0, 0]
        );
    }

    #[test]
    fn state_request_and_reply() {
        assert_eq!(read_state().setup_packet(), [0xc0, 0x32, 0, 0, 0, 0, 10, 0]);
        // x = -12, y = 819 (1 g), z = 0x0150 = 336; tilt 0xf6 = -10 half
        // degrees; status 4 = moving.
        let reply = [0, 0, 0xff, 0xf4, 0x03, 0x33, 0x01, 0x50, 0xf6, 0x04];
        let state = parse_state(&reply).unwrap();
        assert_eq!(state.accel, [-12, 819, 336]);
        assert_eq!(state.tilt_half_deg, -10);
        assert_eq!(state.tilt_deg(), -5.0);
        assert_eq!(state.status, MotorStatus::Moving);
        assert!((state.accel_g()[1] - 1.0).abs() < 1e-6);
        assert_eq!(parse_state(&reply[..9]), Err(BadStateReply { len: 9 }));
        assert_eq!(parse_state(&[0; 10]).unwrap().status, MotorStatus::Stopped);
    }

    #[test]
    fn tilt_against_gravity_from_the_accelerometer() {
        let level = tilt_against_gravity([0, 819, 0]).unwrap();
        assert_eq!((level.pitch_deg, level.roll_deg), (0.0, 0.0));
        assert_eq!(level.vertical, [0.0, 1.0, 0.0]);
        assert!((level.magnitude_g - 1.0).abs() < 1e-6);
        let nodded = tilt_against_gravity([0, 579, 579]).unwrap();
        assert!((nodded.pitch_deg - 45.0).abs() < 1e-3, "{nodded:?}");
        assert!(nodded.roll_deg.abs() < 1e-3);
        let rolled = tilt_against_gravity([-473, 819, 0]).unwrap();
        assert!((rolled.roll_deg + 30.0).abs() < 0.1, "{rolled:?}");
        assert_eq!(tilt_against_gravity([0, 0, 0]), None);
    }
}
