//! TODO: counts metrics (being written).
