//! Touch tracker (being written).
