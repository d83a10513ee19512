//! Tuning constants, in one place: the values the detectors and the
//! tracker use that are not fields of a calibration (those a calibration
//! sets per sensor, such as [`SurfaceThresholds`]). Capacities are in
//! [`crate::config`].
//!
//! Each says what it does and why it has its value. Changing one changes
//! what is detected: rerun `omnisurf eval surface` and the qemu-mps2
//! firmware test after.
//!
//! [`SurfaceThresholds`]: crate::surface_pipeline::SurfaceThresholds

/// A contact found within this distance of one touching in the previous
/// frame uses the release margin (the touch hysteresis), mm. 25 mm covers a
/// fingertip moving at up to 0.75 m/s at 30 fps, so a moving touch keeps
/// its hysteresis.
pub const HYSTERESIS_RADIUS_MM: f32 = 25.0;

/// A blob too small to be a hand is a fingertip seen in a few pixels when
/// at least this many image pixels around one of its samples (within
/// [`FRAGMENT_REACH`]) lie in the band within [`FRAGMENT_DEPTH_MM`] of its
/// depth: a tip's sliver is a patch of surface, while a flying pixel at a
/// depth edge or a noise speck stands alone. Four: twice what a pair of
/// flying pixels gives, half of the smallest sliver the tests show
/// touching (2 × 4 pixels).
pub const MIN_FRAGMENT_PIXELS: usize = 4;

/// A fragment not held (below) is a fingertip only this close to a hand's
/// sample, mm: a tip cut off from its own finger or peeping past the one in
/// front lies beside them; a speck of correlated depth noise or a flying
/// patch alone on the surface is not a finger (on noisy randomised rigs
/// such specks were most of the touches called where no finger was).
pub const FRAGMENT_HAND_MM: f32 = 30.0;

/// A fragment this close to a contact that touched in the previous frame,
/// mm, needs only [`HELD_FRAGMENT_PIXELS`]: a touching tip that sinks
/// behind the finger in front of it keeps touching while a sliver shows.
/// 10 mm: within a fingertip's width of where it touched, so only the
/// touching finger's own sliver is held.
pub const HELD_FRAGMENT_MM: f32 = 10.0;

/// Pixels a held fragment's patch needs: its own sample and one more, the
/// fewest that are not a lone flying pixel.
pub const HELD_FRAGMENT_PIXELS: usize = 2;

/// Pixels each side of a fragment's sample that its patch is looked for
/// in: a 5 × 5 window, the sample's neighbours on the default 2-pixel grid
/// and the pixels the grid skips between them.
pub const FRAGMENT_REACH: u16 = 2;

/// Depth difference within which a pixel is of a fragment's patch, mm:
/// about four standard deviations of the depth noise at 1 m (≈ 2 mm), so
/// the pixels of one patch of skin agree.
pub const FRAGMENT_DEPTH_MM: f32 = 8.0;

/// τd of the fingers within a hand, mm: smaller than a hand's, because the
/// tip of a finger seen just past the body of the one in front of it (two
/// fingers in a row along the line of sight) is 10–15 mm behind that body.
/// Parts of one finger split by it are joined again as one fingertip
/// ([`SAME_FINGER_MM`]).
pub const FINGER_MERGE_MM: f32 = 10.0;

/// Fingertips closer than this are parts of one finger (a tip cut off
/// from its body by a depth jump), mm: about a fingertip's width, so two
/// fingers side by side stay two.
pub const SAME_FINGER_MM: f32 = 15.0;

/// Pixels that make the lowest part of a fingertip: 16, enough that their
/// mean height is steadier than one pixel's noise (by about √16 = 4) and
/// few enough to lie within the tip's end on a steep finger.
pub const LOW_POINTS: usize = 16;

/// Every pixel within this many grid samples of a tip's end is read for
/// its lowest part: 4 samples, 8 pixels on the default grid (≈ 13 mm at
/// 1 m with a 600-pixel focal length), the end of a fingertip and the thin
/// crescent a steep finger shows of it that the grid skips.
pub const REFINE_SAMPLES: u16 = 4;

/// Where the band's bottom is at least this far above the surface (a
/// noisy sensor far away), a thin touching tip's top (14 mm) can lie under
/// it, with the noise, mm: the tip is then followed below the band
/// ([`GROW_SHARE`]). Lower, the tip's top is in the band, and following it
/// lower lets the surface's noise beside a hovering tip pull it down
/// (`eval surface` from 8 mm on: 0.04 -> 0.10 % of hovers called touches).
pub const GROW_FROM_MM: f32 = 12.0;
/// Pixels down to this share of the band's bottom that touch a tip's
/// pixels are part of its finger: two thirds of the bottom is 2 noise σ,
/// which one surface pixel in forty passes by chance, and only those next
/// to the finger join it (half the bottom let the surface beside a
/// hovering finger pull its tip down: more hovers called touches).
pub const GROW_SHARE: f32 = 0.67;
/// Pixels either side of a tip's end the finger is followed in (the
/// window of [`REFINE_SAMPLES`] on the default grid, and at most this on
/// a coarser one).
pub const GROW_REACH_PX: u16 = 8;
/// Sweeps of that window that grow the finger (each pass forward or back).
pub const GROW_SWEEPS: usize = 4;

/// Steepest height slope along a finger that the lowest part follows to
/// its tip: tan 80°, a finger standing nearly upright. A slope fitted to a
/// few noisy pixels may be steeper; the cap keeps it from lowering a tip
/// without bound.
pub const MAX_SLOPE: f32 = 5.7;

/// Standard errors taken off that drop: the tip is lowered only as far as
/// its pixels show it is lower (a one-sided 98 % bound), so a noisy or
/// curved set does not turn a near hover into a touch.
pub const DROP_SIGMAS: f32 = 2.0;

// Telling a lifted finger from a hidden one (both methods).

/// Heights above P at which [`crate::pipeline::LateralDetector::view_at`] looks for a
/// finger, mm: within a resting fingertip (14–20 mm thick).
pub const LIFT_PROBE_HEIGHTS_MM: [f32; 2] = [4.0, 9.0];
/// Where the fingertip's place reads nothing at all (the surface returns
/// nothing at a grazing angle), the probe goes on up in these steps until
/// it meets something, mm: past a lifted finger the background shows only
/// above the camera's own height over the surface.
pub const LIFT_LOOK_UP_STEP_MM: f32 = 5.0;
/// The highest the probe goes, mm: above a lateral camera mounted up to
/// 60 mm over the surface.
pub const LIFT_LOOK_UP_TO_MM: f32 = 70.0;
/// Pixels either side of each probe.
pub const LIFT_PROBE_RADIUS_PX: i32 = 2;
/// Readings within this of the probe's depth are the finger itself (its
/// front is up to its radius nearer), mm.
pub const LIFT_FINGER_DEPTH_MM: f32 = 25.0;
/// Readings beyond the probe that show the background (lateral), or the
/// surface itself (surface method), at least.
pub const LIFT_MIN_BEHIND: u16 = 12;
/// Spacing of the places probed along a moving touch's way, mm: well under
/// a fingertip's width.
pub const LIFT_PATH_STEP_MM: f32 = 8.0;
/// At most this many steps along the way (a way longer than this many
/// [`LIFT_PATH_STEP_MM`] is probed more sparsely).
pub const LIFT_PATH_STEPS: u8 = 8;
/// Grid samples either side of a surface touch's place that
/// [`crate::surface_pipeline::SurfaceDetector::view_at`] reads (5 x 5: a
/// fingertip's width and more at the default stride of 2 pixels).
pub const LIFT_PROBE_RADIUS_SAMPLES: i32 = 2;

// The tracker.

/// A lifted detection pairs only with a touch whose last contact lay
/// within this distance on the surface, mm: less than the distance between
/// two fingers side by side.
pub const LIFTED_SAME_FINGER_MM: f32 = 15.0;
