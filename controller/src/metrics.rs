//! Experiment metrics (being written).
