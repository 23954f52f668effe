//! # The modes the plant implements
//!
//! Mode numbers, names, which modes need a position and HEARTBEAT.base_mode are firmware
//! facts (the `ardupilot` crate); this module holds which of the firmware's modes the plant
//! flies, and which of them take guided targets.

use ardupilot::VehicleKind;
use mavlink::dialects::ardupilotmega::{CopterMode, RoverMode};

/// Rover modes the plant implements.
const ROVER_MODES: [RoverMode; 5] = [
    RoverMode::ROVER_MODE_MANUAL,
    RoverMode::ROVER_MODE_HOLD,
    RoverMode::ROVER_MODE_LOITER,
    RoverMode::ROVER_MODE_RTL,
    RoverMode::ROVER_MODE_GUIDED,
];

/// Copter modes the plant implements.
const COPTER_MODES: [CopterMode; 7] = [
    CopterMode::COPTER_MODE_STABILIZE,
    CopterMode::COPTER_MODE_ALT_HOLD,
    CopterMode::COPTER_MODE_GUIDED,
    CopterMode::COPTER_MODE_LOITER,
    CopterMode::COPTER_MODE_RTL,
    CopterMode::COPTER_MODE_LAND,
    CopterMode::COPTER_MODE_BRAKE,
];

/// Whether the plant implements mode `mode` of `kind` (others are refused on SET_MODE).
pub fn implemented(kind: VehicleKind, mode: u32) -> bool {
    match kind {
        VehicleKind::Rover => ROVER_MODES.into_iter().any(|m| m as u32 == mode),
        VehicleKind::Copter => COPTER_MODES.into_iter().any(|m| m as u32 == mode),
    }
}

/// Whether mode `mode` takes SET_POSITION_TARGET_* / SET_ATTITUDE_TARGET (GUIDED only).
pub fn accepts_guided_targets(kind: VehicleKind, mode: u32) -> bool {
    mode == kind.guided_mode()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn implemented_modes() {
        assert!(implemented(VehicleKind::Rover, 15));
        assert!(implemented(VehicleKind::Rover, 4));
        assert!(implemented(VehicleKind::Copter, 17));
        assert!(!implemented(VehicleKind::Rover, 10));
        assert!(!implemented(VehicleKind::Rover, 16));
        assert!(accepts_guided_targets(VehicleKind::Rover, 15));
        assert!(!accepts_guided_targets(VehicleKind::Copter, 5));
    }
}
