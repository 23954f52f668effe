//! What a vehicle under control must stay while the mission runs, checked from its own
//! state: the mode it was prepared in (HEARTBEAT.custom_mode), armed, and for the copter
//! airborne (EXTENDED_SYS_STATE landed state). A vehicle that leaves its mode (a pilot's
//! switch, a firmware failsafe), disarms or lands makes the mission hold with the reason and
//! an alarm: the controller must not go on steering a formation that has lost a member.
//!
//! Only heartbeats and landed states received after the watch began count, so a report
//! still in flight from before the vehicle was prepared cannot raise it (the landed state
//! comes at 1 Hz: the last one before the watch can be from the ground, before the takeoff).

use mavlink::dialects::ardupilotmega::MavLandedState;
use tokio::time::Instant;

use crate::firmware::{mode_name, Mode};
use crate::registry::Vehicle;

/// The state a vehicle was prepared into.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Expect {
    pub sysid: u8,
    pub mode: Mode,
    /// The copter must stay in the air.
    pub airborne: bool,
}

/// A vehicle no longer as prepared: alarm id and message.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    /// The vehicle.
    pub sysid: u8,
    pub id: String,
    pub message: String,
}

/// The first way in which `v` is no longer as `e` wants it, judged from what it reported
/// after `since`.
pub fn check(e: &Expect, v: &Vehicle, since: Instant) -> Option<Violation> {
    if v.last_heartbeat.is_none_or(|t| t <= since) {
        return None;
    }
    let violation = |what: &str, message: String| Violation {
        sysid: e.sysid,
        id: format!("vehicle.{}.{what}", e.sysid),
        message: format!("vehicle {}: {message}", e.sysid),
    };
    if !v.armed {
        return Some(violation("disarmed", "disarmed".into()));
    }
    if let Some(m) = v.custom_mode.filter(|m| *m != e.mode.number) {
        return Some(violation(
            "mode",
            format!("left {} for {}", e.mode.name, mode_name(v.kind, m)),
        ));
    }
    let landed_since = v.landed_at.is_some_and(|t| t > since);
    if e.airborne && landed_since && v.landed == Some(MavLandedState::MAV_LANDED_STATE_ON_GROUND) {
        return Some(violation("landed", "landed".into()));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::firmware::{COPTER_GUIDED, ROVER_GUIDED};
    use crate::model::VehicleKind;
    use tokio::time::Duration;

    #[tokio::test(start_paused = true)]
    async fn mode_arming_and_landing_are_watched() {
        let since = Instant::now();
        let mut v = Vehicle::new(2, VehicleKind::Usv, Some(1), 0, "x".into());
        v.custom_mode = Some(0);
        v.armed = false;
        let e = Expect {
            sysid: 2,
            mode: ROVER_GUIDED,
            airborne: false,
        };
        // Nothing heard since the watch began: nothing to say.
        v.last_heartbeat = Some(since);
        assert_eq!(check(&e, &v, since), None);
        tokio::time::advance(Duration::from_millis(100)).await;
        v.last_heartbeat = Some(Instant::now());
        assert_eq!(check(&e, &v, since).unwrap().id, "vehicle.2.disarmed");
        v.armed = true;
        let m = check(&e, &v, since).unwrap();
        assert_eq!(m.id, "vehicle.2.mode");
        assert!(
            m.message.contains("left GUIDED for MANUAL"),
            "{}",
            m.message
        );
        v.custom_mode = Some(15);
        assert_eq!(check(&e, &v, since), None);
        let mut c = Vehicle::new(5, VehicleKind::Uav, None, 0, "x".into());
        c.custom_mode = Some(4);
        c.armed = true;
        c.last_heartbeat = Some(Instant::now());
        let e = Expect {
            sysid: 5,
            mode: COPTER_GUIDED,
            airborne: true,
        };
        // On the ground as last told before the watch began (before the takeoff): not
        // landed, only a report received since counts.
        c.landed = Some(MavLandedState::MAV_LANDED_STATE_ON_GROUND);
        c.landed_at = Some(since);
        assert_eq!(check(&e, &c, since), None);
        c.landed = Some(MavLandedState::MAV_LANDED_STATE_IN_AIR);
        c.landed_at = Some(Instant::now());
        assert_eq!(check(&e, &c, since), None);
        c.landed = Some(MavLandedState::MAV_LANDED_STATE_ON_GROUND);
        assert_eq!(check(&e, &c, since).unwrap().id, "vehicle.5.landed");
    }
}
