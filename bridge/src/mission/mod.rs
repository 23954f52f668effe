//! The mission: its state machine ([`state`], pure transitions) and the preparation of each
//! vehicle ([`prepare`]: GUIDED, arming, takeoff, each confirmed, timed out and explained;
//! the stop's steps too), and what a vehicle must stay while the mission runs ([`watch`]).

pub mod prepare;
pub mod state;
pub mod watch;
