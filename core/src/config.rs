//! Default capacities and thresholds, in one place.
//!
//! Most capacities are const-generic parameters of the stages; these are
//! their defaults. A board fixes its own by type alias
//! (`type P = Pipeline<512, 16, 5>`). The last few are fixed. The surface
//! method's tuning constants are in [`crate::tuning`].

/// Zone points kept per frame (pixels that passed the zone tests).
pub const MAX_POINTS: usize = 2048;
/// Blobs (connected components) examined per frame.
pub const MAX_BLOBS: usize = 32;
/// Touches tracked at once.
pub const MAX_TRACKS: usize = 10;
/// Events produced by one frame.
pub const MAX_EVENTS: usize = 32;
/// Vertices of the workspace polygon Q.
pub const MAX_POLYGON: usize = 16;
/// Places of a lateral calibration where nothing is detected (things
/// lying on the surface when it was calibrated).
pub const MAX_MASKED_PLACES: usize = 8;
/// Sensors fused into one surface.
pub const MAX_SENSORS: usize = 4;

/// Frames a new touch must be seen before its `start` (TR-459: 4). Three
/// here: a quick tap holds the surface for about 100 ms, three frames at
/// 30 fps, and with four it started after its finger had left, or not at
/// all (`eval robustness`: 3-frame taps missed on most lateral rigs).
pub const DWELL_FRAMES: u8 = 3;
/// The surface method's dwell, one frame longer: its detector, judging a
/// fingertip's height over a noisy surface, calls a hover a touch for a
/// few frames more often than the lateral one sees a finger in its zone,
/// and a fourth frame filters those (eval robustness seed 33, surface
/// rigs: touch-episode F1 median 0.46–0.75 with three, 0.55–0.97 with four).
pub const SURFACE_DWELL_FRAMES: u8 = 4;
/// Frames a lost touch coasts on its prediction before its `end` (TR-459: ~5).
pub const COAST_FRAMES: u8 = 5;

/// Widest image a zone can span (a RealSense's 1280-pixel rows).
pub const MAX_ZONE_WIDTH: usize = 1280;
/// Runs of columns on which L keeps one row: L may cross this many image
/// rows (a 640-wide image rolled by up to 20°).
pub const MAX_ZONE_SEGMENTS: usize = 256;

/// Control points of a fitted surface: at most a 16x16 grid.
pub const MAX_SURFACE_CONTROL: usize = 256;
/// Knots per direction of a fitted surface: 16 control points of degree 3.
pub const MAX_SURFACE_KNOTS: usize = 20;
/// Candidate points kept per frame in surface mode (a hand and forearm seen
/// from above at 0.8 m is about 2,500 samples on the default 2-pixel grid).
pub const MAX_SURFACE_POINTS: usize = 8192;
/// Fingertips examined per frame in surface mode.
pub const MAX_FINGERTIPS: usize = 16;
/// Largest number of samples averaged at a fingertip (the upper bound of
/// `SurfaceThresholds::tip_points`).
pub const MAX_TIP_POINTS: usize = 16;
/// Rows the first pass of the surface method's band test keeps (every
/// other sampled row of a 2048-row image at stride 1).
pub const MAX_FIRST_PASS_ROWS: usize = 1024;
