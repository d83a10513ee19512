//! The frame input, shaped like a real camera's: a driver that owns the
//! frame buffer the camera's DMA writes, and hands each filled frame to the
//! core through [`DepthSource`].
//!
//! Here the "DMA" is the fixture in flash: each frame's zone rows, deflated.
//! `next_frame` inflates them into a staging buffer (the camera link) and
//! copies them into the zone rows of the full-size frame buffer; rows
//! outside the zone are never written (they stay 0, "no reading"), as a
//! camera interface programmed to transfer only the zone's lines would leave
//! them. Porting to a real board means replacing `fill` with the DMA driver.

use miniz_oxide::inflate::core::inflate_flags::{
    TINFL_FLAG_PARSE_ZLIB_HEADER, TINFL_FLAG_USING_NON_WRAPPING_OUTPUT_BUF,
};
use miniz_oxide::inflate::core::{decompress, DecompressorOxide};
use miniz_oxide::inflate::TINFLStatus;
use omnisurf_core::frame::{DepthFrame, FrameError};
use omnisurf_core::io::{DepthSource, FrameInfo, SourceError};

use crate::fixture;

/// Pixels of the full frame buffer.
pub const FRAME_PIXELS: usize = fixture::WIDTH as usize * fixture::HEIGHT as usize;
/// Bytes of one inflated zone-row block: each row is a 0 byte (the PNG
/// filter type "None") and the row's pixels, u16 little-endian.
pub const STAGING_BYTES: usize = fixture::ROWS as usize * (1 + 2 * fixture::WIDTH as usize);

/// The fixture's compressed frames.
static FRAMES: &[u8; fixture::BLOB_BYTES] = include_bytes!("../fixtures/frames.bin");

/// A depth source over the flash fixture, writing into caller-owned buffers.
pub struct FixtureSource {
    frame: &'static mut [u16; FRAME_PIXELS],
    staging: &'static mut [u8; STAGING_BYTES],
    inflater: DecompressorOxide,
    next: usize,
}

impl FixtureSource {
    /// A source writing frames into `frame` (the DMA target) through `staging`.
    /// Out of line, so that the inflater's state is built in place.
    #[inline(never)]
    pub fn new(
        frame: &'static mut [u16; FRAME_PIXELS],
        staging: &'static mut [u8; STAGING_BYTES],
    ) -> Self {
        Self {
            frame,
            staging,
            inflater: DecompressorOxide::new(),
            next: 0,
        }
    }

    /// Frames in the fixture.
    pub const fn len(&self) -> usize {
        fixture::INDEX.len()
    }

    /// "The DMA": writes frame `i`'s zone rows into the frame buffer.
    fn fill(&mut self, i: usize) -> Result<FrameInfo, SourceError> {
        let &(offset, len, t_us) = fixture::INDEX.get(i).ok_or(SourceError::End)?;
        let (offset, len) = (offset as usize, len as usize);
        let compressed = FRAMES.get(offset..offset + len).ok_or(SourceError::Lost)?;
        self.inflater.init();
        let flags = TINFL_FLAG_PARSE_ZLIB_HEADER | TINFL_FLAG_USING_NON_WRAPPING_OUTPUT_BUF;
        let (status, _, written) =
            decompress(&mut self.inflater, compressed, self.staging, 0, flags);
        if status != TINFLStatus::Done || written != STAGING_BYTES {
            // A damaged transfer: this frame is dropped, the next may be fine.
            return Err(SourceError::BadFrame(FrameError::TooShort));
        }
        let width = usize::from(fixture::WIDTH);
        let first = usize::from(fixture::FIRST_ROW) * width;
        let rows =
            self.frame[first..first + usize::from(fixture::ROWS) * width].chunks_exact_mut(width);
        for (row, line) in rows.zip(self.staging.chunks_exact(1 + 2 * width)) {
            for (px, le) in row.iter_mut().zip(line[1..].chunks_exact(2)) {
                *px = u16::from_le_bytes([le[0], le[1]]);
            }
        }
        Ok(FrameInfo {
            index: i as u32,
            t_us,
        })
    }
}

impl DepthSource for FixtureSource {
    fn next_frame(&mut self) -> Result<(DepthFrame<'_>, FrameInfo), SourceError> {
        let i = self.next;
        if i >= self.len() {
            return Err(SourceError::End);
        }
        self.next += 1;
        let info = self.fill(i)?;
        let frame = DepthFrame::new_checked(
            &self.frame[..],
            fixture::WIDTH,
            fixture::HEIGHT,
            usize::from(fixture::WIDTH),
            fixture::DEPTH_UNIT_MM,
        )
        .map_err(SourceError::BadFrame)?;
        Ok((frame, info))
    }
}
