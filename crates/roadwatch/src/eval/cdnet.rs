//! TODO: cdnet metrics (being written).
