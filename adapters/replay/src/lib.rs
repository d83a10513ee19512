//! Recording directories.
