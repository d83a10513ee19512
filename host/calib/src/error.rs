//! The error of a calibration step.

/// A calibration that could not be made, naming the step.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateError {
    /// Which step failed.
    pub step: &'static str,
    /// Why.
    pub reason: String,
}

impl std::fmt::Display for CalibrateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "calibration failed at {}: {}", self.step, self.reason)
    }
}

impl std::error::Error for CalibrateError {}

/// Makes the error of `step` from a reason (any error's message).
pub(crate) fn fail<E: std::fmt::Display>(step: &'static str) -> impl Fn(E) -> CalibrateError {
    move |reason| CalibrateError {
        step,
        reason: reason.to_string(),
    }
}
