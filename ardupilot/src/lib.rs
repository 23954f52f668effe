//! # ardupilot: what ArduPilot Rover and Copter are on the wire
//!
//! The firmware facts that both sides of the link need, the bridge (which flies real or
//! simulated autopilots) and the plant (which pretends to be them), written once. No state,
//! no I/O: constants, the dialect's enums read the way ArduPilot reads them, and a frame
//! conversion.
//!
//! Layout, one concept per file:
//!
//! * [`mode`]: [`VehicleKind`] (Rover, Copter) and its MAV_TYPE; flight modes on the
//!   dialect's `RoverMode` / `CopterMode` ([`Mode`], [`mode_name`], the named modes the
//!   bridge switches to), which need a position estimate, and HEARTBEAT.base_mode.
//! * [`magic`]: magic numbers of commands and parameters ([`FORCE_ARM_MAGIC`],
//!   [`GUID_OPTIONS_THRUST`], the autopilot's component id).
//! * [`signing`]: MAVLink 2 message signing on raw frames ([`signing::SigningKey`],
//!   [`signing::Signer`], [`signing::Verifier`]); the one stateful part here (the
//!   timestamps of each signed stream), no I/O.
//! * [`geo`]: the flat-earth geodetic plane ArduPilot uses ([`LOCATION_SCALING_FACTOR`],
//!   longitude scaled by cos(latitude)): [`Geo`] points, [`GlobalInt`] integer units, and
//!   [`GeoPlane`], local NED around an origin.
//!
//! Message ids are not listed here: use the dialect's `X_DATA::ID`
//! ([`mavlink::MessageData`]).

pub mod geo;
pub mod magic;
pub mod mode;
pub mod signing;

pub use geo::{Geo, GeoPlane, GlobalInt, LOCATION_SCALING_FACTOR};
pub use magic::{AUTOPILOT_COMPONENT, FORCE_ARM_MAGIC, GUID_OPTIONS_THRUST};
pub use mode::{base_mode, mode_name, requires_position, Mode, VehicleKind};
