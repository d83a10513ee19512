//! Range checks shared by the `new_checked` constructors.

/// Whether `v` is finite and greater than zero: what a distance, a noise or
/// a gate must be.
pub(crate) fn positive(v: f32) -> bool {
    v.is_finite() && v > 0.0
}
