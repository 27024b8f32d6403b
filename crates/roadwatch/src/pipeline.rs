//! TODO: pipeline stage (being written).
