//! TODO: segment stage (being written).
