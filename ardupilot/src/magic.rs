//! Magic numbers ArduPilot reads in commands and parameters.

use mavlink::dialects::ardupilotmega::MavComponent;

/// param2 of MAV_CMD_COMPONENT_ARM_DISARM that skips the arming checks (and, disarming,
/// the "vehicle is flying" refusal).
pub const FORCE_ARM_MAGIC: f32 = 21196.0;

/// Copter GUID_OPTIONS bit 3 (value 8): SET_ATTITUDE_TARGET thrust is thrust (0..1 of full
/// thrust), not a climb-rate demand (0.5 = hold).
pub const GUID_OPTIONS_THRUST: u32 = 1 << 3;

/// Component id of the autopilot (MAV_COMP_ID_AUTOPILOT1), the target of commands and
/// parameter requests.
pub const AUTOPILOT_COMPONENT: u8 = MavComponent::MAV_COMP_ID_AUTOPILOT1 as u8;
