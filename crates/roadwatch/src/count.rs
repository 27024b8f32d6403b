//! TODO: count stage (being written).
