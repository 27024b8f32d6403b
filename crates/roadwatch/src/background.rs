//! TODO: background stage (being written).
