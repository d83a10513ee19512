//! Touch events: what the tracker says happened, in display and surface
//! coordinates.

/// The phase of a touch, as in the Windows touch-injection and DOM APIs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Phase {
    /// A new touch passed its dwell time.
    Start,
    /// A touch that is down was seen again (or coasted).
    Move,
    /// A touch left the surface.
    End,
    /// The source was lost while the touch was down.
    Cancel,
}

impl Phase {
    /// The lower-case name used in JSONL and logs.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Start => "start",
            Self::Move => "move",
            Self::End => "end",
            Self::Cancel => "cancel",
        }
    }
}

/// One touch event.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TouchEvent {
    /// Index of the frame that produced it (0-based, in the source).
    pub frame: u32,
    /// Time of that frame, microseconds from the start of the source.
    pub t_us: u64,
    /// Which sensor saw it.
    pub sensor: u8,
    /// Touch identifier, unique while the touch is down.
    pub id: u16,
    /// What happened.
    pub phase: Phase,
    /// Display coordinates (pixels of the display buffer F).
    pub u: f32,
    /// Display coordinates (pixels of the display buffer F).
    pub v: f32,
    /// Surface-frame position, mm.
    pub x_mm: f32,
    /// Surface-frame position, mm.
    pub y_mm: f32,
    /// Fingertip height above the surface, mm.
    pub height_mm: f32,
}
