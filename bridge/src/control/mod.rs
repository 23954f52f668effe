//! The control loop, sans-IO, shared by the live service and the replay of a recorded
//! mission (`crate::replay`): the same code, given the same telemetry at the same times,
//! computes the same commands.
//!
//! * [`control_loop`]: [`ControlLoop::tick`]: one consistent snapshot of the registry, each
//!   sample carried forward to the tick, one `controller::Formation::step`, each vehicle's
//!   command through its actuation profile; the neutral commands when a sample is stale,
//!   or for a boat not heard while the others go on.
//! * [`predictor`]: the Smith predictor: what the commands sent since a sample add by the
//!   time the next command takes effect, with what the copter's model is measured to miss
//!   ([`model_error`]).
//! * [`setup`]: the controller from the configuration and the mission (the paper's
//!   parameters, the reference, the formation, the bridge's defaults).

pub mod control_loop;
mod model_error;
pub mod predictor;
pub mod setup;

pub use control_loop::{ControlLoop, Freshness, Missing, Tick};
pub use setup::{build_formation, formation_config, route_limits};
