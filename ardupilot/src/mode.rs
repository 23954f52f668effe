//! Vehicle kinds and flight modes, on the dialect's own enums.
//!
//! The custom-mode numbers are the dialect's `RoverMode` / `CopterMode`; a mode's name is
//! the dialect's spelling without the `ROVER_MODE_` / `COPTER_MODE_` prefix, so no table of
//! names is kept here. HEARTBEAT.base_mode is computed as each firmware reports it (measured
//! on ArduPilot SITL, docs/plant-fidelity.md).

use mavlink::dialects::ardupilotmega::{CopterMode, MavModeFlag, MavType, RoverMode};
use num_traits::FromPrimitive;
use serde::{Deserialize, Serialize};

/// Which ArduPilot firmware a vehicle runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
            Self::Rover => ROVER_GUIDED.number,
            Self::Copter => COPTER_GUIDED.number,
        }
    }

    /// The return-to-launch mode (Rover RTL 11, Copter RTL 6).
    pub fn rtl_mode(self) -> u32 {
        match self {
            Self::Rover => ROVER_RTL.number,
            Self::Copter => COPTER_RTL.number,
        }
    }
}

/// A flight mode of one vehicle kind: its custom_mode number and its name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mode {
    pub number: u32,
    pub name: &'static str,
}

impl Mode {
    // The names are spelled out because formatting the enum is not const; a test checks
    // them against `mode_name`.
    const fn rover(m: RoverMode, name: &'static str) -> Self {
        Self {
            number: m as u32,
            name,
        }
    }

    const fn copter(m: CopterMode, name: &'static str) -> Self {
        Self {
            number: m as u32,
            name,
        }
    }
}

pub const ROVER_MANUAL: Mode = Mode::rover(RoverMode::ROVER_MODE_MANUAL, "MANUAL");
pub const ROVER_HOLD: Mode = Mode::rover(RoverMode::ROVER_MODE_HOLD, "HOLD");
pub const ROVER_LOITER: Mode = Mode::rover(RoverMode::ROVER_MODE_LOITER, "LOITER");
pub const ROVER_RTL: Mode = Mode::rover(RoverMode::ROVER_MODE_RTL, "RTL");
pub const ROVER_GUIDED: Mode = Mode::rover(RoverMode::ROVER_MODE_GUIDED, "GUIDED");
pub const COPTER_GUIDED: Mode = Mode::copter(CopterMode::COPTER_MODE_GUIDED, "GUIDED");
pub const COPTER_LOITER: Mode = Mode::copter(CopterMode::COPTER_MODE_LOITER, "LOITER");
pub const COPTER_LAND: Mode = Mode::copter(CopterMode::COPTER_MODE_LAND, "LAND");
pub const COPTER_BRAKE: Mode = Mode::copter(CopterMode::COPTER_MODE_BRAKE, "BRAKE");
pub const COPTER_RTL: Mode = Mode::copter(CopterMode::COPTER_MODE_RTL, "RTL");

/// The name of custom mode `m` of a vehicle of `kind`, as the dialect spells it
/// (`ROVER_MODE_SMART_RTL` -> `SMART_RTL`), or `MODE<m>` for a number it does not know.
pub fn mode_name(kind: VehicleKind, m: u32) -> String {
    let name = match kind {
        VehicleKind::Rover => RoverMode::from_u32(m).map(|x| format!("{x:?}")),
        VehicleKind::Copter => CopterMode::from_u32(m).map(|x| format!("{x:?}")),
    };
    match name {
        Some(n) => n
            .trim_start_matches("ROVER_MODE_")
            .trim_start_matches("COPTER_MODE_")
            .to_string(),
        None => format!("MODE{m}"),
    }
}

/// Whether mode `mode` needs a position estimate: Rover GUIDED, LOITER, RTL; Copter GUIDED,
/// LOITER, RTL, BRAKE. (ArduPilot's other position modes, AUTO and the like, are flown by
/// neither the bridge nor the plant and are not listed.)
pub fn requires_position(kind: VehicleKind, mode: u32) -> bool {
    match kind {
        VehicleKind::Rover => matches!(
            RoverMode::from_u32(mode),
            Some(
                RoverMode::ROVER_MODE_GUIDED
                    | RoverMode::ROVER_MODE_LOITER
                    | RoverMode::ROVER_MODE_RTL
            )
        ),
        VehicleKind::Copter => matches!(
            CopterMode::from_u32(mode),
            Some(
                CopterMode::COPTER_MODE_GUIDED
                    | CopterMode::COPTER_MODE_LOITER
                    | CopterMode::COPTER_MODE_RTL
                    | CopterMode::COPTER_MODE_BRAKE
            )
        ),
    }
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
        // ArduPilot Rover: MANUAL (and booting) 65, HOLD 1, GUIDED 9.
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
    fn names_come_from_the_dialect() {
        assert_eq!(mode_name(VehicleKind::Rover, 15), "GUIDED");
        assert_eq!(mode_name(VehicleKind::Rover, 4), "HOLD");
        assert_eq!(mode_name(VehicleKind::Rover, 10), "AUTO");
        assert_eq!(mode_name(VehicleKind::Rover, 12), "SMART_RTL");
        assert_eq!(mode_name(VehicleKind::Copter, 4), "GUIDED");
        assert_eq!(mode_name(VehicleKind::Copter, 9), "LAND");
        assert_eq!(mode_name(VehicleKind::Copter, 17), "BRAKE");
        assert_eq!(mode_name(VehicleKind::Copter, 2), "ALT_HOLD");
        assert_eq!(mode_name(VehicleKind::Copter, 99), "MODE99");
        for m in [
            ROVER_MANUAL,
            ROVER_HOLD,
            ROVER_LOITER,
            ROVER_RTL,
            ROVER_GUIDED,
        ] {
            assert_eq!(mode_name(VehicleKind::Rover, m.number), m.name);
        }
        for m in [COPTER_GUIDED, COPTER_LOITER, COPTER_LAND, COPTER_RTL] {
            assert_eq!(mode_name(VehicleKind::Copter, m.number), m.name);
        }
    }

    #[test]
    fn position_modes() {
        assert!(requires_position(VehicleKind::Copter, 17));
        assert!(requires_position(VehicleKind::Rover, 15));
        assert!(!requires_position(VehicleKind::Rover, 4));
        assert!(!requires_position(VehicleKind::Copter, 0));
        assert_eq!(VehicleKind::Rover.guided_mode(), 15);
        assert_eq!(VehicleKind::Copter.rtl_mode(), 6);
    }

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
}
