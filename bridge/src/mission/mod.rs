//! The mission, sans-IO: its state machine ([`state`], pure transitions), who does what
//! ([`plan`]: the vehicles' roles and, from their profiles, the steps that prepare, hold and
//! stop each one), a vehicle's job of steps ([`prepare`]) and each step ([`step`]: confirmed,
//! timed out and explained), what a vehicle must stay while the mission runs ([`watch`]), the flight
//! envelope it must stay in ([`envelope`]: geofence, divergence guard), the escalation of a
//! copter that goes on leaving the geofence while held ([`fence`]), who is in the formation
//! ([`members`]: a boat lost may leave it and rejoin), the vehicles' parameters the bridge
//! changed and gives back ([`params`]) and the run that ties them together ([`run`]).

pub mod envelope;
pub mod fence;
pub mod members;
pub mod params;
pub mod plan;
pub mod prepare;
pub mod run;
pub mod state;
pub mod step;
pub mod watch;
