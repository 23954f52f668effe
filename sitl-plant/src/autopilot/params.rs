//! The ArduPilot parameters the plant emulates (PARAM_SET / PARAM_REQUEST_READ /
//! PARAM_REQUEST_LIST, each answered by PARAM_VALUE), with the firmware's defaults and types
//! as ArduPilot SITL answers them, and the ones that change behaviour:
//!
//! * Copter `GUID_OPTIONS` bit 3 (value 8): SET_ATTITUDE_TARGET thrust is thrust (0..1 of
//!   full thrust), not a climb-rate demand (0.5 = hold). Default 0, like ArduCopter.
//! * Copter `WPNAV_SPEED`, `WPNAV_SPEED_UP`, `WPNAV_SPEED_DN`, `WPNAV_ACCEL` (cm/s, cm/s/s),
//!   `LAND_SPEED`, `LAND_SPEED_HIGH`, `LAND_ALT_LOW` (cm/s, cm), `RTL_ALT`, `RTL_CLIMB_MIN`
//!   (cm), `RTL_CONE_SLOPE`, `RTL_LOIT_TIME` (ms), `ANGLE_MAX` (cdeg): the guided limits, the
//!   climb-rate scaling, RTL and LAND.
//! * Copter `PILOT_SPEED_UP`, `PILOT_SPEED_DN` (cm/s; DN 0 = UP), `PILOT_ACCEL_Z` (cm/s/s):
//!   the climb rate of the modes that take it from the pilot's throttle stick;
//!   `GUID_TIMEOUT` (s): GUIDED velocity, acceleration and attitude targets time out after
//!   it.
//! * Rover `WP_SPEED` (m/s): the speed limit and SET_ATTITUDE_TARGET's thrust scaling;
//!   `WP_RADIUS`, `LOIT_RADIUS` (m), `LOIT_SPEED_GAIN`; `ATC_STR_RAT_MAX` (deg/s).
//! * The GCS failsafe (`vehicle::failsafe`): `FS_GCS_ENABLE`, `FS_GCS_TIMEOUT` (s),
//!   `FS_OPTIONS`, `MAV_GCS_SYSID`; Rover `FS_ACTION`, `FS_TIMEOUT` (s), `FS_THR_ENABLE`.
//! * The fence (`autopilot::fence`): `FENCE_ENABLE`, `FENCE_TYPE`, `FENCE_ACTION`,
//!   `FENCE_RADIUS`, `FENCE_MARGIN`, `FENCE_ALT_MAX`, `FENCE_ALT_MIN` (m).
//!
//! * `MAV_SYSID` (formerly SYSID_THISMAV): the instance's system id, like `--sysid`.
//! * `SCHED_LOOP_RATE` (Hz): streams faster than 0.8 x this are refused.
//! * Rover `INITIAL_MODE`: the mode applied when booting completes.
//! * Copter `DISARM_DELAY` (s): auto-disarm of an armed copter on the ground.
//!
//! Unknown names, and a value that is not a finite number, are ignored without an answer, as
//! ArduPilot does. ArduPilot keeps a set value in its storage across reboots; the plant keeps
//! it for its lifetime (in memory only).

use ardupilot::{VehicleKind, GUID_OPTIONS_THRUST};
use mavlink::dialects::ardupilotmega::MavParamType;

/// One parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub name: &'static str,
    pub value: f32,
    pub kind: MavParamType,
}

/// A vehicle's parameter table, in a fixed order (the PARAM_VALUE index).
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    table: Vec<Param>,
}

fn p(name: &'static str, value: f32, kind: MavParamType) -> Param {
    Param { name, value, kind }
}

impl Params {
    /// ArduPilot's defaults for the kind (WP_SPEED raised to the boats' 3 m/s).
    pub fn defaults(kind: VehicleKind, sysid: u8) -> Self {
        use MavParamType::{
            MAV_PARAM_TYPE_INT16 as I16, MAV_PARAM_TYPE_INT32 as I, MAV_PARAM_TYPE_INT8 as I8,
            MAV_PARAM_TYPE_REAL32 as R,
        };
        let mut table = vec![
            p("MAV_SYSID", f32::from(sysid), I16),
            p("MAV_GCS_SYSID", 255.0, I16),
            p("ARMING_CHECK", 1.0, I),
            p("FS_GCS_ENABLE", 0.0, I8),
            p("FS_GCS_TIMEOUT", 5.0, R),
            p("FENCE_ENABLE", 0.0, I8),
            p("FENCE_ACTION", 1.0, I8),
            p("FENCE_RADIUS", 300.0, R),
            p("FENCE_MARGIN", 2.0, R),
            p("FENCE_ALT_MAX", 100.0, R),
            p("FENCE_ALT_MIN", -10.0, R),
        ];
        match kind {
            VehicleKind::Rover => table.extend([
                p("SCHED_LOOP_RATE", 50.0, I16),
                p("INITIAL_MODE", 0.0, I8),
                p("FRAME_CLASS", 2.0, I),
                p("WP_SPEED", 3.0, R),
                p("WP_RADIUS", 2.0, R),
                p("ATC_STR_RAT_MAX", 60.0, R),
                p("LOIT_RADIUS", 2.0, R),
                p("LOIT_SPEED_GAIN", 0.5, R),
                p("FS_ACTION", 2.0, I8),
                p("FS_TIMEOUT", 1.5, R),
                p("FS_OPTIONS", 0.0, I),
                p("FS_THR_ENABLE", 1.0, I8),
                p("FENCE_TYPE", 6.0, I8),
            ]),
            VehicleKind::Copter => table.extend([
                p("SCHED_LOOP_RATE", 400.0, I16),
                p("DISARM_DELAY", 10.0, I8),
                p("GUID_OPTIONS", 0.0, I),
                p("GUID_TIMEOUT", 3.0, R),
                p("WPNAV_SPEED", 1000.0, R),
                p("WPNAV_SPEED_UP", 250.0, R),
                p("WPNAV_SPEED_DN", 150.0, R),
                p("WPNAV_ACCEL", 250.0, R),
                p("PILOT_SPEED_UP", 250.0, I16),
                p("PILOT_SPEED_DN", 0.0, I16),
                p("PILOT_ACCEL_Z", 250.0, I16),
                p("LAND_SPEED", 50.0, I16),
                p("LAND_SPEED_HIGH", 0.0, I16),
                p("LAND_ALT_LOW", 1000.0, I16),
                p("RTL_ALT", 1500.0, I),
                p("RTL_CLIMB_MIN", 0.0, I16),
                p("RTL_CONE_SLOPE", 3.0, R),
                p("RTL_LOIT_TIME", 5000.0, I),
                p("ANGLE_MAX", 3000.0, R),
                p("FS_OPTIONS", 16.0, I),
                p("FENCE_TYPE", 7.0, I8),
            ]),
        }
        Self { table }
    }

    pub fn len(&self) -> usize {
        self.table.len()
    }

    pub fn is_empty(&self) -> bool {
        self.table.is_empty()
    }

    /// Index and entry of `name`.
    pub fn find(&self, name: &str) -> Option<(usize, &Param)> {
        self.table.iter().enumerate().find(|(_, p)| p.name == name)
    }

    pub fn by_index(&self, i: usize) -> Option<&Param> {
        self.table.get(i)
    }

    /// The value of `name`, or `fallback` if there is no such parameter.
    pub fn get(&self, name: &str, fallback: f64) -> f64 {
        self.find(name)
            .map_or(fallback, |(_, p)| f64::from(p.value))
    }

    /// Sets `name`; integer parameters are rounded. Returns the index, `None` if unknown or
    /// if `value` is not a finite number (ArduPilot ignores both without an answer).
    pub fn set(&mut self, name: &str, value: f32) -> Option<usize> {
        if !value.is_finite() {
            return None;
        }
        let (i, _) = self.find(name)?;
        let entry = &mut self.table[i];
        let integer = matches!(
            entry.kind,
            MavParamType::MAV_PARAM_TYPE_INT8
                | MavParamType::MAV_PARAM_TYPE_INT16
                | MavParamType::MAV_PARAM_TYPE_INT32
        );
        entry.value = if integer { value.round() } else { value };
        Some(i)
    }

    /// Whether GUID_OPTIONS asks for SET_ATTITUDE_TARGET thrust as thrust.
    pub fn thrust_as_thrust(&self) -> bool {
        (self.get("GUID_OPTIONS", 0.0) as u32) & GUID_OPTIONS_THRUST != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guid_options_bit_3() {
        let mut p = Params::defaults(VehicleKind::Copter, 5);
        assert!(!p.thrust_as_thrust());
        assert!(p.set("GUID_OPTIONS", 8.0).is_some());
        assert!(p.thrust_as_thrust());
        assert!(p.set("NO_SUCH", 1.0).is_none());
        assert!(p.set("GUID_OPTIONS", f32::NAN).is_none());
        assert_eq!(p.get("GUID_OPTIONS", 0.0), 8.0);
        assert_eq!(p.get("MAV_SYSID", 0.0), 5.0);
        let r = Params::defaults(VehicleKind::Rover, 1);
        assert!(r.find("GUID_OPTIONS").is_none());
        assert_eq!(r.get("WP_SPEED", 0.0), 3.0);
    }
}
