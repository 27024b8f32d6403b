//! TODO: mot metrics (being written).
