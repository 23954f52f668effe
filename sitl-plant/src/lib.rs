//! # sitl-plant (being written)
