//! Who does what in a mission: the configured vehicles ([`fleet`]), their roles (boats in formation order, the copter, an
//! external leader only watched) and, from their actuation profiles and `[stop]`, the steps
//! that prepare, hold and stop each one, and what each must stay while running.

use crate::config::{
    Config, GeofenceConfig, GroundStationLoss, StopConfig, UavBreach, UavGcsLoss, UavStop,
    UsvGcsLoss, UsvStop,
};
use crate::firmware::{self, Mode};
use crate::geo::MissionPlane;
use crate::mission::prepare::{airborne, Job, Step};
use crate::mission::watch::Expect;
use crate::model::{MissionDef, ReferenceDef, VehicleKind};
use crate::profile::{UavProfile, UsvProfile};
use crate::registry::{Registry, Vehicle};

/// The vehicles' roles in the formation.
#[derive(Debug, Clone, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct Roles {
    /// Boats' system ids in formation order, leader first.
    pub usvs: Vec<u8>,
    pub uav: Option<u8>,
    /// The leader is driven by its own autopilot or a person: watched, not commanded.
    pub external_leader: bool,
}

impl Roles {
    /// Whether the bridge commands vehicle `sysid` (every one but an external leader).
    pub fn commands(&self, sysid: u8) -> bool {
        !(self.external_leader && self.usvs.first() == Some(&sysid))
    }

    pub fn is_uav(&self, sysid: u8) -> bool {
        self.uav == Some(sysid)
    }
}

/// The `attitude` profile's GUID_OPTIONS bit 3 set (preparing) or cleared (stopping).
fn thrust_as_thrust(on: bool) -> Step {
    Step::Param {
        name: "GUID_OPTIONS",
        bit: firmware::GUID_OPTIONS_THRUST,
        on,
    }
}

/// The plan of one mission.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub roles: Roles,
    pub usv: UsvProfile,
    pub uav: UavProfile,
    pub stop: StopConfig,
    /// What the copter does on a breach of its flight envelope (`failsafe.uav_breach`).
    pub uav_breach: UavBreach,
    /// An RC pilot stands by the copter (`failsafe.rc_pilot`): its holds may be LOITER.
    pub rc_pilot: bool,
    /// The vehicles' own failsafe on losing the bridge (`failsafe.on_ground_station_loss`).
    pub gcs_loss: GroundStationLoss,
    /// The geofence, given to the vehicles when `firmware` says so.
    pub fence: GeofenceConfig,
}

/// ArduPilot's FENCE_TYPE bits: the altitude ceiling and the circle about home.
const FENCE_ALT_MAX: f32 = 1.0;
const FENCE_CIRCLE: f32 = 2.0;
/// FENCE_RADIUS and FENCE_ALT_MAX's ranges (m).
const FENCE_RADIUS_RANGE: (f64, f64) = (30.0, 10_000.0);
const FENCE_ALT_RANGE: (f64, f64) = (10.0, 1000.0);
/// FENCE_MARGIN's default (m): the copter's ceiling is this above the bridge's.
const FENCE_MARGIN_M: f64 = 2.0;

impl Plan {
    /// The mode vehicle `sysid` is flown in, or none for an external leader.
    pub fn control_mode(&self, sysid: u8) -> Option<Mode> {
        if self.roles.is_uav(sysid) {
            return Some(self.uav.guided_mode());
        }
        self.roles.commands(sysid).then(|| self.usv.guided_mode())
    }

    /// The steps that put vehicle `sysid` under control; the copter takes off to
    /// `takeoff_altitude` (m, the formation's).
    pub fn prepare_steps(&self, sysid: u8, reg: &Registry, takeoff_altitude: f64) -> Vec<Step> {
        let mut steps = vec![Step::Telemetry];
        let Some(mode) = self.control_mode(sysid) else {
            return steps;
        };
        let uav = self.roles.is_uav(sysid);
        // A copter already flying (a resume, a start while an earlier stop still lands it)
        // holds where it is until the law takes it (a resume may come before the hold's own
        // target went out: the law's last command would fly on), and is not asked to take
        // off (ArduCopter refuses): it climbs under the law. The takeoff step checks again
        // when it begins (`Step::Takeoff`).
        let flying = uav && reg.get(sysid).is_some_and(|v| v.armed && airborne(v));
        if flying {
            steps.push(Step::HoldAtOnce);
        }
        steps.extend(
            self.failsafe_params(sysid)
                .into_iter()
                .map(|(name, value)| Step::SetParam { name, value }),
        );
        steps.push(Step::Mode(mode));
        if flying {
            steps.push(Step::HoldAtOnce);
        }
        if uav && self.uav.thrust_is_thrust() {
            steps.push(thrust_as_thrust(true));
        }
        steps.push(Step::Arm);
        if uav && !flying {
            steps.push(Step::Takeoff {
                altitude: takeoff_altitude,
            });
        }
        steps
    }

    /// The parameters that arm vehicle `sysid`'s own failsafes, in the order they are set:
    /// its GCS failsafe (`on_ground_station_loss`: the timeout and the action before the
    /// enable) and, with `geofence.firmware`, the fence (its bounds before FENCE_ENABLE).
    /// The circle is about each vehicle's home, twice the bridge's radius: it contains the
    /// bridge's circle (about the mission's origin) for any vehicle armed inside that.
    pub fn failsafe_params(&self, sysid: u8) -> Vec<(&'static str, f32)> {
        let uav = self.roles.is_uav(sysid);
        let timeout = self.gcs_loss.timeout_s as f32;
        let mut p = Vec::new();
        if uav {
            let action = match self.gcs_loss.uav {
                UavGcsLoss::Rtl => Some(1.0),
                UavGcsLoss::Land => Some(5.0),
                UavGcsLoss::Brake => Some(7.0),
                UavGcsLoss::None => None,
            };
            if let Some(a) = action {
                p.extend([("FS_GCS_TIMEOUT", timeout), ("FS_GCS_ENABLE", a)]);
            }
        } else {
            let action = match self.gcs_loss.usv {
                UsvGcsLoss::Hold => Some(2.0),
                UsvGcsLoss::Loiter => Some(6.0),
                UsvGcsLoss::Rtl => Some(1.0),
                UsvGcsLoss::None => None,
            };
            if let Some(a) = action {
                p.extend([
                    ("FS_GCS_TIMEOUT", timeout),
                    ("FS_ACTION", a),
                    ("FS_GCS_ENABLE", 1.0),
                ]);
            }
        }
        let f = &self.fence;
        if f.enabled && f.firmware {
            let radius = (2.0 * f.radius_m).clamp(FENCE_RADIUS_RANGE.0, FENCE_RADIUS_RANGE.1);
            if uav {
                let ceiling =
                    (f.ceiling_m + FENCE_MARGIN_M).clamp(FENCE_ALT_RANGE.0, FENCE_ALT_RANGE.1);
                let action = match f.action {
                    crate::config::FenceAction::Rtl => 1.0,
                    crate::config::FenceAction::Land => 2.0,
                };
                p.extend([
                    ("FENCE_TYPE", FENCE_ALT_MAX + FENCE_CIRCLE),
                    ("FENCE_RADIUS", radius as f32),
                    ("FENCE_ALT_MAX", ceiling as f32),
                    ("FENCE_ACTION", action),
                ]);
            } else {
                // A boat beyond the fence stops (HOLD), as a breach of the bridge's does.
                p.extend([
                    ("FENCE_TYPE", FENCE_CIRCLE),
                    ("FENCE_RADIUS", radius as f32),
                    ("FENCE_ACTION", 2.0),
                ]);
            }
            p.push(("FENCE_ENABLE", 1.0));
        }
        p
    }

    /// The copter's hold with nobody at the sticks: GUIDED, on a position target where it is
    /// (ArduCopter holds it indefinitely, position and altitude). The target goes out at
    /// once as well, before the mode's confirmation: the copter is in GUIDED while the
    /// mission runs, and the law's last command must not fly on meanwhile.
    fn copter_position_hold(sysid: u8) -> Job {
        Job::new(
            sysid,
            vec![
                Step::HoldAtOnce,
                Step::Mode(firmware::COPTER_GUIDED),
                Step::HoldPosition,
            ],
        )
    }

    /// On a breach of the flight envelope: boats HOLD, the copter `uav_breach`; none for an
    /// external leader.
    pub fn breach_job(&self, sysid: u8) -> Option<Job> {
        self.control_mode(sysid)?;
        if !self.roles.is_uav(sysid) {
            return Some(Job::new(sysid, vec![Step::Mode(firmware::ROVER_HOLD)]));
        }
        let mode = match self.uav_breach {
            UavBreach::Hold => return Some(Self::copter_position_hold(sysid)),
            UavBreach::Brake => firmware::COPTER_BRAKE,
            UavBreach::Loiter => firmware::COPTER_LOITER,
            UavBreach::Rtl => firmware::COPTER_RTL,
            UavBreach::Land => firmware::COPTER_LAND,
        };
        Some(Job::new(sysid, vec![Step::Mode(mode)]))
    }

    /// Every other hold of `sysid`: a boat LOITERs (Rover's LOITER keeps station with no
    /// pilot); the copter holds position in GUIDED, or LOITERs where an RC pilot stands by
    /// (`rc_pilot`); none for an external leader.
    pub fn hold_job(&self, sysid: u8) -> Option<Job> {
        self.control_mode(sysid)?;
        if !self.roles.is_uav(sysid) {
            return Some(Job::new(sysid, vec![Step::Mode(firmware::ROVER_LOITER)]));
        }
        Some(if self.rc_pilot {
            Job::new(sysid, vec![Step::Mode(firmware::COPTER_LOITER)])
        } else {
            Self::copter_position_hold(sysid)
        })
    }

    /// The steps that leave vehicle `sysid` safe when the mission stops (`[stop]`): boats
    /// HOLD and, by default, are disarmed once slow; the copter lands (LAND, until it
    /// disarms itself) or returns (RTL); GUID_OPTIONS is given back its thrust bit.
    pub fn stop_steps(&self, sysid: u8) -> Vec<Step> {
        if self.control_mode(sysid).is_none() {
            return Vec::new();
        }
        let stop = &self.stop;
        if self.roles.is_uav(sysid) {
            let mut steps = match stop.uav {
                UavStop::Land => vec![Step::Mode(firmware::COPTER_LAND), Step::Disarmed],
                UavStop::Rtl => vec![Step::Mode(firmware::COPTER_RTL)],
            };
            if self.uav.thrust_is_thrust() {
                steps.push(thrust_as_thrust(false));
            }
            return steps;
        }
        match stop.usv {
            UsvStop::Hold => vec![Step::Mode(firmware::ROVER_HOLD)],
            UsvStop::Disarm => vec![
                Step::Mode(firmware::ROVER_HOLD),
                Step::Slow {
                    speed: stop.slow_m_s,
                },
                Step::Disarm,
            ],
            UsvStop::Rtl => vec![Step::Mode(firmware::ROVER_RTL)],
        }
    }

    /// What every controlled vehicle of `reg` must stay while running.
    pub fn expectations(&self, reg: &Registry) -> Vec<Expect> {
        reg.vehicles
            .iter()
            .filter_map(|v| {
                Some(Expect {
                    sysid: v.sysid,
                    mode: self.control_mode(v.sysid)?,
                    airborne: self.roles.is_uav(v.sysid),
                })
            })
            .collect()
    }
}

/// The registry of the configured vehicles (on links `link_of[i]`) and their roles in
/// `mission`.
pub fn fleet(cfg: &Config, mission: &MissionDef, link_of: &[usize]) -> (Registry, Roles) {
    let mut registry = Registry::new(cfg.origin.map(MissionPlane::new));
    let roles = roles_of(cfg, mission);
    for (i, v) in cfg.vehicles.iter().enumerate() {
        // A boat's place in the formation; the system ids are unique (`Config::validate`).
        let index = match v.kind {
            VehicleKind::Usv => roles.usvs.iter().position(|&s| s == v.sysid),
            VehicleKind::Uav => None,
        };
        let link = link_of.get(i).copied().unwrap_or(0);
        let mut vehicle = Vehicle::new(v.sysid, v.kind, index, link, v.endpoint.to_string());
        vehicle.our_sysid = cfg.gcs.sysid;
        registry.add(vehicle);
    }
    (registry, roles)
}

/// The roles of `mission` for the vehicles of `cfg`: the boats in configuration order
/// (leader first), the last copter configured.
pub fn roles_of(cfg: &Config, mission: &MissionDef) -> Roles {
    let of = |kind: VehicleKind| cfg.vehicles.iter().filter(move |v| v.kind == kind);
    Roles {
        usvs: of(VehicleKind::Usv).map(|v| v.sysid).collect(),
        uav: of(VehicleKind::Uav).next_back().map(|v| v.sysid),
        external_leader: matches!(mission.reference, ReferenceDef::External {}),
    }
}

impl Plan {
    /// The plan of `mission` for the vehicles of `roles`. The formation is not the plan's:
    /// its altitude is given when a preparation begins ([`Plan::prepare_steps`]).
    pub fn of(cfg: &Config, mission: &MissionDef, roles: Roles) -> Self {
        Self {
            roles,
            usv: UsvProfile::from_config(mission, &cfg.scaling),
            uav: UavProfile::from_config(mission, &cfg.scaling),
            stop: cfg.stop.clone(),
            uav_breach: cfg.failsafe.uav_breach,
            rc_pilot: cfg.failsafe.rc_pilot,
            gcs_loss: cfg.failsafe.on_ground_station_loss,
            fence: cfg.geofence.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adapters::RoverVelocityMode;
    use mavlink::dialects::ardupilotmega::MavLandedState;

    fn plan(external_leader: bool) -> Plan {
        Plan {
            roles: Roles {
                usvs: vec![1, 2],
                uav: Some(5),
                external_leader,
            },
            usv: UsvProfile::Velocity {
                mode: RoverVelocityMode::TurnRate,
            },
            uav: UavProfile::Attitude { thrust_max_n: 20.0 },
            stop: StopConfig::default(),
            uav_breach: UavBreach::Land,
            rc_pilot: false,
            gcs_loss: GroundStationLoss::default(),
            fence: GeofenceConfig::default(),
        }
    }

    fn registry() -> Registry {
        let mut reg = Registry::new(None);
        reg.add(Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "a".into()));
        reg.add(Vehicle::new(2, VehicleKind::Usv, Some(1), 0, "a".into()));
        reg.add(Vehicle::new(5, VehicleKind::Uav, None, 0, "a".into()));
        reg
    }

    #[test]
    fn the_copter_sets_its_thrust_bit_arms_and_takes_off() {
        let p = plan(false);
        let steps = p.prepare_steps(5, &registry(), 5.0);
        assert_eq!(steps.first(), Some(&Step::Telemetry));
        // Its own failsafes armed (the GCS failsafe, the fence) before the mode and arming.
        let params = p.failsafe_params(5);
        let at = 1 + params.len();
        assert_eq!(steps.get(at), Some(&Step::Mode(firmware::COPTER_GUIDED)));
        assert!(steps[1..at]
            .iter()
            .all(|s| matches!(s, Step::SetParam { .. })));
        assert!(steps.contains(&thrust_as_thrust(true)));
        assert!(matches!(steps.last(), Some(Step::Takeoff { altitude }) if *altitude == 5.0));
        assert!(p.stop_steps(5).contains(&thrust_as_thrust(false)));
        let breach = |id| p.breach_job(id).and_then(|j| j.current().cloned());
        assert_eq!(breach(5), Some(Step::Mode(firmware::COPTER_LAND)));
        assert_eq!(breach(1), Some(Step::Mode(firmware::ROVER_HOLD)));
    }

    /// A resume may come before the hold's own target went out: a copter already flying
    /// holds where it is from the preparation's first steps (before its parameters, again
    /// once in GUIDED) and is not asked to take off.
    #[test]
    fn a_flying_copter_holds_where_it_is_until_the_law_takes_it() {
        let p = plan(false);
        let mut reg = registry();
        let on_ground = p.prepare_steps(5, &reg, 5.0);
        assert!(!on_ground.contains(&Step::HoldAtOnce));
        if let Some(v) = reg.get_mut(5) {
            v.armed = true;
            v.landed = Some(MavLandedState::MAV_LANDED_STATE_IN_AIR);
        }
        let steps = p.prepare_steps(5, &reg, 5.0);
        assert_eq!(steps.get(1), Some(&Step::HoldAtOnce));
        let mode = steps
            .iter()
            .position(|s| *s == Step::Mode(firmware::COPTER_GUIDED));
        assert_eq!(mode.and_then(|i| steps.get(i + 1)), Some(&Step::HoldAtOnce));
        assert!(!steps.iter().any(|s| matches!(s, Step::Takeoff { .. })));
        // A boat has no position target to hold.
        assert!(!p.prepare_steps(1, &reg, 5.0).contains(&Step::HoldAtOnce));
    }

    /// The vehicles' own failsafes: the GCS failsafe's timeout and action before its enable,
    /// the fence's bounds before FENCE_ENABLE; the defaults: boats HOLD, the copter RTL, the
    /// circle twice the bridge's radius, the copter's ceiling the bridge's plus the margin.
    #[test]
    fn the_vehicles_own_failsafes_are_the_configured_ones_enable_last() {
        let p = plan(false);
        let boat = p.failsafe_params(1);
        assert_eq!(
            boat,
            vec![
                ("FS_GCS_TIMEOUT", 5.0),
                ("FS_ACTION", 2.0),
                ("FS_GCS_ENABLE", 1.0),
                ("FENCE_TYPE", 2.0),
                ("FENCE_RADIUS", 1000.0),
                ("FENCE_ACTION", 2.0),
                ("FENCE_ENABLE", 1.0),
            ]
        );
        let copter = p.failsafe_params(5);
        assert_eq!(
            copter,
            vec![
                ("FS_GCS_TIMEOUT", 5.0),
                ("FS_GCS_ENABLE", 1.0),
                ("FENCE_TYPE", 3.0),
                ("FENCE_RADIUS", 1000.0),
                ("FENCE_ALT_MAX", 32.0),
                ("FENCE_ACTION", 1.0),
                ("FENCE_ENABLE", 1.0),
            ]
        );
        let mut p = plan(false);
        p.gcs_loss.usv = UsvGcsLoss::None;
        p.gcs_loss.uav = UavGcsLoss::Brake;
        p.fence.firmware = false;
        assert!(p.failsafe_params(1).is_empty());
        assert_eq!(
            p.failsafe_params(5),
            vec![("FS_GCS_TIMEOUT", 5.0), ("FS_GCS_ENABLE", 7.0)]
        );
        // An external leader is not commanded: nothing is set on it.
        assert!(!plan(true)
            .prepare_steps(1, &registry(), 5.0)
            .iter()
            .any(|s| matches!(s, Step::SetParam { .. })));
    }

    /// No hold puts the copter in LOITER unless a pilot stands by: with the throttle stick
    /// at its bottom LOITER descends and lands.
    #[test]
    fn every_hold_keeps_the_copter_in_guided_on_a_position_unless_a_pilot_stands_by() {
        let mut p = plan(false);
        let steps = |j: Option<Job>| -> Vec<Step> {
            j.map(|j| j.steps().cloned().collect()).unwrap_or_default()
        };
        let guided_hold = vec![
            Step::HoldAtOnce,
            Step::Mode(firmware::COPTER_GUIDED),
            Step::HoldPosition,
        ];
        assert_eq!(steps(p.hold_job(5)), guided_hold);
        p.uav_breach = UavBreach::Hold;
        assert_eq!(steps(p.breach_job(5)), guided_hold);
        p.uav_breach = UavBreach::Brake;
        assert_eq!(
            p.breach_job(5).and_then(|j| j.current().cloned()),
            Some(Step::Mode(firmware::COPTER_BRAKE))
        );
        assert_eq!(
            p.hold_job(1).and_then(|j| j.current().cloned()),
            Some(Step::Mode(firmware::ROVER_LOITER))
        );
        p.rc_pilot = true;
        assert_eq!(
            p.hold_job(5).and_then(|j| j.current().cloned()),
            Some(Step::Mode(firmware::COPTER_LOITER))
        );
    }

    #[test]
    fn an_external_leader_is_only_watched_for_telemetry() {
        let p = plan(true);
        assert_eq!(p.prepare_steps(1, &registry(), 5.0), vec![Step::Telemetry]);
        assert!(p.hold_job(1).is_none() && p.stop_steps(1).is_empty());
        let watched: Vec<u8> = p
            .expectations(&registry())
            .iter()
            .map(|e| e.sysid)
            .collect();
        assert_eq!(watched, vec![2, 5]);
        assert_eq!(p.control_mode(2), Some(firmware::ROVER_GUIDED));
    }
}
