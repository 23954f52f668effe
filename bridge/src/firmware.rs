//! What the bridge knows of the autopilots it flies (ArduPilot Rover for the boats, ArduPilot
//! Copter for the UAV): the facts live in the `ardupilot` crate, shared with the plant; this
//! module maps the bridge's [`VehicleKind`] onto the firmware's and re-exports the modes the
//! bridge switches to.

pub use ardupilot::magic::GUID_OPTIONS_THRUST;
pub use ardupilot::mode::{
    Mode, COPTER_BRAKE, COPTER_GUIDED, COPTER_LAND, COPTER_LOITER, COPTER_RTL, ROVER_GUIDED,
    ROVER_HOLD, ROVER_LOITER, ROVER_MANUAL, ROVER_RTL,
};

use crate::model::VehicleKind;

/// The firmware a vehicle of the bridge's kind runs: a boat is a Rover, the UAV a Copter.
impl From<VehicleKind> for ardupilot::VehicleKind {
    fn from(kind: VehicleKind) -> Self {
        match kind {
            VehicleKind::Usv => Self::Rover,
            VehicleKind::Uav => Self::Copter,
        }
    }
}

/// The name of custom mode `m` of a vehicle of `kind` ([`ardupilot::mode_name`]: the
/// dialect's spelling, `MODE<m>` for a number it does not know).
pub fn mode_name(kind: VehicleKind, m: u32) -> String {
    ardupilot::mode_name(kind.into(), m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_boat_is_a_rover_and_the_uav_a_copter() {
        assert_eq!(mode_name(VehicleKind::Usv, 15), "GUIDED");
        assert_eq!(mode_name(VehicleKind::Uav, 4), "GUIDED");
        assert_eq!(mode_name(VehicleKind::Uav, 99), "MODE99");
        assert_eq!(
            mode_name(VehicleKind::Usv, ROVER_HOLD.number),
            ROVER_HOLD.name
        );
        assert_eq!(
            mode_name(VehicleKind::Uav, COPTER_LAND.number),
            COPTER_LAND.name
        );
    }
}
