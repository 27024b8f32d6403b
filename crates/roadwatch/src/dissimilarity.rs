//! TODO: dissimilarity stage (being written).
