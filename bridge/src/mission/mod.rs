//! The mission: its state machine ([`state`], pure transitions) and the preparation of each
//! vehicle ([`prepare`]: GUIDED, arming, takeoff, each confirmed, timed out and explained).

pub mod prepare;
pub mod state;
