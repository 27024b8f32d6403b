//! TODO: difference stage (being written).
