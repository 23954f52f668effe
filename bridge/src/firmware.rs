//! What the bridge knows of the autopilots it flies (ArduPilot Rover for the boats, ArduPilot
//! Copter for the UAV), on the dialect's own enums: mode numbers and names
//! (`RoverMode`, `CopterMode`), the GUIDED mode of each kind, and the parameter bit the
//! `attitude` profile needs. No table of our own: a mode the dialect knows has its name.

use mavlink::dialects::ardupilotmega::{CopterMode, RoverMode};
use num_traits::FromPrimitive;

use crate::handle::VehicleKind;

/// A flight mode of one vehicle kind: its custom_mode number and its name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mode {
    pub number: u32,
    pub name: &'static str,
}

impl Mode {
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
pub const COPTER_RTL: Mode = Mode::copter(CopterMode::COPTER_MODE_RTL, "RTL");

/// GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET thrust is thrust, not a climb rate.
pub const GUID_OPTIONS_THRUST: u32 = 8;

/// The name of custom mode `m` of a vehicle of `kind`, as the dialect spells it
/// (`ROVER_MODE_SMART_RTL` -> `SMART_RTL`), or `MODE<m>` for a number it does not know.
pub fn mode_name(kind: VehicleKind, m: u32) -> String {
    let name = match kind {
        VehicleKind::Usv => RoverMode::from_u32(m).map(|x| format!("{x:?}")),
        VehicleKind::Uav => CopterMode::from_u32(m).map(|x| format!("{x:?}")),
    };
    match name {
        Some(n) => n
            .trim_start_matches("ROVER_MODE_")
            .trim_start_matches("COPTER_MODE_")
            .to_string(),
        None => format!("MODE{m}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_come_from_the_dialect() {
        assert_eq!(mode_name(VehicleKind::Usv, 15), "GUIDED");
        assert_eq!(mode_name(VehicleKind::Usv, 10), "AUTO");
        assert_eq!(mode_name(VehicleKind::Usv, 12), "SMART_RTL");
        assert_eq!(mode_name(VehicleKind::Uav, 4), "GUIDED");
        assert_eq!(mode_name(VehicleKind::Uav, 9), "LAND");
        assert_eq!(mode_name(VehicleKind::Uav, 99), "MODE99");
        for m in [
            ROVER_MANUAL,
            ROVER_HOLD,
            ROVER_LOITER,
            ROVER_RTL,
            ROVER_GUIDED,
        ] {
            assert_eq!(mode_name(VehicleKind::Usv, m.number), m.name);
        }
        for m in [COPTER_GUIDED, COPTER_LOITER, COPTER_LAND, COPTER_RTL] {
            assert_eq!(mode_name(VehicleKind::Uav, m.number), m.name);
        }
    }
}
