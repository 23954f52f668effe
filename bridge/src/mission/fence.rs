//! The geofence after a hold: a copter that goes on leaving the fence while the mission
//! holds (its autopilot in LOITER, or wherever the hold put it, cannot stop it) is escalated
//! rung by rung, the way ArduCopter's own fence does (`Copter::fence_check`, AC_Fence):
//!
//! 1. beyond the fence (above the ceiling or outside the radius): `geofence.action`, RTL or
//!    LAND (FENCE_ACTION);
//! 2. beyond it by more than `geofence.give_up_m`: LAND whatever the action
//!    (AC_FENCE_GIVE_UP_DISTANCE, 100 m);
//! 3. beyond it by more than `geofence.terminate_beyond_m`, only when configured: flight
//!    termination, the motors stopped (ArduPilot's advanced failsafe on a fence breach,
//!    AFS_GEOFENCE). An unflyable copter (a bias of its actuators beyond its weight) is
//!    brought down only by this; by default the bridge does not drop a vehicle.
//!
//! Rungs only go up within one hold; each raises the alarm `vehicle.N.fence`. The fence is
//! measured as the envelope guard measures it (the registry's latest position).

use crate::config::{FenceAction, GeofenceConfig};
use crate::firmware;
use crate::geo::MissionPlane;
use crate::mission::prepare::Step;
use crate::registry::Vehicle;

/// How far past the fence a vehicle is, and which part of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outside {
    /// Metres past the fence: the larger of the height above the ceiling and the distance
    /// beyond the radius.
    pub by_m: f64,
    /// The ceiling is the part passed farther.
    pub above: bool,
}

/// The horizontal distance from the mission plane's origin and the height above the
/// vehicle's own origin, each when known.
pub fn position(v: &Vehicle, plane: Option<&MissionPlane>) -> (Option<f64>, Option<f64>) {
    let r = v.position_ned(plane).map(|(p, _)| p.x.hypot(p.y));
    (r, v.height())
}

/// Where `v` is past `fence`, or none inside it (or its position unknown).
pub fn outside(
    v: &Vehicle,
    plane: Option<&MissionPlane>,
    fence: &GeofenceConfig,
) -> Option<Outside> {
    let (r, h) = position(v, plane);
    let radial = r.map_or(f64::NEG_INFINITY, |r| r - fence.radius_m);
    let up = h.map_or(f64::NEG_INFINITY, |h| h - fence.ceiling_m);
    let by_m = radial.max(up);
    (by_m > 0.0).then_some(Outside {
        by_m,
        above: up >= radial,
    })
}

/// A rung of the escalation, lowest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Rung {
    /// The hold itself (nothing beyond it yet).
    Hold,
    /// `geofence.action`.
    Action,
    /// LAND: farther than `give_up_m`.
    GiveUp,
    /// Flight termination.
    Terminate,
}

impl Rung {
    /// The rung for a vehicle `by_m` past `fence`.
    pub fn for_distance(by_m: f64, fence: &GeofenceConfig) -> Self {
        if fence.terminate_beyond_m.is_some_and(|t| by_m > t) {
            Rung::Terminate
        } else if by_m > fence.give_up_m {
            Rung::GiveUp
        } else if by_m > 0.0 {
            Rung::Action
        } else {
            Rung::Hold
        }
    }

    /// The steps that put the copter on this rung; none when the rung asks for what the
    /// one below already did (LAND given up after LAND).
    pub fn steps(self, below: Rung, fence: &GeofenceConfig) -> Vec<Step> {
        let land = Step::Mode(firmware::COPTER_LAND);
        match self {
            Rung::Hold => Vec::new(),
            Rung::Action => match fence.action {
                FenceAction::Rtl => vec![Step::Mode(firmware::COPTER_RTL)],
                FenceAction::Land => vec![land],
            },
            Rung::GiveUp if below == Rung::Action && fence.action == FenceAction::Land => {
                Vec::new()
            }
            Rung::GiveUp => vec![land],
            Rung::Terminate => vec![Step::Terminate],
        }
    }

    /// What the rung does, for the alarm.
    pub fn describe(self, fence: &GeofenceConfig) -> &'static str {
        match self {
            Rung::Hold => "holding",
            Rung::Action => match fence.action {
                FenceAction::Rtl => "RTL",
                FenceAction::Land => "LAND",
            },
            Rung::GiveUp => "LAND (too far to return)",
            Rung::Terminate => "flight termination",
        }
    }
}

/// The rung a held copter is on; it only goes up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Escalation {
    rung: Rung,
}

impl Default for Escalation {
    fn default() -> Self {
        Self { rung: Rung::Hold }
    }
}

impl Escalation {
    pub fn rung(&self) -> Rung {
        self.rung
    }

    /// A copter `by_m` past the fence: the rung to climb to and the one it leaves, when
    /// higher than the current one.
    pub fn climb(&mut self, by_m: f64, fence: &GeofenceConfig) -> Option<(Rung, Rung)> {
        let next = Rung::for_distance(by_m, fence);
        (next > self.rung).then(|| {
            let below = std::mem::replace(&mut self.rung, next);
            (next, below)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rungs_go_up_with_the_distance_and_never_down() {
        let fence = GeofenceConfig::default();
        let mut e = Escalation::default();
        assert_eq!(e.climb(0.0, &fence), None);
        assert_eq!(e.climb(5.0, &fence), Some((Rung::Action, Rung::Hold)));
        assert_eq!(e.climb(50.0, &fence), None);
        // Back inside: still RTL; ArduPilot does not undo a fence action either.
        assert_eq!(e.climb(-10.0, &fence), None);
        assert_eq!(e.climb(101.0, &fence), Some((Rung::GiveUp, Rung::Action)));
        // Not configured: never terminated, however far.
        assert_eq!(e.climb(1e6, &fence), None);
        assert_eq!(e.rung(), Rung::GiveUp);
        let fence = GeofenceConfig {
            terminate_beyond_m: Some(0.0),
            ..GeofenceConfig::default()
        };
        let mut e = Escalation::default();
        assert_eq!(e.climb(0.5, &fence), Some((Rung::Terminate, Rung::Hold)));
        assert_eq!(
            Rung::Terminate.steps(Rung::Hold, &fence),
            vec![Step::Terminate]
        );
    }

    #[test]
    fn each_rung_sends_its_mode() {
        let rtl = GeofenceConfig::default();
        let land = GeofenceConfig {
            action: FenceAction::Land,
            ..GeofenceConfig::default()
        };
        let mode = |m: firmware::Mode| vec![Step::Mode(m)];
        assert_eq!(
            Rung::Action.steps(Rung::Hold, &rtl),
            mode(firmware::COPTER_RTL)
        );
        assert_eq!(
            Rung::Action.steps(Rung::Hold, &land),
            mode(firmware::COPTER_LAND)
        );
        assert_eq!(
            Rung::GiveUp.steps(Rung::Action, &rtl),
            mode(firmware::COPTER_LAND)
        );
        // Already landing: nothing more to send.
        assert!(Rung::GiveUp.steps(Rung::Action, &land).is_empty());
        assert_eq!(
            Rung::GiveUp.steps(Rung::Hold, &land),
            mode(firmware::COPTER_LAND)
        );
    }
}
