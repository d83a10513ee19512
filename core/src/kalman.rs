//! Constant-velocity Kalman filter (being written).
