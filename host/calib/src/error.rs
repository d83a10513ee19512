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

/// Makes the error of `step` from a reason.
pub(crate) fn fail(step: &'static str) -> impl Fn(String) -> CalibrateError {
    move |reason| CalibrateError { step, reason }
}
