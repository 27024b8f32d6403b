//! TODO: threshold stage (being written).
