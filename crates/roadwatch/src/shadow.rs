//! TODO: shadow stage (being written).
