//! The copter's flight phases, as ArduCopter runs them:
//!
//! * The land detector: on the ground for 2 s is landed (measured on SITL: 1.9-2.1 s from
//!   touchdown, the firmware's 1 s `LAND_DETECTOR_TRIGGER_SEC` once the motors are at their
//!   lower limit); a copter that boots on the ground is landed from the start.
//! * The pilot's throttle stick (`PlantConfig::copter_throttle_stick`): at the bottom (SITL
//!   with no transmitter) the modes that take the climb rate from the pilot (LOITER,
//!   ALT_HOLD) descend at PILOT_SPEED_DN (0: PILOT_SPEED_UP), `get_pilot_desired_climb_rate`,
//!   reached at PILOT_ACCEL_Z from the climb rate the mode was entered with; at mid-stick the
//!   climb rate is 0. A takeoff in LOITER with the stick at the bottom is
//!   accepted and stopped at once by the negative climb rate (`_TakeOff::do_pilot_takeoff`).
//! * The ground auto-disarm (`Copter::auto_disarm_check`): armed, landed, throttle at zero,
//!   for DISARM_DELAY s disarms ("Disarming motors"). With the stick at mid there is no
//!   throttle-zero, so no auto-disarm.
//! * RTL (`ModeRTL`): climb to the return altitude, MAX(RTL_ALT, current + RTL_CLIMB_MIN),
//!   lowered near home by RTL_CONE_SLOPE (to no less than 2.5 m above the current altitude)
//!   and to FENCE_ALT_MAX - FENCE_MARGIN when the altitude fence is on, never below the
//!   current altitude; fly home; hover RTL_LOIT_TIME; land; disarm on landing.
//! * LAND (`ModeLand`): descend at LAND_SPEED_HIGH (0: WPNAV_SPEED_DN) above LAND_ALT_LOW,
//!   LAND_SPEED below; a failsafe's land first holds its altitude for 4 s from entering LAND
//!   (`LAND_WITH_DELAY_MS`); disarm on landing.

use mavlink::dialects::ardupilotmega::MavSeverity;
use nalgebra::Vector3;

use super::{Autopilot, COPTER_LAND, COPTER_LOITER, COPTER_RTL};
use crate::autopilot::config::ThrottleStick;
use crate::autopilot::kinematics::Kinematics;
use crate::autopilot::outbox::{say, Action};

/// On the ground this long is landed (s, as measured on SITL).
const LAND_DETECT_S: f64 = 2.0;
/// A failsafe's LAND holds its altitude this long after entering LAND (s).
pub(super) const LAND_PAUSE_S: f64 = 4.0;
/// The cone near home never lowers the return altitude below current + this (m,
/// `RTL_ABS_MIN_CLIMB`).
const RTL_ABS_MIN_CLIMB_M: f64 = 2.5;
/// RTL_CONE_SLOPE below this means no cone (`RTL_MIN_CONE_SLOPE`).
const RTL_MIN_CONE_SLOPE: f64 = 0.5;
/// The lowest return altitude (m above home, `RTL_ALT_MIN`).
const RTL_ALT_MIN_M: f64 = 0.3;

/// Where ArduCopter's RTL is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RtlStage {
    /// Climbing over the starting point to the return altitude.
    Climb { target: Vector3<f64> },
    /// Flying home at the return altitude.
    Return { target: Vector3<f64> },
    /// Hovering over home until `until`.
    Loiter { until: f64, at: Vector3<f64> },
    /// Landing at home.
    Land,
}

impl Autopilot {
    /// Landed, as the land detector tells.
    pub(super) fn landed(&self) -> bool {
        self.ground_since
            .is_some_and(|s| self.now - s >= LAND_DETECT_S)
    }

    /// The pilot's climb rate now (m/s, up positive): [`Autopilot::pilot_climb`] reached at
    /// PILOT_ACCEL_Z from the climb rate at the mode's entry.
    pub(super) fn pilot_climb_now(&self) -> f64 {
        let (t0, v0) = self.climb_entry;
        let target = self.pilot_climb();
        let step = self.params.get("PILOT_ACCEL_Z", 250.0) / 100.0 * (self.now - t0).max(0.0);
        v0 + (target - v0).clamp(-step, step)
    }

    /// The pilot's climb-rate demand (m/s, up positive) in the modes that read it.
    pub(super) fn pilot_climb(&self) -> f64 {
        match self.throttle_stick {
            ThrottleStick::Mid => 0.0,
            ThrottleStick::Low => {
                let up = self.params.get("PILOT_SPEED_UP", 250.0);
                let dn = self.params.get("PILOT_SPEED_DN", 0.0);
                -(if dn > 0.0 { dn } else { up }) / 100.0
            }
        }
    }

    /// Whether the copter is landing (LAND, or RTL's landing).
    pub(super) fn landing(&self) -> bool {
        self.mode == COPTER_LAND || (self.mode == COPTER_RTL && self.rtl == Some(RtlStage::Land))
    }

    /// LAND's descent rate at height `up` above the ground (m/s, positive down).
    pub(super) fn land_rate(&self, up: f64) -> f64 {
        if up > self.params.get("LAND_ALT_LOW", 1000.0) / 100.0 {
            let high = self.params.get("LAND_SPEED_HIGH", 0.0);
            let high = if high > 0.0 {
                high
            } else {
                self.params.get("WPNAV_SPEED_DN", 150.0)
            };
            high / 100.0
        } else {
            self.params.get("LAND_SPEED", 50.0) / 100.0
        }
    }

    /// RTL's first stage from `kin`: the climb to the return altitude over the stopping point.
    pub(super) fn rtl_start(&self, kin: &Kinematics) -> RtlStage {
        let origin = self.copter_stop(kin).point();
        let home = self.home.unwrap_or(kin.p);
        let current = kin.p.z - home.z;
        let rtl_alt = (self.params.get("RTL_ALT", 1500.0) / 100.0).max(RTL_ALT_MIN_M);
        let climb_min = self.params.get("RTL_CLIMB_MIN", 0.0).max(0.0) / 100.0;
        let mut target = rtl_alt.max(current + climb_min);
        let slope = self.params.get("RTL_CONE_SLOPE", 3.0);
        if slope >= RTL_MIN_CONE_SLOPE {
            let dist = (home.xy() - origin.xy()).norm();
            target = target.min((dist * slope).max(current + RTL_ABS_MIN_CLIMB_M));
        }
        if let Some(cap) = self.fence.safe_alt_max(&self.fence_params()) {
            target = target.min(cap);
        }
        let alt = home.z + target.max(current);
        RtlStage::Climb {
            target: Vector3::new(origin.x, origin.y, alt),
        }
    }

    /// The copter's per-step housekeeping: land detector, takeoff, auto-disarm, RTL's
    /// stages, disarm on landing.
    pub(super) fn copter_tick(&mut self, t: f64, kin: &Kinematics, out: &mut Vec<Action>) {
        if kin.on_ground {
            self.ground_since.get_or_insert(t);
        } else {
            self.ground_since = None;
        }
        if let Some(alt) = self.takeoff_alt {
            // A negative pilot climb rate stops a LOITER takeoff at once.
            let stopped = self.mode == COPTER_LOITER && self.pilot_climb() < 0.0;
            if kin.p.z >= alt - 0.3 || !self.armed || stopped {
                self.takeoff_alt = None;
            }
        }
        self.auto_disarm(t, out);
        self.rtl_progress(t, kin);
        if self.armed && self.landing() && self.landed() {
            self.disarm();
            say(out, MavSeverity::MAV_SEVERITY_INFO, "Disarming motors");
        }
    }

    fn rtl_progress(&mut self, t: f64, kin: &Kinematics) {
        if self.mode != COPTER_RTL {
            return;
        }
        let home = self.home.unwrap_or(kin.p);
        self.rtl = match self.rtl {
            Some(RtlStage::Climb { target }) if (kin.p.z - target.z).abs() < 0.5 => {
                Some(RtlStage::Return {
                    target: Vector3::new(home.x, home.y, target.z),
                })
            }
            Some(RtlStage::Return { target })
                if (target.xy() - kin.p.xy()).norm() < 1.0 && kin.v.xy().norm() < 0.5 =>
            {
                let loiter_s = self.params.get("RTL_LOIT_TIME", 5000.0).max(0.0) / 1000.0;
                Some(RtlStage::Loiter {
                    until: t + loiter_s,
                    at: target,
                })
            }
            Some(RtlStage::Loiter { until, .. }) if t >= until => Some(RtlStage::Land),
            other => other,
        };
    }

    /// Armed, landed, with the throttle at zero for DISARM_DELAY seconds disarms (not while
    /// a takeoff or an attitude target lifts it).
    fn auto_disarm(&mut self, t: f64, out: &mut Vec<Action>) {
        let lifting = self.takeoff_alt.is_some() || self.attitude_target_lifts();
        let throttle_zero = self.throttle_stick == ThrottleStick::Low;
        if !(self.armed && self.landed() && throttle_zero && !lifting) {
            self.idle_since = None;
            return;
        }
        let since = *self.idle_since.get_or_insert(t);
        let delay = self.params.get("DISARM_DELAY", 10.0);
        if delay > 0.0 && t - since >= delay {
            self.disarm();
            say(out, MavSeverity::MAV_SEVERITY_INFO, "Disarming motors");
        }
    }

    /// A GUIDED attitude target is in force (its thrust may lift the copter off).
    pub(super) fn attitude_target_lifts(&self) -> bool {
        self.mode == super::COPTER_GUIDED
            && matches!(
                self.setpoint,
                crate::autopilot::setpoint::Setpoint::CopterAttitude { .. }
            )
    }
}
