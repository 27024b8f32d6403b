//! TODO: config stage (being written).
