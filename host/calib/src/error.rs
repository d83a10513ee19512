//! The error of a calibration step.

/// A calibration that could not be made, naming the step.
#[derive(Debug)]
pub struct CalibrateError {
    /// Which step failed.
    pub step: &'static str,
    /// Why: the error the step met (kept as the `source()`), or the step's
    /// own words when it met none.
    pub reason: Box<dyn std::error::Error + Send + Sync>,
}

impl std::fmt::Display for CalibrateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "calibration failed at {}: {}", self.step, self.reason)
    }
}

impl std::error::Error for CalibrateError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(self.reason.as_ref())
    }
}

/// Makes the error of `step` from a reason (an error, or words).
pub(crate) fn fail<E: Into<Box<dyn std::error::Error + Send + Sync>>>(
    step: &'static str,
) -> impl Fn(E) -> CalibrateError {
    move |reason| CalibrateError {
        step,
        reason: reason.into(),
    }
}
