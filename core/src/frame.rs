//! A depth image borrowed from whoever filled it (a driver's buffer, a
//! decoded PNG, a DMA line buffer), validated once so that every later read
//! is in bounds.

/// Why a frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FrameError {
    /// Width or height is zero.
    Empty,
    /// The stride (pixels per row in the buffer) is smaller than the width.
    StrideTooSmall,
    /// The buffer holds fewer pixels than `stride * (height - 1) + width`.
    TooShort,
    /// The depth unit is not a finite positive number of millimetres.
    BadDepthUnit,
    /// The frame's size differs from the calibrated camera's.
    WrongSize,
}

impl core::fmt::Display for FrameError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Empty => "frame has zero width or height",
            Self::StrideTooSmall => "frame stride is smaller than its width",
            Self::TooShort => "frame buffer is shorter than stride x height",
            Self::BadDepthUnit => "depth unit must be a finite positive number of millimetres",
            Self::WrongSize => "frame size differs from the calibrated camera's",
        })
    }
}

impl core::error::Error for FrameError {}

/// A 16-bit depth image: `0` means "no reading".
#[derive(Debug, Clone, Copy)]
pub struct DepthFrame<'a> {
    pixels: &'a [u16],
    width: u16,
    height: u16,
    stride: usize,
    depth_unit_mm: f32,
}

impl<'a> DepthFrame<'a> {
    /// Wraps `pixels` (row-major, `stride` pixels from one row to the next).
    pub fn new_checked(
        pixels: &'a [u16],
        width: u16,
        height: u16,
        stride: usize,
        depth_unit_mm: f32,
    ) -> Result<Self, FrameError> {
        if width == 0 || height == 0 {
            return Err(FrameError::Empty);
        }
        if stride < usize::from(width) {
            return Err(FrameError::StrideTooSmall);
        }
        let needed = stride
            .checked_mul(usize::from(height) - 1)
            .and_then(|n| n.checked_add(usize::from(width)))
            .ok_or(FrameError::TooShort)?;
        if pixels.len() < needed {
            return Err(FrameError::TooShort);
        }
        if !(depth_unit_mm.is_finite() && depth_unit_mm > 0.0) {
            return Err(FrameError::BadDepthUnit);
        }
        Ok(Self {
            pixels,
            width,
            height,
            stride,
            depth_unit_mm,
        })
    }

    /// Image width in pixels.
    pub fn width(&self) -> u16 {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> u16 {
        self.height
    }

    /// Millimetres per depth count.
    pub fn depth_unit_mm(&self) -> f32 {
        self.depth_unit_mm
    }

    /// The raw depth count at (x, y); `0` outside the image or without a reading.
    #[inline]
    pub fn raw(&self, x: u16, y: u16) -> u16 {
        if x >= self.width || y >= self.height {
            return 0;
        }
        let i = usize::from(y) * self.stride + usize::from(x);
        self.pixels.get(i).copied().unwrap_or(0)
    }

    /// One image row as a slice of `width` pixels, or `None` past the last row.
    #[inline]
    pub fn row(&self, y: u16) -> Option<&'a [u16]> {
        if y >= self.height {
            return None;
        }
        let start = usize::from(y) * self.stride;
        self.pixels.get(start..start + usize::from(self.width))
    }

    /// Depth in millimetres at (x, y), or `None` without a reading.
    pub fn depth_mm(&self, x: u16, y: u16) -> Option<f32> {
        match self.raw(x, y) {
            0 => None,
            d => Some(f32::from(d) * self.depth_unit_mm),
        }
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn reads_within_stride() {
        let px = [1u16, 2, 99, 3, 4, 99];
        let f = DepthFrame::new_checked(&px, 2, 2, 3, 1.0).unwrap_or_else(|_| unreachable!());
        assert_eq!(f.raw(1, 1), 4);
        assert_eq!(f.row(1), Some(&[3u16, 4][..]));
        assert_eq!(f.raw(2, 0), 0, "outside the width reads as no reading");
        assert_eq!(f.depth_mm(0, 0), Some(1.0));
    }

    #[test]
    fn last_row_may_omit_its_padding() {
        let px = [1u16, 2, 99, 3, 4];
        assert!(DepthFrame::new_checked(&px, 2, 2, 3, 1.0).is_ok());
    }

    #[test]
    fn refuses_bad_shapes() {
        let px = [0u16; 6];
        assert_eq!(
            DepthFrame::new_checked(&px, 0, 2, 3, 1.0).err(),
            Some(FrameError::Empty)
        );
        assert_eq!(
            DepthFrame::new_checked(&px, 3, 2, 2, 1.0).err(),
            Some(FrameError::StrideTooSmall)
        );
        assert_eq!(
            DepthFrame::new_checked(&px, 3, 3, 3, 1.0).err(),
            Some(FrameError::TooShort)
        );
        assert_eq!(
            DepthFrame::new_checked(&px, 3, 2, 3, 0.0).err(),
            Some(FrameError::BadDepthUnit)
        );
        assert_eq!(
            DepthFrame::new_checked(&px, 3, 2, usize::MAX, 1.0).err(),
            Some(FrameError::TooShort),
            "stride overflow is an error, not a wrap-around"
        );
    }
}
