//! TODO: genetic algorithm (being written).
