//! What the cross-crate tests (in `tests/tests`) and the fuzz targets (in
//! `tests/fuzz`) share: the event stream's invariants.

pub mod invariants;
