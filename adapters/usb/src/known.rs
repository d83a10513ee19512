//! Depth cameras (and their helper devices) by USB vendor and product id,
//! and which omnisurf source reads each. Every id is taken from a public
//! source named beside it; ids that could not be confirmed are left out.

/// How omnisurf reads a device.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reader {
    /// Through the OpenNI2 runtime: `--source openni2:URI`.
    OpenNi2,
    /// As a UVC depth camera through the kernel: `--source v4l2:/dev/videoN`.
    V4l2,
    /// Not a camera: the control device of one (Kinect v1 motor: tilt,
    /// LED, accelerometer through [`crate::kinect`]).
    Control,
    /// Not readable by omnisurf yet; the text says what would read it.
    Unsupported(&'static str),
}

impl Reader {
    /// What to tell the user.
    pub fn advice(&self) -> String {
        match self {
            Self::OpenNi2 => "use --source openni2:URI (omnisurf devices lists the URI)".into(),
            Self::V4l2 => "use --source v4l2:/dev/videoN,format=Z16 with its camera file".into(),
            Self::Control => "control device: tilt, LED and accelerometer".into(),
            Self::Unsupported(why) => format!("not supported: {why}"),
        }
    }
}

/// One known device.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KnownDevice {
    /// USB vendor id.
    pub vendor_id: u16,
    /// USB product id.
    pub product_id: u16,
    /// What it is.
    pub name: &'static str,
    /// How omnisurf reads it.
    pub reader: Reader,
}

const fn known(vendor_id: u16, product_id: u16, name: &'static str, reader: Reader) -> KnownDevice {
    KnownDevice {
        vendor_id,
        product_id,
        name,
        reader,
    }
}

/// Microsoft.
pub const VID_MICROSOFT: u16 = 0x045e;
/// PrimeSense (Asus Xtion, Carmine).
pub const VID_PRIMESENSE: u16 = 0x1d27;
/// Intel (RealSense).
pub const VID_INTEL: u16 = 0x8086;
/// Orbbec.
pub const VID_ORBBEC: u16 = 0x2bc5;
/// Kinect v1 camera.
pub const PID_KINECT_V1_CAMERA: u16 = 0x02ae;
/// Kinect v1 motor (tilt, LED, accelerometer).
pub const PID_KINECT_V1_MOTOR: u16 = 0x02b0;
/// Kinect v1 audio.
pub const PID_KINECT_V1_AUDIO: u16 = 0x02ad;

const KINECT2: &str = "needs libfreenect2 (Kinect v2 is not UVC depth)";
const AZURE: &str = "needs the Azure Kinect Sensor SDK";

/// The table.
pub const KNOWN: &[KnownDevice] = &[
    // libfreenect, src/freenect_internal.h: VID_MICROSOFT 0x45e,
    // PID_NUI_AUDIO 0x02ad, PID_NUI_CAMERA 0x02ae, PID_NUI_MOTOR 0x02b0,
    // PID_K4W_CAMERA 0x02bf (Kinect for Windows). OpenNI2 reads a Kinect v1
    // through libfreenect's OpenNI2 driver (see README, Live sources).
    known(
        VID_MICROSOFT,
        PID_KINECT_V1_CAMERA,
        "Microsoft Kinect v1 (Xbox 360) camera",
        Reader::OpenNi2,
    ),
    known(
        VID_MICROSOFT,
        PID_KINECT_V1_MOTOR,
        "Microsoft Kinect v1 motor",
        Reader::Control,
    ),
    known(
        VID_MICROSOFT,
        PID_KINECT_V1_AUDIO,
        "Microsoft Kinect v1 audio",
        Reader::Unsupported("audio only"),
    ),
    known(
        VID_MICROSOFT,
        0x02bf,
        "Microsoft Kinect for Windows v1 camera",
        Reader::OpenNi2,
    ),
    // libfreenect2, include/libfreenect2/libfreenect2.hpp: VendorId 0x045E,
    // ProductId 0x02D8, ProductIdPreview 0x02C4.
    known(
        VID_MICROSOFT,
        0x02d8,
        "Microsoft Kinect v2",
        Reader::Unsupported(KINECT2),
    ),
    known(
        VID_MICROSOFT,
        0x02c4,
        "Microsoft Kinect v2 (preview)",
        Reader::Unsupported(KINECT2),
    ),
    // Azure-Kinect-Sensor-SDK, src/usbcommand: K4A_MSFT_VID 0x045E,
    // K4A_DEPTH_PID 0x097C, K4A_RGB_PID 0x097D.
    known(
        VID_MICROSOFT,
        0x097c,
        "Microsoft Azure Kinect depth",
        Reader::Unsupported(AZURE),
    ),
    known(
        VID_MICROSOFT,
        0x097d,
        "Microsoft Azure Kinect colour",
        Reader::Unsupported(AZURE),
    ),
    // OpenNI2, Source/Drivers/PS1080/Sensor/XnDeviceEnumeration.cpp
    // (supported products 0x1D27: 0x0500, 0x0600, 0x0601, 0x0609).
    known(VID_PRIMESENSE, 0x0500, "PrimeSense sensor", Reader::OpenNi2),
    known(
        VID_PRIMESENSE,
        0x0600,
        "Asus Xtion / PrimeSense Carmine",
        Reader::OpenNi2,
    ),
    known(
        VID_PRIMESENSE,
        0x0601,
        "Asus Xtion Pro Live / PrimeSense Carmine",
        Reader::OpenNi2,
    ),
    known(VID_PRIMESENSE, 0x0609, "PrimeSense sensor", Reader::OpenNi2),
    // Orbbec's OpenNI2 PS1080 driver lists 0x2BC5: 0x0401..0x0404 (Astra family).
    known(VID_ORBBEC, 0x0401, "Orbbec Astra", Reader::OpenNi2),
    known(VID_ORBBEC, 0x0402, "Orbbec Astra", Reader::OpenNi2),
    known(VID_ORBBEC, 0x0403, "Orbbec Astra", Reader::OpenNi2),
    known(VID_ORBBEC, 0x0404, "Orbbec Astra", Reader::OpenNi2),
    // librealsense, src/ds/ds-private.h (RS4xx product ids).
    known(VID_INTEL, 0x0ad1, "Intel RealSense D400", Reader::V4l2),
    known(VID_INTEL, 0x0ad2, "Intel RealSense D410", Reader::V4l2),
    known(VID_INTEL, 0x0ad3, "Intel RealSense D415", Reader::V4l2),
    known(VID_INTEL, 0x0ad4, "Intel RealSense D430", Reader::V4l2),
    known(VID_INTEL, 0x0af6, "Intel RealSense D420", Reader::V4l2),
    known(VID_INTEL, 0x0b07, "Intel RealSense D435", Reader::V4l2),
    known(VID_INTEL, 0x0b3a, "Intel RealSense D435i", Reader::V4l2),
    known(VID_INTEL, 0x0b5b, "Intel RealSense D405", Reader::V4l2),
    known(VID_INTEL, 0x0b5c, "Intel RealSense D455", Reader::V4l2),
    // librealsense, src/l500/l500-private.h: L500_PID 0x0b0d, L515_PID 0x0b3d.
    known(VID_INTEL, 0x0b0d, "Intel RealSense L500", Reader::V4l2),
    known(VID_INTEL, 0x0b3d, "Intel RealSense L515", Reader::V4l2),
];

/// The known device with these ids, if any.
pub fn identify(vendor_id: u16, product_id: u16) -> Option<&'static KnownDevice> {
    KNOWN
        .iter()
        .find(|k| k.vendor_id == vendor_id && k.product_id == product_id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_has_no_duplicates_and_finds_what_it_holds() {
        for (i, a) in KNOWN.iter().enumerate() {
            assert!(
                KNOWN
                    .iter()
                    .skip(i + 1)
                    .all(|b| (a.vendor_id, a.product_id) != (b.vendor_id, b.product_id)),
                "{a:?} twice"
            );
            assert_eq!(identify(a.vendor_id, a.product_id), Some(a));
        }
        assert_eq!(
            identify(VID_MICROSOFT, PID_KINECT_V1_MOTOR).map(|k| k.reader),
            Some(Reader::Control)
        );
        assert_eq!(
            identify(VID_INTEL, 0x0b07).map(|k| k.reader),
            Some(Reader::V4l2)
        );
        assert_eq!(identify(0x1234, 0x5678), None);
        assert!(Reader::Unsupported(KINECT2)
            .advice()
            .contains("libfreenect2"));
    }
}
