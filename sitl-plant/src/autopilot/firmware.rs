//! # Firmware facts: what each ArduPilot vehicle is on the wire
//!
//! Layout:
//!
//! * [`VehicleKind`]: Rover (boat frame) or Copter (quad), and its MAV_TYPE.
//! * Modes: the custom-mode numbers are the dialect's [`RoverMode`] / [`CopterMode`]; which
//!   of them the plant implements ([`rover_mode`], [`copter_mode`]), their names
//!   ([`mode_name`]), which need a position estimate ([`requires_position`]) and which take
//!   guided targets ([`accepts_guided_targets`]).
//! * [`base_mode`]: HEARTBEAT.base_mode as each firmware reports it.
//! * [`FORCE_ARM_MAGIC`]: the arming-check bypass value.
//!
//! Nothing here has state; the vehicle state machine (`vehicle`) and the telemetry
//! (`telemetry`) both read these facts.

use mavlink::dialects::ardupilotmega::{CopterMode, MavModeFlag, MavType, RoverMode};

/// The magic param2 of MAV_CMD_COMPONENT_ARM_DISARM that skips the checks.
pub const FORCE_ARM_MAGIC: f32 = 21196.0;

/// Which firmware the vehicle pretends to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VehicleKind {
    /// ArduPilot Rover, boat frame (MAV_TYPE_SURFACE_BOAT).
    Rover,
    /// ArduPilot Copter, quad (MAV_TYPE_QUADROTOR).
    Copter,
}

impl VehicleKind {
    /// HEARTBEAT.type of the kind.
    pub fn mav_type(self) -> MavType {
        match self {
            Self::Rover => MavType::MAV_TYPE_SURFACE_BOAT,
            Self::Copter => MavType::MAV_TYPE_QUADROTOR,
        }
    }

    /// The mode that takes guided targets (Rover GUIDED 15, Copter GUIDED 4).
    pub fn guided_mode(self) -> u32 {
        match self {
            Self::Rover => RoverMode::ROVER_MODE_GUIDED as u32,
            Self::Copter => CopterMode::COPTER_MODE_GUIDED as u32,
        }
    }

    /// The return-to-launch mode.
    pub fn rtl_mode(self) -> u32 {
        match self {
            Self::Rover => RoverMode::ROVER_MODE_RTL as u32,
            Self::Copter => CopterMode::COPTER_MODE_RTL as u32,
        }
    }
}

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

/// The implemented Rover mode with custom-mode number `mode`.
pub fn rover_mode(mode: u32) -> Option<RoverMode> {
    ROVER_MODES.into_iter().find(|m| *m as u32 == mode)
}

/// The implemented Copter mode with custom-mode number `mode`.
pub fn copter_mode(mode: u32) -> Option<CopterMode> {
    COPTER_MODES.into_iter().find(|m| *m as u32 == mode)
}

/// The name ArduPilot gives mode `mode`, `None` for modes this plant does not implement.
pub fn mode_name(kind: VehicleKind, mode: u32) -> Option<&'static str> {
    match kind {
        VehicleKind::Rover => rover_mode(mode).map(|m| match m {
            RoverMode::ROVER_MODE_MANUAL => "MANUAL",
            RoverMode::ROVER_MODE_HOLD => "HOLD",
            RoverMode::ROVER_MODE_LOITER => "LOITER",
            RoverMode::ROVER_MODE_RTL => "RTL",
            RoverMode::ROVER_MODE_GUIDED => "GUIDED",
            _ => "UNKNOWN",
        }),
        VehicleKind::Copter => copter_mode(mode).map(|m| match m {
            CopterMode::COPTER_MODE_STABILIZE => "STABILIZE",
            CopterMode::COPTER_MODE_ALT_HOLD => "ALT_HOLD",
            CopterMode::COPTER_MODE_GUIDED => "GUIDED",
            CopterMode::COPTER_MODE_LOITER => "LOITER",
            CopterMode::COPTER_MODE_RTL => "RTL",
            CopterMode::COPTER_MODE_LAND => "LAND",
            CopterMode::COPTER_MODE_BRAKE => "BRAKE",
            _ => "UNKNOWN",
        }),
    }
}

/// Whether mode `mode` needs a position estimate (GUIDED, LOITER, RTL; Copter BRAKE).
pub fn requires_position(kind: VehicleKind, mode: u32) -> bool {
    match kind {
        VehicleKind::Rover => matches!(
            rover_mode(mode),
            Some(
                RoverMode::ROVER_MODE_GUIDED
                    | RoverMode::ROVER_MODE_LOITER
                    | RoverMode::ROVER_MODE_RTL
            )
        ),
        VehicleKind::Copter => matches!(
            copter_mode(mode),
            Some(
                CopterMode::COPTER_MODE_GUIDED
                    | CopterMode::COPTER_MODE_LOITER
                    | CopterMode::COPTER_MODE_RTL
                    | CopterMode::COPTER_MODE_BRAKE
            )
        ),
    }
}

/// Whether mode `mode` takes SET_POSITION_TARGET_* / SET_ATTITUDE_TARGET (GUIDED only).
pub fn accepts_guided_targets(kind: VehicleKind, mode: u32) -> bool {
    mode == kind.guided_mode()
}

/// HEARTBEAT.base_mode as ArduPilot reports it.
pub fn base_mode(kind: VehicleKind, mode: u32, armed: bool) -> MavModeFlag {
    use MavModeFlag as F;
    let mut f = F::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    match kind {
        VehicleKind::Copter => {
            f |= F::MAV_MODE_FLAG_STABILIZE_ENABLED | F::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED;
            if requires_position(kind, mode) {
                f |= F::MAV_MODE_FLAG_GUIDED_ENABLED;
            }
        }
        // As measured on ArduPilot Rover: MANUAL (and booting) 65, HOLD 1, GUIDED 9.
        VehicleKind::Rover => {
            if mode == RoverMode::ROVER_MODE_MANUAL as u32
                || mode == RoverMode::ROVER_MODE_INITIALIZING as u32
            {
                f |= F::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED;
            } else if requires_position(kind, mode) {
                f |= F::MAV_MODE_FLAG_GUIDED_ENABLED;
            }
        }
    }
    if armed {
        f |= F::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copter_base_mode_like_arducopter() {
        let guided = CopterMode::COPTER_MODE_GUIDED as u32;
        let stabilize = CopterMode::COPTER_MODE_STABILIZE as u32;
        assert_eq!(base_mode(VehicleKind::Copter, guided, true).bits(), 217);
        assert_eq!(base_mode(VehicleKind::Copter, guided, false).bits(), 89);
        assert_eq!(base_mode(VehicleKind::Copter, stabilize, false).bits(), 81);
    }

    #[test]
    fn rover_base_mode_like_ardurover() {
        assert_eq!(base_mode(VehicleKind::Rover, 0, false).bits(), 65);
        assert_eq!(base_mode(VehicleKind::Rover, 15, false).bits(), 9);
        assert_eq!(base_mode(VehicleKind::Rover, 15, true).bits(), 137);
        assert_eq!(base_mode(VehicleKind::Rover, 4, true).bits(), 129);
        assert_eq!(base_mode(VehicleKind::Rover, 16, false).bits(), 65);
    }

    #[test]
    fn mode_numbers_and_names_from_the_dialect() {
        assert_eq!(mode_name(VehicleKind::Rover, 15), Some("GUIDED"));
        assert_eq!(mode_name(VehicleKind::Rover, 4), Some("HOLD"));
        assert_eq!(mode_name(VehicleKind::Copter, 4), Some("GUIDED"));
        assert_eq!(mode_name(VehicleKind::Copter, 17), Some("BRAKE"));
        assert_eq!(mode_name(VehicleKind::Rover, 10), None);
        assert!(requires_position(VehicleKind::Copter, 17));
        assert!(!requires_position(VehicleKind::Rover, 4));
        assert!(accepts_guided_targets(VehicleKind::Rover, 15));
        assert!(!accepts_guided_targets(VehicleKind::Copter, 5));
    }
}
