//! Calibration fitting (being written).
