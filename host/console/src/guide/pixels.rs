//! The guide's pixel work: the reference frame of the empty surface and
//! where a hand is over it.

use super::MIN_HAND_PIXELS;

/// Per-pixel median of `frames` (0 where most frames have no reading).
pub(super) fn median(frames: &[Vec<u16>]) -> Option<Vec<u16>> {
    let n = frames.first()?.len();
    let mut column = Vec::with_capacity(frames.len());
    Some(
        (0..n)
            .map(|i| {
                column.clear();
                column.extend(frames.iter().filter_map(|f| f.get(i).copied()));
                column.sort_unstable();
                column.get(column.len() / 2).copied().unwrap_or(0)
            })
            .collect(),
    )
}

/// The centre (column, row) of the pixels `near` depth units nearer than
/// `reference`, and their mean height over it (depth units), if there are
/// enough of them to be a hand.
pub(super) fn hand_centre(
    pixels: &[u16],
    reference: &[u16],
    width: usize,
    near: f32,
) -> Option<(f32, f32, f32)> {
    let (mut n, mut sc, mut sr, mut sh) = (0usize, 0f64, 0f64, 0f64);
    for (i, (&d, &r)) in pixels.iter().zip(reference).enumerate() {
        let height = f32::from(r) - f32::from(d);
        if d > 0 && r > 0 && height > near {
            n += 1;
            sc += (i % width.max(1)) as f64;
            sr += (i / width.max(1)) as f64;
            sh += f64::from(height);
        }
    }
    let n64 = n as f64;
    (n >= MIN_HAND_PIXELS).then(|| ((sc / n64) as f32, (sr / n64) as f32, (sh / n64) as f32))
}
