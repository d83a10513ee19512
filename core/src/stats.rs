//! What one frame did, counted: overflow and rejection are counted here
//! rather than stopping the frame.

/// Counters for one frame; all saturate instead of wrapping.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FrameStats {
    /// Zone pixels read from the frame.
    pub pixels_read: u32,
    /// Zone pixels with a reading inside the depth range [τa, τc].
    pub in_range: u32,
    /// Points kept: in range, inside the workspace Q and in the height band.
    pub points_kept: u32,
    /// Points dropped because the point buffer was full.
    pub points_dropped: u32,
    /// Connected components found.
    pub blobs_found: u16,
    /// Blobs dropped because the blob buffer was full.
    pub blobs_dropped: u16,
    /// Blobs narrower than τs.
    pub rejected_narrow: u16,
    /// Blobs wider than τb.
    pub rejected_wide: u16,
    /// Blobs whose lowest point is above the touch height (hovering).
    pub rejected_hovering: u16,
    /// Blobs with too few points to be a fingertip.
    pub rejected_small: u16,
    /// Fingertips at a place masked by the calibration (a thing lying on
    /// the surface).
    pub masked: u16,
    /// Touching fingertips handed to the tracker.
    pub contacts: u16,
    /// Fingertips within the release height handed to the tracker (they keep
    /// a touch down but cannot start one).
    pub near: u16,
    /// Tracks alive after this frame (tentative, down and coasting).
    pub tracks: u16,
    /// Touches down after this frame.
    pub touches_down: u16,
    /// Detections that could not get a track because all were in use.
    pub tracks_refused: u16,
    /// Events that did not fit the caller's event buffer.
    pub events_dropped: u16,
}

impl FrameStats {
    /// These counters with the tracker's (tracks, touches down, refused,
    /// dropped events) of the same frame.
    pub fn with_tracking(self, t: &crate::tracker::TrackerStats) -> Self {
        Self {
            tracks: t.tracks,
            touches_down: t.touches_down,
            tracks_refused: t.tracks_refused,
            events_dropped: self.events_dropped.saturating_add(t.events_dropped),
            ..self
        }
    }
}
